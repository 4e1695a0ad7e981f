"""Planner sessions: PredictionService.StreamForecasts (docs/api.md section 5) behind a
synchronous helper that reconnects with replay when the stream is lost."""

import collections
import functools
import itertools
import queue
import threading
import time

import grpc

from hivt.v1 import prediction_service_pb2_grpc, scene_pb2, session_pb2

from .client import open_channel
from .errors import HivtError, status_code

# sessions.max_replay_frames: the most frames a reopen may replay.
MAX_REPLAY_FRAMES = 100
# Stream ends after which the session is rebuilt elsewhere: connection loss, a draining server
# (shutting_down), an idle session (session_idle).
_RECONNECT_CODES = frozenset({grpc.StatusCode.UNAVAILABLE})
# A proxy (nginx) that loses the replica behind a stream already answering resets the stream:
# gRPC reports INTERNAL with this text. Only that INTERNAL is a lost stream; any other is a
# server error and is raised.
_STREAM_RESET_PREFIX = "Received RST_STREAM"


def _stream_lost(end):
    return end.code in _RECONNECT_CODES or (
        end.code == grpc.StatusCode.INTERNAL and (end.details or "").startswith(_STREAM_RESET_PREFIX))

# A session channel retries a lost connection quickly: a restarted replica should be found
# within a second, not after gRPC's default backoff of up to two minutes.
_CHANNEL_OPTIONS = (("grpc.initial_reconnect_backoff_ms", 100),
                    ("grpc.min_reconnect_backoff_ms", 100), ("grpc.max_reconnect_backoff_ms", 1000))
# How long one target may take to accept a connection before the next target is tried.
_CONNECT_ATTEMPT_S = 2.0
# The pause after every target refused a reopen, doubling up to the longest.
_FIRST_ROUND_PAUSE_S = 0.1
_LONGEST_ROUND_PAUSE_S = 1.0

_End = collections.namedtuple("_End", "code details trailing_metadata")


def _closes_on_error(method):
    """A HivtError ends the session: its stream is dropped, and a later call finds it closed."""

    @functools.wraps(method)
    def ending_on_error(session, *args, **kwargs):
        try:
            return method(session, *args, **kwargs)
        except HivtError:
            session._closed = True
            session._drop_stream()
            raise

    return ending_on_error


class Session:
    """One planner session: open it, send one frame per tracker cycle, get its answer back.

        with Session("127.0.0.1:50051", scene) as session:
            answer = session.send(timestamp_ns, objects)  # a FrameAnswer

    targets: "HOST:PORT" or a list of them. A stream lost with UNAVAILABLE (connection lost, the
    server draining, the session idle) or silent for answer_timeout_s is reopened, on the next
    target of the list, with the last max_replay_frames frames sent and the last forecast, so
    that the server rebuilds the session and mode ids continue; the frame that was unanswered is
    sent again. Other stream-ending statuses raise HivtError and close the session, as does no
    target opening or reopening it within reconnect_timeout_s.

    scene: the hivt.v1.Scene of the SessionOpen (no agents): city, frame, map source and the HD
    map, inline or as content_id. An inline map is sent once; a reopen names it by the
    content_id the server answered and sends the bytes again only if that server lacks them.

    One thread uses a session at a time.
    """

    def __init__(self, targets, scene, frame_deadline_ms=0, max_replay_frames=MAX_REPLAY_FRAMES,
                 answer_timeout_s=10.0, reconnect_timeout_s=30.0, credentials=None):
        self._targets = [targets] if isinstance(targets, str) else list(targets)
        if not self._targets:
            raise ValueError("a session needs at least one target")
        self._scene = scene_pb2.Scene()
        self._scene.CopyFrom(scene)
        self._frame_deadline_ms = frame_deadline_ms
        self._answer_timeout_s = answer_timeout_s
        self._reconnect_timeout_s = reconnect_timeout_s
        self._credentials = credentials
        self._target_index = 0
        self._stream = None
        self._closed = False
        # Frames sent, oldest first, whose observations the server holds or will: a reopen's replay.
        self._frames = collections.deque(maxlen=max_replay_frames)
        # Frames sent on the current stream and not answered yet, in frame order.
        self._unanswered = collections.deque()
        # Answers that came while send() waited for a later frame's, for poll().
        self._ready = collections.deque()
        # The SessionOpened of the current stream.
        self.opened = None
        # The forecast of the last answer with status OK, sent with a reopen.
        self.previous_forecast = None
        self.reconnects = 0

    @property
    def target(self):
        return self._targets[self._target_index]

    @_closes_on_error
    def open(self):
        """Opens the stream if it is not open; the SessionOpened."""
        if self._closed:
            raise ValueError("the session is closed")
        if self._stream is None:
            self._connect(replay=[])
        return self.opened

    @_closes_on_error
    def send(self, timestamp_ns, objects):
        """Sends one frame (hivt.v1.TrackedObject objects) and waits for its FrameAnswer.

        A frame the server refuses (answer.status.code not 0) leaves the session open.
        """
        frame = self.send_nowait(timestamp_ns, objects)
        while True:
            answered, answer = self._next_answer(block=True)
            if answered is frame:
                return answer
            self._ready.append(answer)

    @_closes_on_error
    def send_nowait(self, timestamp_ns, objects):
        """Sends one frame without waiting and returns it (a SessionFrame); poll() returns the
        answers as they come. A frame sent while another waits replaces it (docs/api.md 5.2), so
        some frames get no answer."""
        self.open()
        frame = session_pb2.SessionFrame(timestamp_ns=timestamp_ns, objects=list(objects))
        self._frames.append(frame)
        self._unanswered.append(frame)
        self._stream.write(session_pb2.SessionRequest(frame=frame))
        return frame

    @_closes_on_error
    def poll(self):
        """The answers that have come since the last call, oldest first; blocks only to reopen
        a lost stream."""
        answers = list(self._ready)
        self._ready.clear()
        while self._stream is not None and self._unanswered:
            _, answer = self._next_answer(block=False)
            if answer is None:
                break
            answers.append(answer)
        return answers

    def close(self):
        """Half-closes the stream: the server answers the frame in flight (kept for poll()),
        then ends the call; a frame still waiting gets no answer."""
        if self._closed:
            return
        self._closed = True
        if self._stream is None:
            return
        self._stream.half_close()
        deadline = time.monotonic() + self._answer_timeout_s
        while True:
            response = self._stream.next(max(0.0, deadline - time.monotonic()))
            if response is None or isinstance(response, _End):
                break
            if response.WhichOneof("kind") == "frame":
                self._note_answer(response.frame)
                self._ready.append(response.frame)
        self._unanswered.clear()
        self._drop_stream()

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, exc_type, exc, traceback):
        if exc_type is None:
            self.close()
        else:
            self._closed = True
            self._drop_stream()

    def _next_answer(self, block):
        """(the frame answered, its FrameAnswer), or (None, None) when not blocking and none has
        come. Reopens a lost stream and raises HivtError for other stream ends."""
        while True:
            if block:
                response = self._stream.next(self._answer_timeout_s)
                if response is None:
                    self._reconnect()
                    continue
            else:
                response = self._stream.next(None)
                if response is None:
                    return None, None
            if isinstance(response, _End):
                if _stream_lost(response):
                    self._reconnect()
                    continue
                raise _stream_error(response)
            if response.WhichOneof("kind") != "frame":
                raise HivtError(grpc.StatusCode.INTERNAL, "a second SessionOpened on the stream")
            return self._note_answer(response.frame), response.frame

    def _note_answer(self, answer):
        """Books `answer` and returns the frame it answers. Answers come in frame order; the
        unanswered frames before it were skipped, their observations kept."""
        while self._unanswered:
            frame = self._unanswered.popleft()
            if frame.timestamp_ns == answer.timestamp_ns:
                break
        else:
            raise HivtError(grpc.StatusCode.INTERNAL,
                            f"an answer for frame {answer.timestamp_ns}, which was not sent")
        if status_code(answer.status.code) == grpc.StatusCode.OK:
            self.previous_forecast = answer.forecast
        elif not _frame_was_applied(answer.status) and frame in self._frames:
            self._frames.remove(frame)
        return frame

    def _reconnect(self):
        """Reopens the session, from the next target on, with the frames sent as replay; the
        newest frame, if unanswered, is sent again as a frame so that it gets its answer."""
        pending = self._unanswered[-1] if self._unanswered else None
        replay = [frame for frame in self._frames if frame is not pending]
        self._drop_stream()
        self._unanswered.clear()
        self._target_index = (self._target_index + 1) % len(self._targets)
        self._connect(replay)
        self.reconnects += 1
        if pending is not None:
            self._unanswered.append(pending)
            self._stream.write(session_pb2.SessionRequest(frame=pending))

    def _connect(self, replay):
        scene = self._scene
        content_id = self.opened.map.content_id if self.opened is not None else ""
        if content_id and self._scene.hd_map.WhichOneof("source") == "av2_map_json":
            scene = scene_pb2.Scene()
            scene.CopyFrom(self._scene)
            scene.hd_map.content_id = content_id
        deadline = time.monotonic() + self._reconnect_timeout_s
        pause_s = _FIRST_ROUND_PAUSE_S
        for attempt in itertools.count(1):
            open_request = session_pb2.SessionRequest(open=session_pb2.SessionOpen(
                scene=scene, replay_frames=replay, previous_forecast=self.previous_forecast,
                frame_deadline_ms=self._frame_deadline_ms))
            end = self._open_on(self.target, open_request, deadline)
            if end is None:
                return
            if not _stream_lost(end):
                if scene is not self._scene and end.code == grpc.StatusCode.NOT_FOUND:
                    scene = self._scene  # that server does not hold the map: send its bytes
                    continue
                raise _stream_error(end)
            remaining_s = deadline - time.monotonic()
            if remaining_s <= 0:
                raise HivtError(end.code, f"no server of {self._targets} opened the session within "
                                f"{self._reconnect_timeout_s} s; the last: {end.details}")
            self._target_index = (self._target_index + 1) % len(self._targets)
            if attempt % len(self._targets) == 0:
                time.sleep(min(pause_s, remaining_s))
                pause_s = min(2 * pause_s, _LONGEST_ROUND_PAUSE_S)

    def _open_on(self, target, open_request, deadline):
        """Opens the stream on `target`: None, or the _End of an attempt that failed."""
        channel = open_channel(target, self._credentials, _CHANNEL_OPTIONS)
        try:
            attempt_s = min(_CONNECT_ATTEMPT_S, max(0.0, deadline - time.monotonic()))
            grpc.channel_ready_future(channel).result(timeout=attempt_s)
        except grpc.FutureTimeoutError:
            channel.close()
            return _End(grpc.StatusCode.UNAVAILABLE, f"{target}: no connection", ())
        stream = _Stream(channel, open_request)
        response = stream.next(self._answer_timeout_s)
        if response is None:
            stream.cancel()
            return _End(grpc.StatusCode.UNAVAILABLE,
                        f"{target}: no SessionOpened within {self._answer_timeout_s} s", ())
        if isinstance(response, _End):
            stream.cancel()
            return response
        if response.WhichOneof("kind") != "opened":
            stream.cancel()
            raise HivtError(grpc.StatusCode.INTERNAL, f"{target}: the stream began with a frame")
        self._stream = stream
        self.opened = response.opened
        return None

    def _drop_stream(self):
        if self._stream is not None:
            self._stream.cancel()
            self._stream = None


class _Stream:
    """One StreamForecasts call on a channel of its own. The caller's thread writes requests;
    a reader thread queues the responses, then the call's _End."""

    def __init__(self, channel, open_request):
        self._channel = channel
        self._requests = queue.SimpleQueue()
        self._requests.put(open_request)
        self._responses = queue.SimpleQueue()
        stub = prediction_service_pb2_grpc.PredictionServiceStub(channel)
        self._call = stub.StreamForecasts(self._outgoing())
        self._reader = threading.Thread(target=self._read, name="hivt-session-reader",
                                        daemon=True)
        self._reader.start()

    def write(self, request):
        self._requests.put(request)

    def half_close(self):
        self._requests.put(None)

    def next(self, timeout_s):
        """The next response or _End; None when none comes within timeout_s (None: at once)."""
        try:
            if timeout_s is None:
                return self._responses.get_nowait()
            return self._responses.get(timeout=timeout_s)
        except queue.Empty:
            return None

    def cancel(self):
        self._call.cancel()
        self._requests.put(None)
        self._reader.join(timeout=5.0)
        self._channel.close()

    def _outgoing(self):
        while True:
            request = self._requests.get()
            if request is None:
                return
            yield request

    def _read(self):
        try:
            for response in self._call:
                self._responses.put(response)
            end = _End(grpc.StatusCode.OK, "", ())
        except grpc.RpcError as error:
            end = _End(error.code(), error.details(), error.trailing_metadata())
        self._responses.put(end)


def _frame_was_applied(status):
    """False for the refusals after which the server added nothing of the frame (docs/api.md
    5.2): an invalid frame, or one over the session's track limit."""
    code = status_code(status.code)
    if code == grpc.StatusCode.INVALID_ARGUMENT:
        return False
    return not (code == grpc.StatusCode.RESOURCE_EXHAUSTED and status.reason == "session_limit")


def _stream_error(end):
    if end.code == grpc.StatusCode.OK:
        return HivtError(grpc.StatusCode.UNKNOWN, "the server ended the stream (OK) unasked")
    return HivtError(end.code, end.details, end.trailing_metadata)
