#!/usr/bin/env python3
"""Planner sessions (StreamForecasts) behind deploy/compose's load balancer, all on loopback:
two real hivt-server replicas behind a real nginx with deploy/compose's gRPC proxy settings, as
tests/deploy/loopback_deployment.py sets them up. A session through nginx is answered frame after
frame with stable mode ids, and lives on across a pause without frames. Killing the replica that
holds it (SIGKILL) breaks the stream at once; reopened through nginx with its frames as
replay_frames and its last forecast, the session is rebuilt on the survivor and the focal agent
keeps its mode ids. Also checks that grpc_proxy.conf lets session streams grow and pause for
hours while Predict keeps nginx's defaults. The stream is driven with the generated stubs, so
that the test states what a client sees on the wire; run by ctest with them on PYTHONPATH."""

import collections
import os
import queue
import re
import sys
import threading
import time

import grpc

from hivt.v1 import prediction_service_pb2_grpc, scene_pb2, session_pb2

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from loopback_deployment import (  # noqa: E402
    START_TIMEOUT_S, Deployment, Failure, argument_parser, find_binary, http_get, kill,
    parse_args, run_test, start_nginx, start_replicas)

SESSION_PATH = "/hivt.v1.PredictionService/StreamForecasts"
FRAMES_BEFORE_KILL = 20
FRAMES_AFTER_KILL = 5
FRAME_STEP_NS = 100_000_000  # the tracker's 10 Hz
SPEED_MPS = 10.0
# Longer than any gap between two frames of the test's own pace, far shorter than the server's
# sessions.idle_timeout_s (30 s).
PAUSE_S = 1.5
# sessions.max_replay_frames (docs/api.md 5.1): the most frames a reopen may replay.
MAX_REPLAY_FRAMES = 100
# Constant velocity, as in the load balancer test: what is checked is the stream through nginx.
REPLICA_FLAGS = ("--predictor", "constant_velocity")
# The kernel resets the dead replica's connection to nginx at once, and nginx the client's
# stream; the bound leaves room for a loaded 2-core ASan machine.
BREAK_BOUND_S = 5.0
# How nginx 1.22 ends a stream whose replica dies after answering: it resets the client's stream
# (RST_STREAM INTERNAL_ERROR, which gRPC reports as INTERNAL), since response headers went out
# and no trailers can follow. A direct connection ends UNAVAILABLE. Either way the client reopens.
BROKEN_STREAM = {grpc.StatusCode.UNAVAILABLE: "", grpc.StatusCode.INTERNAL: "RST_STREAM"}
ANSWER_TIMEOUT_S = 30.0
# Frames are answered whenever the (ASan) replica gets to them, never refused for lateness.
FRAME_DEADLINE_MS = 10000
# What grpc_proxy.conf must give session streams: nginx's 60 s defaults would cut a session
# whose client pauses, and its 16m body bound one that runs for a while.
MIN_SESSION_TIMEOUT_S = 3600
SESSION_TIMEOUTS = ("client_body_timeout", "grpc_read_timeout", "grpc_send_timeout")
NGINX_UNITS_S = {"ms": 0.001, "s": 1, "m": 60, "h": 3600, "d": 86400, "w": 604800, "M": 2592000,
                 "y": 31536000}


def nginx_seconds(value):
    """An nginx time ("6h", "90s", "1h 30m", "120") in seconds."""
    parts = re.findall(r"(\d+)(ms|s|m|h|d|w|M|y)?", value)
    if not parts or "".join(n + u for n, u in parts) != value.replace(" ", ""):
        raise Failure(f"grpc_proxy.conf: {value!r} is not an nginx time")
    return sum(int(number) * NGINX_UNITS_S[unit or "s"] for number, unit in parts)


def location_directives(config, location):
    """The simple directives (name -> value) of the location block `location` in `config`."""
    found = re.search(r"^\s*location\s+" + re.escape(location) + r"\s*\{([^}]*)\}", config, re.M)
    if not found:
        raise Failure(f"grpc_proxy.conf: no `location {location} {{...}}`")
    body = re.sub(r"#[^\n]*", "", found.group(1))
    return {name: value.strip() for name, value in re.findall(r"(\w+)\s+([^;]*);", body)}


def check_proxy_config(source_dir):
    path = os.path.join(source_dir, "deploy", "compose", "nginx", "grpc_proxy.conf")
    with open(path) as f:
        config = f.read()
    session = location_directives(config, "= " + SESSION_PATH)
    if session.get("client_max_body_size") != "0":
        raise Failure(f"{path}: the session location needs client_max_body_size 0, not "
                      f"{session.get('client_max_body_size')}")
    for name in SESSION_TIMEOUTS:
        if name not in session or nginx_seconds(session[name]) < MIN_SESSION_TIMEOUT_S:
            raise Failure(f"{path}: the session location needs {name} of hours, not "
                          f"{session.get(name, 'the 60 s default')}")
    predict = location_directives(config, "/")
    changed = [name for name in SESSION_TIMEOUTS + ("client_max_body_size",) if name in predict]
    if changed:
        raise Failure(f"{path}: `location /` (Predict) sets {changed}; it keeps the defaults")
    print("grpc_proxy.conf: sessions get "
          + ", ".join(f"{name} {session[name]}" for name in SESSION_TIMEOUTS)
          + ", client_max_body_size 0; Predict keeps the defaults")


def sessions_active(replica):
    """The replica's hivt_sessions_active gauge."""
    found = re.search(r"^hivt_sessions_active (\S+)$",
                      http_get(f"http://{replica.metrics}/metrics"), re.M)
    if not found:
        raise Failure(f"{replica.name}: no hivt_sessions_active on its /metrics")
    return int(float(found.group(1)))


def session_scene():
    return scene_pb2.Scene(scene_id="session-failover", city=scene_pb2.CITY_PITTSBURGH,
                           map_source=scene_pb2.MAP_SOURCE_NONE,
                           frame=scene_pb2.COORDINATE_FRAME_AV2_CITY)


def frame_objects(step):
    """Three vehicles driving steadily along straight lines, the first of them focal."""
    t_s = step * FRAME_STEP_NS / 1e9
    lanes = [("focal", scene_pb2.AGENT_ROLE_FOCAL, 0.0, 1.0, 0.0),
             ("ahead", scene_pb2.AGENT_ROLE_OTHER, 30.0, 1.0, 0.0),
             ("crossing", scene_pb2.AGENT_ROLE_OTHER, 15.0, 0.0, 1.0)]
    objects = []
    for track_id, role, start_x, dx, dy in lanes:
        objects.append(session_pb2.TrackedObject(
            track_id=track_id, object_type=scene_pb2.OBJECT_TYPE_VEHICLE, role=role,
            x=start_x + dx * SPEED_MPS * t_s, y=-20.0 * dy + dy * SPEED_MPS * t_s,
            velocity_x_mps=dx * SPEED_MPS, velocity_y_mps=dy * SPEED_MPS))
    return objects


def focal_mode_ids(answer, step):
    """The focal agent's mode ids in `answer`; None in the first frame, when every track has
    one observation and so is not forecast."""
    if answer.status.code != 0:
        raise Failure(f"frame {step}: status {answer.status.code} {answer.status.message}")
    if step == 0:
        return None
    for agent in answer.forecast.agents:
        if agent.track_id == "focal":
            ids = [trajectory.mode_id for trajectory in agent.trajectories]
            if not ids or min(ids) < 1 or len(set(ids)) != len(ids):
                raise Failure(f"frame {step}: focal mode ids {ids}; want distinct ids >= 1")
            return set(ids)
    raise Failure(f"frame {step}: no forecast of the focal agent in {answer.forecast}")


class Stream:
    """One StreamForecasts call: requests written from a queue, responses read by a thread, so
    that every wait for one is bounded."""

    def __init__(self, channel, open_request):
        self._requests = queue.SimpleQueue()
        self._requests.put(open_request)
        self._responses = queue.SimpleQueue()
        stub = prediction_service_pb2_grpc.PredictionServiceStub(channel)
        self.call = stub.StreamForecasts(iter(self._requests.get, None))
        threading.Thread(target=self._read, daemon=True).start()

    def write(self, request):
        self._requests.put(request)

    def half_close(self):
        self._requests.put(None)

    def next(self, what):
        """The next SessionResponse, or the grpc.RpcError (or None: OK) that ended the call."""
        try:
            return self._responses.get(timeout=ANSWER_TIMEOUT_S)
        except queue.Empty:
            raise Failure(f"no {what} within {ANSWER_TIMEOUT_S:.0f} s")

    def _read(self):
        try:
            for response in self.call:
                self._responses.put(response)
            self._responses.put(None)
        except grpc.RpcError as error:
            self._responses.put(error)


class Planner:
    """A planner's session, sending one frame per step and checking every answer. It reopens
    as docs/api.md section 5 asks: replay_frames are the frames sent (at most
    sessions.max_replay_frames), previous_forecast the last forecast."""

    def __init__(self, channel):
        self.channel = channel
        self.frames = collections.deque(maxlen=MAX_REPLAY_FRAMES)
        self.previous_forecast = None
        self.mode_ids = None  # the focal agent's, in the last answer
        self.stream = None
        self.opened = None
        self.step = 0

    def open(self):
        request = session_pb2.SessionRequest(open=session_pb2.SessionOpen(
            scene=session_scene(), replay_frames=list(self.frames),
            previous_forecast=self.previous_forecast, frame_deadline_ms=FRAME_DEADLINE_MS))
        self.stream = Stream(self.channel, request)
        response = self.stream.next("SessionOpened")
        if not isinstance(response, session_pb2.SessionResponse) or not response.HasField("opened"):
            raise Failure(f"the open (replay of {len(self.frames)} frames) got {response}")
        self.opened = response.opened

    def send(self):
        step = self.step
        frame = session_pb2.SessionFrame(timestamp_ns=step * FRAME_STEP_NS,
                                         objects=frame_objects(step))
        self.stream.write(session_pb2.SessionRequest(frame=frame))
        response = self.stream.next(f"answer to frame {step}")
        if not isinstance(response, session_pb2.SessionResponse) or not response.HasField("frame"):
            raise Failure(f"frame {step}: got {response}")
        answer = response.frame
        ids = focal_mode_ids(answer, step)
        if self.mode_ids and (answer.modes_restarted or ids != self.mode_ids):
            raise Failure(f"frame {step}: focal mode ids {sorted(ids)}, modes_restarted "
                          f"{answer.modes_restarted}; the previous answer had "
                          f"{sorted(self.mode_ids)}, and the motion is steady")
        self.step += 1
        self.frames.append(frame)
        self.previous_forecast = answer.forecast
        self.mode_ids = ids
        return answer


def holder(deployment, replicas):
    """The replica whose hivt_sessions_active counts the one open session."""
    def counted():
        active = [sessions_active(r) for r in replicas]
        return sum(active) == 1 and replicas[active.index(1)]

    return deployment.wait_for("one replica to count the session in hivt_sessions_active",
                               counted, START_TIMEOUT_S)


def expect_broken(stream, killed_at):
    """Waits for the end of `stream`, whose replica was killed at `killed_at`."""
    end = stream.next("end of the stream after the kill")
    broke_s = time.monotonic() - killed_at
    if not isinstance(end, grpc.RpcError):
        raise Failure(f"the stream went on after its replica's death: {end}")
    marker = BROKEN_STREAM.get(end.code())
    if marker is None or marker not in (end.details() or ""):
        raise Failure(f"the stream ended {end.code().name} ({end.details()}) when its replica "
                      f"died; clients reconnect on {[c.name for c in BROKEN_STREAM]}")
    if broke_s > BREAK_BOUND_S:
        raise Failure(f"the stream broke {broke_s:.1f} s after the kill (bound {BREAK_BOUND_S} s)")
    return end, broke_s


def check_session(deployment, target, replicas):
    with grpc.insecure_channel(target) as channel:
        planner = Planner(channel)
        planner.open()
        for _ in range(FRAMES_BEFORE_KILL):
            planner.send()
        victim = holder(deployment, replicas)
        survivor = next(r for r in replicas if r is not victim)
        print(f"session {planner.opened.session_id}: {FRAMES_BEFORE_KILL} frames answered OK "
              f"through nginx by {victim.name}, focal mode ids {sorted(planner.mode_ids)}")

        # A pause without frames: nginx keeps the stream, and the replica the session.
        paused_at = time.monotonic()
        while time.monotonic() - paused_at < PAUSE_S:
            deployment.check_alive()
            if sessions_active(victim) != 1:
                raise Failure(f"{victim.name} dropped the session during a {PAUSE_S} s pause")
            time.sleep(0.1)
        planner.send()
        print(f"the stream lived across {time.monotonic() - paused_at:.1f} s without frames")

        before_kill = planner.mode_ids
        killed_at = time.monotonic()
        kill(victim.process)
        end, broke_s = expect_broken(planner.stream, killed_at)
        print(f"killed {victim.name}: the stream ended {end.code().name} ({end.details()}) "
              f"after {broke_s:.2f} s")

        # The same connection to nginx, which opens the new stream on the survivor.
        replayed = len(planner.frames)
        planner.open()
        deployment.wait_for(f"{survivor.name} to count the reopened session",
                            lambda: sessions_active(survivor) == 1, START_TIMEOUT_S)
        answer = planner.send()
        if answer.modes_restarted or planner.mode_ids != before_kill:
            raise Failure(f"after the reopen: focal mode ids {sorted(planner.mode_ids)}, "
                          f"modes_restarted {answer.modes_restarted}; before the kill "
                          f"{sorted(before_kill)}")
        for _ in range(FRAMES_AFTER_KILL - 1):
            planner.send()
        print(f"reopened as {planner.opened.session_id} on {survivor.name} with {replayed} "
              f"frames replayed: {FRAMES_AFTER_KILL} frames answered OK, modes_restarted false, "
              f"focal mode ids kept {sorted(planner.mode_ids)}")

        planner.stream.half_close()
        end = planner.stream.next("end of the stream after the half-close")
        if end is not None:
            raise Failure(f"the half-closed stream ended {end}; want OK")


def run(args, work):
    with Deployment(args, work) as deployment:
        replicas = start_replicas(deployment, ["replica-a", "replica-b"], REPLICA_FLAGS)
        target = start_nginx(deployment, args.nginx, replicas)
        print(f"replicas {[(r.listen, r.metrics) for r in replicas]}, nginx {target}")
        check_session(deployment, target, replicas)


def main():
    args = parse_args(argument_parser(__doc__))

    def test(work):
        check_proxy_config(args.source_dir)
        args.nginx = find_binary("nginx", args.nginx)
        run(args, work)

    return run_test("hivt-session-failover-", test)


if __name__ == "__main__":
    sys.exit(main())
