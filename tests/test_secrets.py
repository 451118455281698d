"""API keys (``ARK_API_KEY``, ``OPENAI_API_KEY``) never appear in ``report.json``, logs or error
messages (issue 13). The services are loopback servers that echo the request's Authorization
header in their error answers — the worst case of a service or proxy quoting the request."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import numpy as np
import pytest
from genhoi.errors import GenhoiError
from genhoi.secrets import MASK, redact

ARK_KEY = "ark-FAKE-key-7f3a9c1e"
OPENAI_KEY = "sk-FAKE-openai-4b2d8e6f"


class _EchoingServer:
    """Answers every request with an error whose message quotes the Authorization header."""

    def __init__(self, status: int):
        outer = self
        self.requests: list[str] = []

        class Handler(BaseHTTPRequestHandler):
            def _answer(self):
                length = int(self.headers.get("Content-Length") or 0)
                self.rfile.read(length)
                authorization = self.headers.get("Authorization", "")
                outer.requests.append(authorization)
                body = json.dumps({"error": {"code": "Unauthorized", "type": "invalid_request_error",
                                             "message": f"rejected credentials {authorization}"}}).encode()  # fmt: skip
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            do_POST = do_GET = _answer

            def log_message(self, *args):
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_address[1]}/api/v3"

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()


def _chain_text(error: BaseException) -> str:
    """The messages of ``error`` and of everything it chains (``__cause__`` / ``__context__``)."""
    texts, seen = [], set()
    while error is not None and id(error) not in seen:
        seen.add(id(error))
        texts.append(f"{type(error).__name__}: {error} {error.args!r}")
        error = error.__cause__ or (None if error.__suppress_context__ else error.__context__)
    return "\n".join(texts)


@pytest.fixture
def keys(monkeypatch):
    monkeypatch.setenv("ARK_API_KEY", ARK_KEY)
    monkeypatch.setenv("OPENAI_API_KEY", OPENAI_KEY)
    monkeypatch.delenv("GENHOI_VLM_API_KEY", raising=False)
    monkeypatch.setenv("NO_PROXY", "127.0.0.1,localhost")
    monkeypatch.setenv("no_proxy", "127.0.0.1,localhost")


@pytest.mark.parametrize("status", [401, 503])  # refused at once / retried, logged, then refused
def test_seedance_errors_and_logs_hold_no_key(keys, caplog, status):
    from genhoi.sources.seedance import SeedanceVideoSource

    with _EchoingServer(status) as server, caplog.at_level(logging.DEBUG):
        source = SeedanceVideoSource(base_url=server.url, sleep=lambda s: None, backoff_s=0.01, max_retries=2)
        with pytest.raises(GenhoiError) as raised:
            source.generate(np.zeros((48, 64, 3), np.uint8), "lift the box", 5.0)
    assert any(ARK_KEY in request for request in server.requests), "the key was sent (the server saw it)"
    text = _chain_text(raised.value) + "\n" + caplog.text + repr(source) + str(vars(source).get("config"))
    assert ARK_KEY not in text
    assert "rejected credentials" in str(raised.value) or "rejected credentials" in caplog.text
    assert MASK in str(raised.value)


def test_vlm_errors_hold_no_key(keys, caplog):
    from genhoi.perception.keyframe import VlmKeyframeSelector
    from genhoi.video import Video

    frames = np.zeros((150, 48, 64, 3), np.uint8)
    with _EchoingServer(401) as server, caplog.at_level(logging.DEBUG):
        selector = VlmKeyframeSelector(model="m", base_url=server.url, sdk_retries=0, tile_width=64)
        with pytest.raises(GenhoiError) as raised:
            selector.select(Video(frames, 30.0))
    assert any(OPENAI_KEY in request for request in server.requests)
    text = _chain_text(raised.value) + "\n" + caplog.text + repr(selector)
    assert OPENAI_KEY not in text
    assert "rejected credentials" in str(raised.value) and MASK in str(raised.value)


def test_the_cli_masks_keys_in_errors(keys, monkeypatch, capsys):
    from genhoi import cli

    def leaky(args):
        raise GenhoiError(f"service said: bad token {ARK_KEY} / {OPENAI_KEY}")

    monkeypatch.setattr(cli, "_fk", leaky)
    assert cli.main(["fk"]) == 2
    printed = capsys.readouterr()
    assert ARK_KEY not in printed.err + printed.out and OPENAI_KEY not in printed.err + printed.out
    assert f"bad token {MASK} / {MASK}" in printed.err


def test_a_run_folder_holds_no_key(tmp_path, keys):
    """The default pipeline on the assisted controller (~20 s) with both keys set: no file of the
    run folder, and nothing it prints, contains them."""
    env = {**os.environ, "MUJOCO_GL": "egl"}
    out = tmp_path / "run"
    command = [sys.executable, "-m", "genhoi.cli", "run", "--controller", "assisted", "--no-rollout-video"]
    result = subprocess.run([*command, "--out", str(out)], env=env, capture_output=True, timeout=1200)
    assert result.returncode == 0, result.stderr[-2000:]
    assert (out / "report.json").is_file()
    for key in (ARK_KEY, OPENAI_KEY):
        assert key.encode() not in result.stdout + result.stderr
        for path in out.rglob("*"):
            if path.is_file():
                assert key.encode() not in path.read_bytes(), path


def test_redact_masks_the_environment_keys(keys):
    assert redact(f"Bearer {ARK_KEY} and {OPENAI_KEY}") == f"Bearer {MASK} and {MASK}"
    assert redact("token abcdefgh", ["abcdefgh"]) == f"token {MASK}"
    assert redact("a b", ["a"]) == "a b"  # too short to be a secret: left alone
