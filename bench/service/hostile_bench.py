#!/usr/bin/python3
"""What hostile callers cost a real hivt-server, and what honest callers see meanwhile.

Starts the server (the embedded defaults: HiVT-64 with its bundled weights) on loopback ports,
then measures, printing numbers and asserting nothing:
  1. each hostile request alone: the status, the answer time, the length of the message and the
     server's resident memory before and after (VmRSS) and its peak (VmHWM);
  2. honest calls (one bundled scene with its inline HD map) alone and beside a hostile request
     in flight, in alternating rounds: the p50 of each and their ratio;
  3. admission after a slow batch: one 16-scene call, then lone calls with a 489 ms deadline;
  4. a burst of 64 calls of 9 scenes with a 3 s deadline: OK count, RSS idle / at the end of the
     burst / 10 s after the queue emptied.

    bench/service/hostile_bench.py --server build/release/server/hivt-server [--rounds 30]

Needs python3-grpcio and python3-protobuf (Debian); stubs are generated from proto/ with protoc
and grpc_python_plugin into a temporary folder.
"""

import argparse
import concurrent.futures
import csv
import os
import random
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENE_DIR = os.path.join(REPO, "data", "scenes", "0a1e6f0a-1817-4a98-b02e-db8c9327d151")
CITY_CODES = {"austin": 1, "dearborn": 2, "miami": 3, "palo-alto": 4, "pittsburgh": 5,
              "washington-dc": 6}
OBJECT_TYPES = {"vehicle": 1, "pedestrian": 2, "motorcyclist": 3, "cyclist": 4, "bus": 5,
                "static": 6, "background": 7, "construction": 8, "riderless_bicycle": 9,
                "unknown": 10}


def generate_stubs(out_dir):
    protos = ["hivt/v1/scene.proto", "hivt/v1/forecast.proto", "hivt/v1/prediction_service.proto"]
    subprocess.run(["protoc", "-I", os.path.join(REPO, "proto"), "--python_out", out_dir,
                    "--grpc_python_out", out_dir,
                    "--plugin=protoc-gen-grpc_python=/usr/bin/grpc_python_plugin"] + protos,
                   check=True)
    sys.path.insert(0, out_dir)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def memory_kb(pid):
    values = {}
    with open(f"/proc/{pid}/status") as status:
        for line in status:
            key, _, rest = line.partition(":")
            if key in ("VmRSS", "VmHWM"):
                values[key] = int(rest.split()[0])
    return values


def reset_peak(pid):
    # Writing 5 to clear_refs resets VmHWM to the current RSS (Linux >= 4.0).
    with open(f"/proc/{pid}/clear_refs", "w") as refs:
        refs.write("5")


def rejections(metrics_port):
    """hivt_batcher_rejections_total by reason, from the server's /metrics."""
    counts = {}
    with urllib.request.urlopen(f"http://127.0.0.1:{metrics_port}/metrics", timeout=5) as page:
        for line in page.read().decode().splitlines():
            if line.startswith("hivt_batcher_rejections_total{"):
                labels, value = line.rsplit(" ", 1)
                reason = labels.split('reason="', 1)[1].split('"', 1)[0]
                counts[reason] = counts.get(reason, 0) + float(value)
    return counts


def honest_scene(pb):
    scene = pb.scene_pb2.Scene(scene_id="honest", map_source=1, frame=1, horizon_steps=60,
                               num_modes=6, predict_agents=1)
    tracks = {}
    with open(os.path.join(SCENE_DIR, "scenario.csv")) as f:
        for row in csv.DictReader(f):
            step = int(row["timestep"])
            if step >= 50:
                continue
            scene.city = CITY_CODES[row["city"]]
            agent = tracks.get(row["track_id"])
            if agent is None:
                category = int(row["object_category"])
                role = {3: 1, 2: 2}.get(category, 3 if row["track_id"] == "AV" else 4)
                agent = scene.agents.add(track_id=row["track_id"],
                                         object_type=OBJECT_TYPES[row["object_type"]], role=role)
                for _ in range(50):
                    agent.states.add(valid=False)
                tracks[row["track_id"]] = agent
            state = agent.states[step]
            state.valid = True
            state.x = float(row["position_x"])
            state.y = float(row["position_y"])
            state.heading_rad = float(row["heading"])
            state.velocity_x_mps = float(row["velocity_x"])
            state.velocity_y_mps = float(row["velocity_y"])
    map_file = [n for n in os.listdir(SCENE_DIR) if n.startswith("log_map_archive")][0]
    with open(os.path.join(SCENE_DIR, map_file), "rb") as f:
        scene.hd_map.av2_map_json = f.read()
    return scene


def hostile_requests(pb, honest):
    """(name, serialized request bytes) of each hostile shape, each at most ~16 MiB."""
    def with_map(json_bytes, agents=None):
        scene = pb.scene_pb2.Scene()
        scene.CopyFrom(honest)
        scene.hd_map.av2_map_json = json_bytes
        if agents is not None:
            del scene.agents[:]
            scene.agents.extend(agents)
        return pb.prediction_service_pb2.PredictRequest(scenes=[scene]).SerializeToString()

    x0, y0 = honest.agents[0].states[49].x, honest.agents[0].states[49].y
    lanes = ",".join(
        f'"{i}":{{"id":{i},"is_intersection":false,"lane_type":"VEHICLE",'
        f'"left_lane_boundary":[{{"x":{x0},"y":{y0},"z":0}}],'
        f'"right_lane_boundary":[{{"x":{x0 + 1},"y":{y0},"z":0}}],'
        f'"left_lane_mark_type":"NONE","right_lane_mark_type":"NONE",'
        f'"predecessors":[],"successors":[],"left_neighbor_id":null,"right_neighbor_id":null}}'
        for i in range(20000))
    many_lanes = ('{"lane_segments":{' + lanes + '},"drivable_areas":{},'
                  '"pedestrian_crossings":{}}').encode()
    crowd = []
    for k in range(256):
        agent = pb.scene_pb2.Agent(track_id=f"a{k}", object_type=1, role=1 if k == 0 else 4)
        for t in range(50):
            agent.states.add(valid=t >= 48, x=x0 + 0.01 * k, y=y0 + 0.01 * t)
        crowd.append(agent)
    rng = random.Random(7)
    return [
        ("nested brackets 14 MB", with_map(b"[" * 14_000_000)),
        ("20000 lanes x 256 agents", with_map(many_lanes, crowd)),
        ("8 MB bad JSON token", with_map(b'{"lane_segments":' + b"x" * 8_000_000 + b"}")),
        ("random bytes 8 MB", bytes(rng.getrandbits(8) for _ in range(1 << 23))),
    ]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server", default=os.path.join(REPO, "build/release/server/hivt-server"))
    parser.add_argument("--rounds", type=int, default=30)
    args = parser.parse_args()

    stubs = tempfile.mkdtemp(prefix="hivt-stubs-")
    generate_stubs(stubs)
    import grpc
    from hivt.v1 import forecast_pb2, prediction_service_pb2, prediction_service_pb2_grpc, scene_pb2

    class Pb:
        pass
    pb = Pb()
    pb.scene_pb2, pb.forecast_pb2, pb.prediction_service_pb2 = scene_pb2, forecast_pb2, \
        prediction_service_pb2

    port = free_port()
    metrics_port = free_port()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    server = subprocess.Popen([args.server, "--listen", f"127.0.0.1:{port}", "--metrics-listen",
                               f"127.0.0.1:{metrics_port}", "--log-level", "warn"], env=env)
    target = f"127.0.0.1:{port}"
    options = [("grpc.max_send_message_length", 64 << 20),
               ("grpc.max_receive_message_length", 64 << 20),
               ("grpc.max_metadata_size", 16 << 20)]
    channel = grpc.insecure_channel(target, options=options)
    # grpc.health.v1.Health/Check by hand: an empty request (service ""), and SERVING is field 1
    # with value 1 (generated health stubs would shadow the grpc package).
    health_check = channel.unary_unary("/grpc.health.v1.Health/Check", request_serializer=None,
                                       response_deserializer=None)
    for _ in range(600):
        try:
            if health_check(b"", timeout=1) == b"\x08\x01":
                break
        except grpc.RpcError:
            pass
        time.sleep(0.2)
    stub = prediction_service_pb2_grpc.PredictionServiceStub(channel)
    raw_predict = channel.unary_unary("/hivt.v1.PredictionService/Predict",
                                      request_serializer=None, response_deserializer=None)
    honest = honest_scene(pb)
    honest_request = prediction_service_pb2.PredictRequest(scenes=[honest])
    print(f"server pid {server.pid} on {target}; honest scene: {len(honest.agents)} agents, "
          f"{len(honest.hd_map.av2_map_json)} B inline map")

    def timed_call(request, timeout):
        """(seconds until the answer, status code name) of one Predict."""
        start = time.perf_counter()
        try:
            stub.Predict(request, timeout=timeout)
            code = "OK"
        except grpc.RpcError as e:
            code = e.code().name
        return time.perf_counter() - start, code

    def call_honest(timeout=10.0):
        return timed_call(honest_request, timeout)

    for _ in range(3):
        call_honest()  # warm: the inline map is parsed once, then held by content
    time.sleep(1.5)
    idle = memory_kb(server.pid)
    print(f"idle RSS {idle['VmRSS'] / 1024:.0f} MB")

    print("\n## 1. hostile requests alone")
    print("| request | bytes | status | answer s | message bytes | RSS before MB | peak MB | "
          "RSS after MB |")
    print("|---|---|---|---|---|---|---|---|")
    hostile = hostile_requests(pb, honest)
    for name, payload in hostile:
        reset_peak(server.pid)
        before = memory_kb(server.pid)["VmRSS"]
        start = time.perf_counter()
        try:
            raw_predict(payload, timeout=30)
            code, message = "OK", ""
        except grpc.RpcError as e:
            code, message = e.code().name, e.details() or ""
        elapsed = time.perf_counter() - start
        after = memory_kb(server.pid)
        print(f"| {name} | {len(payload)} | {code} | {elapsed:.3f} | {len(message)} | "
              f"{before / 1024:.0f} | {after['VmHWM'] / 1024:.0f} | {after['VmRSS'] / 1024:.0f} |")

    print(f"\n## 2. honest calls alone vs beside a hostile request ({args.rounds} rounds each)")
    alone, beside = [], []
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=4)
    for round_index in range(args.rounds):
        alone.append(call_honest()[0])
        name, payload = hostile[round_index % 3]  # the three shapes that reach the map parser
        started = threading.Event()

        def send_hostile(payload=payload):
            started.set()
            try:
                raw_predict(payload, timeout=30)
            except grpc.RpcError:
                pass
        future = pool.submit(send_hostile)
        started.wait()
        time.sleep(0.02)  # the hostile request is on the wire and being read
        beside.append(call_honest()[0])
        future.result()
    p50_alone, p50_beside = statistics.median(alone), statistics.median(beside)
    print(f"p50 alone {p50_alone * 1e3:.1f} ms, beside {p50_beside * 1e3:.1f} ms, "
          f"ratio {p50_beside / p50_alone:.2f} (target <= 1.3)")

    print("\n## 3. admission after one 16-scene call")
    sixteen = prediction_service_pb2.PredictRequest(scenes=[honest] * 15)
    elapsed, code = timed_call(sixteen, 30)
    print(f"15-scene call (the request limit): {code} in {elapsed:.3f} s")
    results = [call_honest(timeout=0.489) for _ in range(15)]
    ok = sum(1 for _, c in results if c == "OK")
    print(f"then 15 lone calls with a 489 ms deadline: {ok}/15 OK, "
          f"p50 {statistics.median(t for t, _ in results) * 1e3:.0f} ms")

    print("\n## 4. burst: 64 calls of 9 scenes, 3 s deadline")
    time.sleep(2)
    before = memory_kb(server.pid)["VmRSS"]
    reset_peak(server.pid)
    nine = prediction_service_pb2.PredictRequest(scenes=[honest] * 9)

    def call_nine(_):
        elapsed, code = timed_call(nine, 3.0)
        return code, elapsed
    rejections_before = rejections(metrics_port)
    burst_start = time.perf_counter()
    with concurrent.futures.ThreadPoolExecutor(max_workers=64) as burst:
        results = list(burst.map(call_nine, range(64)))
    burst_end = time.perf_counter()
    at_end = memory_kb(server.pid)
    for code in sorted({c for c, _ in results}):
        times = sorted(t for c, t in results if c == code)
        print(f"{code}: {len(times)} calls, answered after {times[0]:.2f}-{times[-1]:.2f} s "
              f"(median {statistics.median(times):.2f} s)")
    after_rejections = rejections(metrics_port)
    print("batcher rejections during the burst: " + ", ".join(
        f"{reason} {after_rejections[reason] - rejections_before.get(reason, 0):.0f}"
        for reason in sorted(after_rejections)))
    print(f"burst window {burst_end - burst_start:.1f} s")
    time.sleep(10)
    after = memory_kb(server.pid)["VmRSS"]
    print(f"RSS before burst {before / 1024:.0f} MB, peak {at_end['VmHWM'] / 1024:.0f} MB, "
          f"at its end {at_end['VmRSS'] / 1024:.0f} MB, 10 s later {after / 1024:.0f} MB "
          f"({after / before:.2f}x before; target <= 1.2x idle)")

    server.terminate()
    server.wait(timeout=30)


if __name__ == "__main__":
    main()
