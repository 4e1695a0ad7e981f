#!/usr/bin/env python3
"""hivt_client.Session's reopen bookkeeping against scripted in-process StreamForecasts
servers: what a reopen replays, which forecast and map it names, and which stream ends it
raises. python_client_test checks the same helper against the real hivt-server."""

import concurrent.futures
import threading
import unittest

import grpc

import hivt_client
from hivt.v1 import (forecast_pb2, prediction_service_pb2_grpc, scene_pb2,
                     session_pb2)

CONTENT_ID = "sha256:" + "ab" * 32
MAP_JSON = b'{"lane_segments": {}}'


class ScriptedService(prediction_service_pb2_grpc.PredictionServiceServicer):
    """Answers every frame with a forecast naming its timestamp and records each open. As told,
    it ends a stream on receiving a frame (`end_at[timestamp]` = (code, message)), or answers
    nothing more on it (`silent_at`)."""

    def __init__(self, holds_map=True):
        self.holds_map = holds_map
        self.opens = []
        self.end_at = {}
        self.refuse = set()  # timestamps answered INVALID_ARGUMENT
        self.silent_at = set()

    def StreamForecasts(self, requests, context):
        first = next(requests)
        self.opens.append(first.open)
        if first.open.scene.hd_map.content_id and not self.holds_map:
            context.abort(grpc.StatusCode.NOT_FOUND, "map_unavailable: open.scene.hd_map."
                          "content_id: not held; send the map inline")
        yield session_pb2.SessionResponse(opened=session_pb2.SessionOpened(
            session_id=f"s{len(self.opens)}", map=forecast_pb2.MapUsed(content_id=CONTENT_ID)))
        for request in requests:
            timestamp = request.frame.timestamp_ns
            if timestamp in self.end_at:
                code, message = self.end_at.pop(timestamp)
                context.abort(code, message)
            if timestamp in self.silent_at:
                self.silent_at.remove(timestamp)
                ended = threading.Event()
                context.add_callback(ended.set)
                ended.wait()
                return
            answer = session_pb2.FrameAnswer(timestamp_ns=timestamp)
            if timestamp in self.refuse:
                answer.status.code = grpc.StatusCode.INVALID_ARGUMENT.value[0]
                answer.status.reason = "invalid_frame"
            else:
                answer.forecast.scene_id = f"at {timestamp}"
            yield session_pb2.SessionResponse(frame=answer)


class Server:
    def __init__(self, service):
        self.service = service
        self._server = grpc.server(concurrent.futures.ThreadPoolExecutor(max_workers=4))
        prediction_service_pb2_grpc.add_PredictionServiceServicer_to_server(service, self._server)
        self.address = f"127.0.0.1:{self._server.add_insecure_port('127.0.0.1:0')}"
        self._server.start()

    def stop(self):
        self._server.stop(grace=None)


def open_scene():
    scene = scene_pb2.Scene(scene_id="planner", city=scene_pb2.CITY_PITTSBURGH)
    scene.hd_map.av2_map_json = MAP_JSON
    return scene


def car(x):
    return session_pb2.TrackedObject(track_id="car", object_type=scene_pb2.OBJECT_TYPE_VEHICLE,
                                     x=x, y=0.0)


class SessionReopenTest(unittest.TestCase):
    def setUp(self):
        self.servers = []

    def tearDown(self):
        for server in self.servers:
            server.stop()

    def start(self, **options):
        server = Server(ScriptedService(**options))
        self.servers.append(server)
        return server

    def test_a_reopen_replays_the_answered_frames_and_resends_the_unanswered_one(self):
        first, second = self.start(), self.start()
        first.service.end_at[4] = (grpc.StatusCode.UNAVAILABLE, "shutting_down: draining")
        with hivt_client.Session([first.address, second.address], open_scene()) as session:
            for timestamp in (1, 2, 3):
                session.send(timestamp, [car(timestamp)])
            answer = session.send(4, [car(4)])

        self.assertEqual(answer.forecast.scene_id, "at 4")
        self.assertEqual(session.reconnects, 1)
        self.assertEqual(session.target, second.address)
        (reopen,) = second.service.opens
        self.assertEqual([frame.timestamp_ns for frame in reopen.replay_frames], [1, 2, 3])
        self.assertEqual(reopen.replay_frames[2].objects[0].x, 3.0)
        self.assertEqual(reopen.previous_forecast.scene_id, "at 3")
        self.assertEqual(reopen.scene.hd_map.content_id, CONTENT_ID)

    def test_a_reopen_sends_the_map_bytes_to_a_server_without_them(self):
        first, second = self.start(), self.start(holds_map=False)
        first.service.end_at[2] = (grpc.StatusCode.UNAVAILABLE, "connection lost")
        with hivt_client.Session([first.address, second.address], open_scene()) as session:
            session.send(1, [car(1)])
            answer = session.send(2, [car(2)])

        self.assertEqual(answer.forecast.scene_id, "at 2")
        self.assertEqual([o.scene.hd_map.WhichOneof("source") for o in second.service.opens],
                         ["content_id", "av2_map_json"])
        self.assertEqual(second.service.opens[1].scene.hd_map.av2_map_json, MAP_JSON)
        self.assertEqual(first.service.opens[0].scene.hd_map.av2_map_json, MAP_JSON)

    def test_a_refused_frame_is_left_out_of_the_replay(self):
        server = self.start()
        server.service.refuse.add(2)
        server.service.end_at[4] = (grpc.StatusCode.UNAVAILABLE, "session_idle: idle")
        with hivt_client.Session(server.address, open_scene()) as session:
            for timestamp in (1, 2, 3):
                session.send(timestamp, [car(timestamp)])
            session.send(4, [car(4)])

        reopen = server.service.opens[1]
        self.assertEqual([frame.timestamp_ns for frame in reopen.replay_frames], [1, 3])
        self.assertEqual(reopen.previous_forecast.scene_id, "at 3")

    def test_a_stream_silent_for_the_answer_timeout_is_reopened(self):
        server = self.start()
        server.service.silent_at.add(2)
        with hivt_client.Session(server.address, open_scene(), answer_timeout_s=0.5) as session:
            session.send(1, [car(1)])
            answer = session.send(2, [car(2)])

        self.assertEqual(answer.forecast.scene_id, "at 2")
        self.assertEqual(session.reconnects, 1)
        self.assertEqual([f.timestamp_ns for f in server.service.opens[1].replay_frames], [1])

    def test_answers_to_frames_sent_without_waiting_come_by_poll_after_close(self):
        server = self.start()
        session = hivt_client.Session(server.address, open_scene())
        for timestamp in (1, 2, 3):
            session.send_nowait(timestamp, [car(timestamp)])
        session.close()

        self.assertEqual([a.timestamp_ns for a in session.poll()], [1, 2, 3])
        self.assertEqual(session.poll(), [])

    def test_the_replay_holds_at_most_max_replay_frames(self):
        server = self.start()
        server.service.end_at[6] = (grpc.StatusCode.UNAVAILABLE, "connection lost")
        with hivt_client.Session(server.address, open_scene(), max_replay_frames=3) as session:
            for timestamp in range(1, 7):
                session.send(timestamp, [car(timestamp)])

        reopen = server.service.opens[1]
        self.assertEqual([frame.timestamp_ns for frame in reopen.replay_frames], [4, 5])

    def test_a_stream_reset_by_a_proxy_is_reopened_but_another_internal_error_is_raised(self):
        # nginx resets a stream whose replica died after answering: INTERNAL "Received
        # RST_STREAM ...", a lost stream like UNAVAILABLE.
        first, second = self.start(), self.start()
        first.service.end_at[2] = (grpc.StatusCode.INTERNAL,
                                   "Received RST_STREAM with error code 2")
        second.service.end_at[3] = (grpc.StatusCode.INTERNAL, "internal: a bug")
        with hivt_client.Session([first.address, second.address], open_scene()) as session:
            session.send(1, [car(1)])
            self.assertEqual(session.send(2, [car(2)]).forecast.scene_id, "at 2")
            self.assertEqual(session.reconnects, 1)
            with self.assertRaises(hivt_client.HivtError) as raised:
                session.send(3, [car(3)])
        self.assertEqual(raised.exception.code, grpc.StatusCode.INTERNAL)

    def test_a_stream_ending_error_raises_its_status(self):
        server = self.start()
        server.service.end_at[2] = (grpc.StatusCode.RESOURCE_EXHAUSTED,
                                    "session_limit: the session holds over 64 MiB")
        with hivt_client.Session(server.address, open_scene()) as session:
            session.send(1, [car(1)])
            with self.assertRaises(hivt_client.HivtError) as raised:
                session.send(2, [car(2)])

        self.assertEqual(raised.exception.code, grpc.StatusCode.RESOURCE_EXHAUSTED)
        self.assertEqual(raised.exception.reason, "session_limit")
        self.assertEqual(len(server.service.opens), 1)
        with self.assertRaisesRegex(ValueError, "closed"):
            session.send(3, [car(3)])

    def test_no_server_to_reopen_on_raises_unavailable_within_the_timeout(self):
        server = self.start()
        session = hivt_client.Session(server.address, open_scene(), reconnect_timeout_s=1.0)
        session.send(1, [car(1)])
        server.stop()

        with self.assertRaises(hivt_client.HivtError) as raised:
            session.send(2, [car(2)])

        self.assertEqual(raised.exception.code, grpc.StatusCode.UNAVAILABLE)
        self.assertIn("within 1.0 s", raised.exception.details)


if __name__ == "__main__":
    unittest.main()
