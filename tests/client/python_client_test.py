#!/usr/bin/env python3
"""hivt_client (client/python) against real hivt-server processes serving the bundled trained
models: Predict through the wrapper, a session answering every frame, a session that reopens
on another server or on a restarted one with replay and keeps its mode ids, and the planner
loop example. Run by ctest with the generated stubs and client/python on PYTHONPATH."""

import argparse
import ctypes
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import unittest

import grpc

import hivt_client
from hivt_client import av2

# Generous: an ASan build on a busy 2-core machine starts slowly; every wait ends early.
START_TIMEOUT_S = 120.0
EXAMPLE_TIMEOUT_S = 120.0
SCENE_DIR = os.path.join("data", "scenes", "0a1e6f0a-1817-4a98-b02e-db8c9327d151")
# Session frames: steps of the scene's history, each track new at the first.
FIRST_STEP = 40
# Answers may be slow (HiVT on an ASan build), never refused for lateness.
FRAME_DEADLINE_MS = 10000

ARGS = None
SERVER = None  # shared by the tests that need no server of their own
SCENARIO = None
MAP_JSON = None


def die_with_parent():
    # The server goes if this script is killed (a ctest timeout sends SIGKILL).
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class ServerProcess:
    """A hivt-server with its default config (the bundled trained models) on loopback. A
    thread reads its log; the server logs server_started once it serves."""

    def __init__(self, listen="127.0.0.1:0"):
        env = dict(os.environ)
        env["ASAN_OPTIONS"] = "detect_leaks=0:" + env.get("ASAN_OPTIONS", "")
        self._process = subprocess.Popen(
            [ARGS.server, "--listen", listen, "--metrics-listen", "127.0.0.1:0"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
            preexec_fn=die_with_parent)
        self._log = []
        self._started = threading.Event()
        self.address = None
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        if not self._started.wait(START_TIMEOUT_S) or self.address is None:
            self.kill()
            raise AssertionError(f"hivt-server did not start within {START_TIMEOUT_S:.0f} s:\n"
                                 f"{self.log_tail()}")

    def _read(self):
        for line in self._process.stdout:
            text = line.decode(errors="replace")
            self._log.append(text)
            found = re.search(r"server_started listen=(\S+)", text)
            if found:
                self.address = found.group(1)
                self._started.set()
        self._started.set()  # it exited

    def kill(self):
        self._process.kill()
        self._process.wait()
        self._reader.join()
        self._process.stdout.close()

    def log_tail(self, lines=30):
        return "".join(self._log[-lines:])


def setUpModule():
    global SERVER, SCENARIO, MAP_JSON
    SCENARIO = av2.read_scenario(os.path.join(ARGS.source_dir, SCENE_DIR, "scenario.csv"))
    with open(av2.map_beside(os.path.join(ARGS.source_dir, SCENE_DIR, "scenario.csv")), "rb") as f:
        MAP_JSON = f.read()
    SERVER = ServerProcess()


def tearDownModule():
    if SERVER is not None:
        SERVER.kill()


def new_session(targets):
    return hivt_client.Session(targets, SCENARIO.session_scene(MAP_JSON),
                               frame_deadline_ms=FRAME_DEADLINE_MS)


def send_step(session, step):
    return session.send(SCENARIO.timestamp_ns(step), SCENARIO.frame_objects(step))


def mode_ids(answer):
    """Each forecast agent's mode ids, most probable first."""
    return {agent.track_id: [trajectory.mode_id for trajectory in agent.trajectories]
            for agent in answer.forecast.agents}


class PredictTest(unittest.TestCase):
    def test_predict_forecasts_the_focal_agent_of_a_bundled_scene(self):
        response = hivt_client.predict(SERVER.address, [SCENARIO.scene(MAP_JSON)])

        self.assertEqual(len(response.scenes), 1)
        forecast = response.scenes[0]
        self.assertEqual(forecast.scene_id, SCENARIO.scenario_id)
        self.assertTrue(forecast.map_version.startswith("hd:"), forecast.map_version)
        self.assertFalse(forecast.fallback, forecast.fallback_reason)
        focal = [a for a in forecast.agents if a.track_id == SCENARIO.focal_track_id]
        self.assertEqual(len(focal), 1, [a.track_id for a in forecast.agents])
        self.assertEqual(len(focal[0].trajectories), 6)
        self.assertAlmostEqual(sum(t.probability for t in focal[0].trajectories), 1.0, places=5)

    def test_predict_raises_the_status_naming_the_bad_field(self):
        scene = SCENARIO.scene(MAP_JSON)
        focal = [a.track_id for a in scene.agents].index(SCENARIO.focal_track_id)
        scene.agents[focal].states[-1].x = float("nan")

        with self.assertRaises(hivt_client.HivtError) as raised:
            hivt_client.predict(SERVER.address, [scene])

        self.assertEqual(raised.exception.code, grpc.StatusCode.INVALID_ARGUMENT)
        self.assertEqual(raised.exception.reason, "invalid_history")
        self.assertIn(f"scenes[0].agents[{focal}].states[49].x", raised.exception.details)


class SessionTest(unittest.TestCase):
    def test_a_session_answers_every_frame_with_mode_ids(self):
        answers = []
        with new_session(SERVER.address) as session:
            self.assertTrue(session.opened.session_id)
            self.assertTrue(session.opened.map.content_id.startswith("sha256:"))
            for step in range(FIRST_STEP, FIRST_STEP + 6):
                answers.append(send_step(session, step))

        for step, answer in zip(range(FIRST_STEP, FIRST_STEP + 6), answers):
            self.assertEqual(answer.timestamp_ns, SCENARIO.timestamp_ns(step))
            self.assertEqual(answer.status.code, 0, answer.status.message)
            self.assertEqual(answer.forecast.scene_id, SCENARIO.scenario_id)
        # The first frame has one observation per track: nothing to forecast from yet.
        focal = [mode_ids(answer).get(SCENARIO.focal_track_id) for answer in answers[1:]]
        for ids in focal:
            self.assertEqual(len(ids), 6)
            self.assertNotIn(0, ids)
            self.assertEqual(len(set(ids)), 6, ids)
        self.assertFalse(answers[-1].modes_restarted)
        self.assertTrue(set(focal[-1]) & set(focal[-2]),
                        f"no focal mode continued from one frame to the next: {focal}")

    def test_frames_sent_without_waiting_are_answered_or_counted_as_skipped(self):
        steps = range(FIRST_STEP, FIRST_STEP + 4)
        with new_session(SERVER.address) as session:
            for step in steps[:-1]:
                session.send_nowait(SCENARIO.timestamp_ns(step), SCENARIO.frame_objects(step))
            last = send_step(session, steps[-1])
            answers = session.poll() + [last]

        timestamps = [answer.timestamp_ns for answer in answers]
        self.assertEqual(timestamps, sorted(timestamps))
        self.assertEqual(timestamps[-1], SCENARIO.timestamp_ns(steps[-1]))
        self.assertEqual(len(answers) + sum(a.skipped_frames for a in answers), len(steps))


class ReconnectTest(unittest.TestCase):
    """A session's state is a function of its frames: a session reopened with replay and its
    last forecast answers as one that never moved."""

    def reference_answers(self, steps):
        with new_session(SERVER.address) as session:
            return [send_step(session, step) for step in steps]

    def test_a_session_moved_to_another_server_keeps_its_mode_ids(self):
        steps = list(range(FIRST_STEP, FIRST_STEP + 6))
        reference = self.reference_answers(steps)
        first = ServerProcess()
        try:
            with new_session([first.address, SERVER.address]) as session:
                before = [send_step(session, step) for step in steps[:-1]]
                first.kill()
                after = send_step(session, steps[-1])
        finally:
            first.kill()

        self.assertEqual(session.reconnects, 1)
        self.assertEqual(session.target, SERVER.address)
        self.assertEqual([mode_ids(a) for a in before], [mode_ids(a) for a in reference[:-1]])
        self.assertEqual(after.status.code, 0, after.status.message)
        self.assertFalse(after.modes_restarted)
        self.assertEqual(mode_ids(after), mode_ids(reference[-1]))
        continued = (set(mode_ids(after)[SCENARIO.focal_track_id])
                     & set(mode_ids(before[-1])[SCENARIO.focal_track_id]))
        self.assertTrue(continued, "no focal mode id continued across the reconnect")

    def test_a_session_reopens_on_a_server_restarted_at_its_address(self):
        steps = list(range(FIRST_STEP, FIRST_STEP + 4))
        reference = self.reference_answers(steps)
        listen = f"127.0.0.1:{free_port()}"
        server = ServerProcess(listen)
        try:
            with new_session(listen) as session:
                for step in steps[:-1]:
                    send_step(session, step)
                server.kill()
                server = ServerProcess(listen)
                # The restarted server holds no map: the reopen names it, then sends its bytes.
                after = send_step(session, steps[-1])
        finally:
            server.kill()

        self.assertEqual(session.reconnects, 1)
        self.assertEqual(after.status.code, 0, after.status.message)
        self.assertFalse(after.modes_restarted)
        self.assertFalse(after.forecast.fallback, after.forecast.fallback_reason)
        self.assertEqual(after.forecast.map_version, reference[-1].forecast.map_version)
        self.assertEqual(mode_ids(after), mode_ids(reference[-1]))


class ExampleTest(unittest.TestCase):
    def test_the_planner_loop_runs_for_two_seconds(self):
        example = os.path.join(ARGS.source_dir, "examples", "planner_loop.py")

        result = subprocess.run(
            [sys.executable, example, "--server", SERVER.address, "--duration", "2",
             "--deadline-ms", str(FRAME_DEADLINE_MS)],
            capture_output=True, text=True, timeout=EXAMPLE_TIMEOUT_S)

        self.assertEqual(result.returncode, 0, result.stdout + result.stderr)
        self.assertRegex(result.stdout, r"step +\d+ +[\d.]+ ms +focal \S+: mode \d+ p=0\.\d+")
        self.assertRegex(result.stdout, r"\d+ frames: latency median")


def main():
    global ARGS
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--server", required=True, help="the hivt-server binary")
    parser.add_argument("--source-dir", required=True, help="the repository")
    ARGS, rest = parser.parse_known_args()
    unittest.main(argv=[sys.argv[0], *rest], verbosity=2)


if __name__ == "__main__":
    main()
