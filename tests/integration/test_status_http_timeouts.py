"""The status HTTP server drops idle, half-sent and trickling connections and shrugs off disconnects."""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
import urllib.request
from collections.abc import Iterator

import pytest

from learner.service.status_http import StatusHTTPServer

TIMEOUT_S = 0.6


@pytest.fixture
def server() -> Iterator[StatusHTTPServer]:
    srv = StatusHTTPServer("127.0.0.1", 0, lambda: {}, lambda: (True, "serving"), request_timeout_s=TIMEOUT_S)
    srv.start()
    yield srv
    srv.stop()


def _connect(srv: StatusHTTPServer) -> socket.socket:
    sock = socket.create_connection(("127.0.0.1", srv.port), timeout=5)
    sock.settimeout(5)
    return sock


def _closed_after(sock: socket.socket) -> float:
    """Returns the seconds until the server closes `sock` (recv returns EOF or a reset)."""
    t0 = time.monotonic()
    try:
        while sock.recv(4096):
            pass
    except ConnectionResetError:
        pass
    return time.monotonic() - t0


def _healthz(srv: StatusHTTPServer) -> dict:
    with urllib.request.urlopen(f"http://127.0.0.1:{srv.port}/healthz", timeout=5) as resp:
        return json.loads(resp.read())


def test_half_sent_and_trickling_requests_are_closed_and_others_still_served(
    server: StatusHTTPServer,
) -> None:
    half = _connect(server)
    half.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")  # the blank line that ends the headers never comes
    trickle = _connect(server)
    stop = threading.Event()

    def drip() -> None:  # one byte per 0.2 s: each read succeeds, so only a whole-connection deadline helps
        for byte in b"GET /healthz HTTP/1.1\r\nX-Slow: " + b"a" * 200:
            if stop.wait(0.2):
                return
            try:
                trickle.send(bytes([byte]))
            except OSError:
                return

    dripper = threading.Thread(target=drip, daemon=True)
    dripper.start()
    idle = _connect(server)  # connects and sends nothing at all
    assert _healthz(server)["ok"]  # meanwhile everyone else is served
    for sock in (half, trickle, idle):
        assert _closed_after(sock) < TIMEOUT_S + 2.0
        sock.close()
    stop.set()
    dripper.join(5)
    assert _healthz(server)["ok"]


def test_clients_that_disconnect_mid_request_print_no_traceback(
    server: StatusHTTPServer, capfd: pytest.CaptureFixture[str]
) -> None:
    for _ in range(5):
        sock = _connect(server)
        sock.sendall(b"GET /status HTTP/1.1\r\nHo")
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))  # close = RST
        sock.close()
        sock = _connect(server)
        sock.sendall(b"GET / HTTP/1.0\r\n\r\n")  # the dashboard page; leave before reading it
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        sock.close()
    time.sleep(TIMEOUT_S + 0.5)
    assert _healthz(server)["ok"]
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Exception" not in err
