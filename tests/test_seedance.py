"""The Seedance client against a loopback HTTP server that answers the Ark content-generation
endpoints (``POST /api/v3/contents/generations/tasks``, ``GET .../tasks/{id}``) and serves the
MP4: success, failed task, generation timeout, request timeout, transient errors, malformed answers."""

from __future__ import annotations

import base64
import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import cv2
import numpy as np
import pytest

# The Ark SDK is a test extra (pip install '.[test]'): a missing SDK fails the run instead of skipping 17 tests.
import volcenginesdkarkruntime  # noqa: E402, F401

from genhoi.errors import GenhoiError, InvalidInputError  # noqa: E402
from genhoi.sources import get_video_source  # noqa: E402
from genhoi.sources.seedance import (  # noqa: E402
    SeedanceConfigError,
    SeedanceProtocolError,
    SeedanceRequestError,
    SeedanceTaskFailedError,
    SeedanceTimeoutError,
    SeedanceVideoSource,
)
from genhoi.video import Video, write_video  # noqa: E402

API = "/api/v3"
KEY = "test-key-123"


class FakeArk:
    """Scenario state shared with the handler."""

    def __init__(self, video_bytes: bytes):
        self.video_bytes = video_bytes
        self.requests: list[tuple[str, str, dict | None, dict]] = []
        self.statuses = ["queued", "running", "succeeded"]
        self.create_failures: list[int] = []  # HTTP statuses to answer before succeeding
        self.create_body: bytes | None = None  # raw body override for create
        self.get_body: bytes | None = None
        self.failure = {"code": "InputImageSensitiveContentDetected", "message": "the image was rejected"}
        self.video_url = None
        self.delay_s = 0.0
        self.polls = 0


def make_handler(state: FakeArk):
    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args):  # quiet
            pass

        def _send(self, status: int, body: bytes, content_type: str = "application/json") -> None:
            self.send_response(status)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def do_POST(self):  # noqa: N802
            length = int(self.headers.get("Content-Length", 0))
            body = json.loads(self.rfile.read(length) or b"{}")
            state.requests.append(("POST", self.path, body, dict(self.headers)))
            if state.delay_s:
                time.sleep(state.delay_s)
            if self.path != f"{API}/contents/generations/tasks":
                return self._send(404, b'{"error": {"code": "NotFound", "message": "no route"}}')
            if self.headers.get("Authorization") != f"Bearer {KEY}":
                return self._send(401, b'{"error": {"code": "AuthenticationError", "message": "bad key"}}')
            if state.create_failures:
                status = state.create_failures.pop(0)
                return self._send(status, b'{"error": {"code": "ServerOverloaded", "message": "try later"}}')
            if state.create_body is not None:
                return self._send(200, state.create_body)
            return self._send(200, json.dumps({"id": "cgt-2026-abc"}).encode())

        def do_GET(self):  # noqa: N802
            state.requests.append(("GET", self.path, None, dict(self.headers)))
            if self.path == "/files/video.mp4":
                return self._send(200, state.video_bytes, "video/mp4")
            if self.path != f"{API}/contents/generations/tasks/cgt-2026-abc":
                return self._send(404, b'{"error": {"code": "NotFound", "message": "no task"}}')
            if state.get_body is not None:
                return self._send(200, state.get_body)
            status = state.statuses[min(state.polls, len(state.statuses) - 1)]
            state.polls += 1
            task = {"id": "cgt-2026-abc", "model": "doubao-seedance-2-0-260128", "status": status,
                    "created_at": 1, "updated_at": 2}  # fmt: skip
            if status == "succeeded":
                task["content"] = {"video_url": state.video_url}
                task["framespersecond"] = 24
            if status == "failed":
                task["error"] = state.failure
            return self._send(200, json.dumps(task).encode())

    return Handler


@pytest.fixture(scope="module")
def video_bytes(tmp_path_factory) -> bytes:
    rng = np.random.default_rng(0)
    frames = np.zeros((12, 96, 128, 3), dtype=np.uint8)
    for i in range(len(frames)):
        frames[i, :, : 10 * (i + 1)] = (200, 60, 30)
        frames[i] += rng.integers(0, 5, frames[i].shape, dtype=np.uint8)
    path = tmp_path_factory.mktemp("seedance") / "generated.mp4"
    write_video(path, Video(frames, 24.0))
    return path.read_bytes()


@pytest.fixture()
def server(video_bytes, monkeypatch):
    monkeypatch.setenv("NO_PROXY", "127.0.0.1,localhost")
    monkeypatch.setenv("no_proxy", "127.0.0.1,localhost")
    state = FakeArk(video_bytes)
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), make_handler(state))
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    host, port = httpd.server_address
    state.base_url = f"http://{host}:{port}{API}"
    state.video_url = f"http://{host}:{port}/files/video.mp4"
    yield state
    httpd.shutdown()
    httpd.server_close()


class FakeTime:
    """Injected clock + sleep: the client's waits advance a virtual clock instead of blocking."""

    def __init__(self):
        self.now = 0.0
        self.sleeps: list[float] = []

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds

    def clock(self) -> float:
        return self.now


def first_frame() -> np.ndarray:
    frame = np.zeros((48, 64, 3), dtype=np.uint8)
    frame[:, :32] = (255, 0, 0)
    return frame


def client(server, fake: FakeTime, **settings) -> SeedanceVideoSource:
    settings.setdefault("poll_interval_s", 2.0)
    settings.setdefault("backoff_s", 0.5)
    return SeedanceVideoSource(api_key=KEY, base_url=server.base_url, sleep=fake.sleep, clock=fake.clock, **settings)


def test_success_flow_sends_the_documented_request_and_returns_the_video(server):
    fake = FakeTime()
    video = client(server, fake).generate(first_frame(), "a robot lifts a box", duration_s=5.0)
    # the video comes back decoded and resized to the first frame's size
    assert video.frames.shape == (12, 48, 64, 3)
    assert video.fps == pytest.approx(24.0)
    method, path, body, headers = server.requests[0]
    assert (method, path) == ("POST", f"{API}/contents/generations/tasks")
    assert headers["Authorization"] == f"Bearer {KEY}"
    assert body["model"] == "doubao-seedance-2-0-260128" and body["duration"] == 5
    text, image = body["content"]
    assert text == {"type": "text", "text": "a robot lifts a box"}
    assert image["type"] == "image_url" and image["role"] == "first_frame"
    prefix = "data:image/png;base64,"
    assert image["image_url"]["url"].startswith(prefix)
    decoded = cv2.imdecode(np.frombuffer(base64.b64decode(image["image_url"]["url"][len(prefix) :]), np.uint8), 1)
    np.testing.assert_array_equal(cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB), first_frame())  # PNG is lossless
    polls = [r for r in server.requests if r[0] == "GET" and "tasks" in r[1]]
    assert len(polls) == 3  # queued, running, succeeded
    assert fake.sleeps == [2.0, 2.0]  # one poll interval between polls, no retries


def test_native_size_and_kept_download(server, tmp_path):
    fake = FakeTime()
    source = client(server, fake, output_size="native", download_dir=tmp_path)
    video = source.generate(first_frame(), "prompt", 5.0)
    assert video.frames.shape[1:3] == (96, 128)
    assert (tmp_path / "cgt-2026-abc.mp4").read_bytes() == server.video_bytes


def test_failed_task_raises_typed_error_with_the_service_reason(server):
    server.statuses = ["running", "failed"]
    with pytest.raises(SeedanceTaskFailedError) as info:
        client(server, FakeTime()).generate(first_frame(), "prompt")
    assert info.value.task_id == "cgt-2026-abc" and info.value.status == "failed"
    assert info.value.code == "InputImageSensitiveContentDetected"
    assert "rejected" in str(info.value)


def test_generation_timeout(server):
    server.statuses = ["running"]
    fake = FakeTime()
    with pytest.raises(SeedanceTimeoutError) as info:
        client(server, fake, generation_timeout_s=9.0, poll_interval_s=2.0).generate(first_frame(), "prompt")
    assert info.value.last_status == "running"
    assert fake.now <= 9.0
    assert server.polls == 5  # polls at t = 0, 2, 4, 6, 8; the next one would exceed 9 s


def test_request_timeout_is_retried_then_reported(server):
    server.delay_s = 0.6
    fake = FakeTime()
    with pytest.raises(SeedanceRequestError, match="after 2 attempts"):
        client(server, fake, request_timeout_s=0.2, max_retries=1).generate(first_frame(), "prompt")
    assert fake.sleeps == [0.5]


def test_transient_server_errors_are_retried_with_exponential_backoff(server):
    server.create_failures = [503, 429, 500]
    fake = FakeTime()
    video = client(server, fake, max_retries=3, backoff_s=0.5).generate(first_frame(), "prompt")
    assert video.num_frames == 12
    assert fake.sleeps[:3] == [0.5, 1.0, 2.0]


def test_retries_are_bounded(server):
    server.create_failures = [503] * 10
    fake = FakeTime()
    with pytest.raises(SeedanceRequestError) as info:
        client(server, fake, max_retries=2).generate(first_frame(), "prompt")
    assert info.value.status_code == 503
    assert len([r for r in server.requests if r[0] == "POST"]) == 3


def test_client_errors_are_not_retried(server):
    fake = FakeTime()
    source = SeedanceVideoSource(api_key="wrong", base_url=server.base_url, sleep=fake.sleep, clock=fake.clock)
    with pytest.raises(SeedanceRequestError) as info:
        source.generate(first_frame(), "prompt")
    assert info.value.status_code == 401 and fake.sleeps == []


@pytest.mark.parametrize(
    "create_body, get_body",
    [
        (b'{"no_id": true}', None),  # create answer without a task id
        (b"<html>gateway says hello</html>", None),  # not JSON at all
        (None, b'{"id": "cgt-2026-abc"}'),  # task record without a status
        (None, b'{"id": "cgt-2026-abc", "status": "succeeded", "content": {}}'),  # success without a URL
        (None, b'{"id": "cgt-2026-abc", "status": "exploded"}'),  # unknown status
    ],
)
def test_malformed_answers_raise_protocol_errors(server, create_body, get_body):
    server.create_body, server.get_body = create_body, get_body
    with pytest.raises(SeedanceProtocolError):
        client(server, FakeTime()).generate(first_frame(), "prompt")


def test_undecodable_video_is_a_protocol_error(server):
    server.video_bytes = b"this is not an mp4"
    with pytest.raises(SeedanceProtocolError, match="not a video"):
        client(server, FakeTime()).generate(first_frame(), "prompt")


def test_configuration_errors(monkeypatch):
    monkeypatch.delenv("ARK_API_KEY", raising=False)
    with pytest.raises(SeedanceConfigError, match="ARK_API_KEY"):
        SeedanceVideoSource()
    with pytest.raises(SeedanceConfigError, match="unknown"):
        SeedanceVideoSource(api_key=KEY, colour="blue")
    with pytest.raises(SeedanceConfigError):
        SeedanceVideoSource(api_key=KEY, poll_interval_s=0.0)
    monkeypatch.setenv("ARK_API_KEY", KEY)
    source = get_video_source("seedance", model="my-endpoint")
    assert isinstance(source, SeedanceVideoSource) and source.config.model == "my-endpoint"
    assert issubclass(SeedanceConfigError, InvalidInputError) and issubclass(SeedanceProtocolError, GenhoiError)
    with pytest.raises(InvalidInputError):
        source.generate(np.zeros((4, 4), dtype=np.uint8), "prompt")
    with pytest.raises(InvalidInputError):
        source.generate(first_frame(), "   ")
