"""deploy/healthcheck.py (`physhsi-healthcheck` in the image) against a real HTTP server on loopback."""

from __future__ import annotations

import importlib.util
import socket
import subprocess
import sys
import threading
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from types import ModuleType
from typing import ClassVar

import pytest

from tests.support.deploy_support import REPO

SCRIPT = REPO / "deploy" / "healthcheck.py"


def _load() -> ModuleType:
    spec = importlib.util.spec_from_file_location("physhsi_healthcheck", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


hc = _load()


class _Handler(BaseHTTPRequestHandler):
    routes: ClassVar[dict[str, int]] = {"/healthz": 200, "/sick": 503, "/created": 201, "/moved": 302}

    def log_message(self, format: str, *args: object) -> None:  # keep pytest output clean
        return

    def do_GET(self) -> None:  # http.server API
        code = self.routes.get(self.path, 404)
        self.send_response(code)
        if code == 302:
            self.send_header("Location", "/sick")
        self.send_header("Content-Length", "0")
        self.end_headers()


@pytest.fixture(scope="module")
def server() -> Iterator[str]:
    """Base URL of a loopback HTTP server with healthy, sick and redirecting routes."""
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), _Handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


def _closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def test_healthy_endpoints_exit_0(server: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert hc.main([f"{server}/healthz", f"{server}/created"]) == 0
    assert capsys.readouterr().out.count("ok ") == 2


@pytest.mark.parametrize(
    ("path", "reason"), [("/sick", "HTTP 503"), ("/missing", "HTTP 404"), ("/moved", "HTTP 503")]
)
def test_unhealthy_answers_exit_1(
    server: str, path: str, reason: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert hc.main([f"{server}{path}"]) == 1  # /moved: the redirect is followed to the sick route
    out = capsys.readouterr().out
    assert out.startswith("FAIL ") and reason in out, out


def test_one_sick_url_fails_the_probe(server: str) -> None:
    assert hc.main([f"{server}/healthz", f"{server}/sick"]) == 1


def test_nothing_listening_exits_1(capsys: pytest.CaptureFixture[str]) -> None:
    assert hc.main(["--timeout", "2", f"http://127.0.0.1:{_closed_port()}/healthz"]) == 1
    assert "FAIL" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv", [[], ["127.0.0.1:8080/healthz"], ["file:///etc/passwd"], ["--timeout", "0", "http://x/"]]
)
def test_bad_usage_exits_2(argv: list[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        hc.main(argv)
    assert exc.value.code == 2


def test_proxy_variables_are_ignored(server: str, monkeypatch: pytest.MonkeyPatch) -> None:
    # A proxy that does not exist: the probe would fail if it were used.
    monkeypatch.setenv("http_proxy", f"http://127.0.0.1:{_closed_port()}")
    monkeypatch.setenv("HTTP_PROXY", f"http://127.0.0.1:{_closed_port()}")
    assert hc.main([f"{server}/healthz"]) == 0


def test_runs_as_a_script(server: str) -> None:
    ok = subprocess.run(
        [sys.executable, str(SCRIPT), f"{server}/healthz"], capture_output=True, text=True, timeout=30
    )
    sick = subprocess.run(
        [sys.executable, str(SCRIPT), f"{server}/sick"], capture_output=True, text=True, timeout=30
    )
    assert (ok.returncode, sick.returncode) == (0, 1), ok.stdout + sick.stdout
    assert SCRIPT.read_text().startswith("#!/usr/bin/env python3\n")
