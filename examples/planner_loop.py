#!/usr/bin/env python3
"""A planner's loop over a hivt-server session: plays a bundled Argoverse 2 scenario as a
tracker would, one frame of tracked objects per cycle at --rate Hz, and prints each frame's
round trip and the focal agent's most probable mode. The scenario plays in real time at
--rate 10 (its 10 Hz); a cycle that overruns skips steps, as a tracker's frames would pass.

    PYTHONPATH=build/ci/python:client/python python3 examples/planner_loop.py \\
        --server 127.0.0.1:50051 --duration 5
"""

import argparse
import os
import statistics
import sys
import time

import hivt_client
from hivt_client import av2

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_SCENE = os.path.join(REPOSITORY, "data", "scenes", "0a1e6f0a-1817-4a98-b02e-db8c9327d151",
                             "scenario.csv")


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--server", action="append",
                        help="hivt-server HOST:PORT; repeat it for replicas to fail over to "
                             "(default 127.0.0.1:50051)")
    parser.add_argument("--scene", default=DEFAULT_SCENE, help="AV2 scenario.csv")
    parser.add_argument("--map", help="AV2 log_map_archive_*.json, sent inline once "
                                      "(default: the one beside --scene)")
    parser.add_argument("--rate", type=float, default=10.0, help="frames per second")
    parser.add_argument("--duration", type=float, default=0.0,
                        help="stop after this many seconds (default: at the scenario's end)")
    parser.add_argument("--deadline-ms", type=int, default=0,
                        help="each frame's answer deadline (default: the server's)")
    args = parser.parse_args(argv)
    if args.rate <= 0:
        parser.error("--rate must be positive")
    args.server = args.server or ["127.0.0.1:50051"]
    return args


def describe(step, answer, latency_ms, focal_track_id):
    line = f"step {step:3d}  {latency_ms:7.1f} ms"
    if answer.skipped_frames:
        line += f"  ({answer.skipped_frames} skipped)"
    if answer.status.code != 0:
        code = hivt_client.status_code(answer.status.code)
        return f"{line}  {code.name}: {answer.status.message}"
    focal = next((agent for agent in answer.forecast.agents if agent.track_id == focal_track_id),
                 None)
    if focal is None or not focal.trajectories:
        return f"{line}  focal {focal_track_id} not forecast yet"
    top = focal.trajectories[0]
    restarted = "  (mode ids restarted)" if answer.modes_restarted else ""
    return (f"{line}  focal {focal_track_id}: mode {top.mode_id} p={top.probability:.3f} "
            f"of {len(focal.trajectories)}{restarted}")


def run(args):
    scenario = av2.read_scenario(args.scene)
    with open(args.map or av2.map_beside(args.scene), "rb") as f:
        map_json = f.read()
    period_s = 1.0 / args.rate
    latencies_ms = []
    with hivt_client.Session(args.server, scenario.session_scene(map_json),
                             frame_deadline_ms=args.deadline_ms) as session:
        print(f"session {session.opened.session_id} on {session.target}: scenario "
              f"{scenario.scenario_id}, {scenario.num_steps} frames at {args.rate:g} Hz")
        start = time.monotonic()
        step = 0
        while step < scenario.num_steps:
            # A planner keeps its cycle: it waits for the next tick, and when an answer came
            # late it takes the tracker's newest frame, skipping the scenario's steps between.
            time.sleep(max(0.0, start + step * period_s - time.monotonic()))
            sent = time.monotonic()
            if args.duration and sent - start >= args.duration:
                break
            answer = session.send(scenario.timestamp_ns(step), scenario.frame_objects(step))
            latencies_ms.append((time.monotonic() - sent) * 1000)
            print(describe(step, answer, latencies_ms[-1], scenario.focal_track_id), flush=True)
            step = max(step + 1, int((time.monotonic() - start) / period_s))
        reconnects = session.reconnects
    if latencies_ms:
        print(f"{len(latencies_ms)} frames: latency median {statistics.median(latencies_ms):.1f} "
              f"ms, max {max(latencies_ms):.1f} ms; {reconnects} reconnects")
    return 0


def main(argv):
    args = parse_args(argv)
    try:
        return run(args)
    except hivt_client.HivtError as error:
        print(f"planner_loop: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
