"""The status HTTP server drops idle, half-sent and trickling connections, caps how many are open at once
and shrugs off disconnects."""

from __future__ import annotations

import http.client
import json
import socket
import struct
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator

import numpy as np
import pytest

from learner.service.server import LearnerService
from learner.service.sink_learner import SinkCore
from learner.service.status.http import StatusHTTPServer
from learner.service.synthetic import mlp_arrays
from physhsi.config import load_config
from tests.support.service_options import service_options
from tests.support.train_support import wait_for

TIMEOUT_S = 0.6
CAP = 4  # max_connections of the cap tests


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


def _refused(srv: StatusHTTPServer) -> bool:
    """Returns True when a fresh GET /healthz is turned away: a 503, or the connection closed or reset
    (the server closes a refused connection at once, possibly before the request has arrived)."""
    try:
        _healthz(srv)
    except urllib.error.HTTPError as exc:
        return exc.code == 503
    except (ConnectionError, http.client.HTTPException):
        return True
    return False


def _healthz_when_free(srv: StatusHTTPServer, what: str) -> dict:
    """Returns /healthz from fresh clients, retried (bounded) while the server refuses them with a 503."""
    busy = (urllib.error.URLError, ConnectionError, http.client.HTTPException)
    return wait_for(lambda: _healthz(srv), 30, what, tolerate=busy)


def test_connections_beyond_the_cap_are_refused_and_a_freed_slot_serves_healthz() -> None:
    srv = StatusHTTPServer("127.0.0.1", 0, lambda: {}, lambda: (True, "serving"), request_timeout_s=60.0,
                           max_connections=CAP).start()  # fmt: skip
    held = [_connect(srv) for _ in range(CAP)]  # accepted first (the accept queue is FIFO), then idle
    try:
        extra = [_connect(srv) for _ in range(5 * CAP)]
        for sock in extra:  # before the cap: each took a thread and sat there for the whole deadline
            assert sock.recv(4096).startswith(b"HTTP/1.1 503"), "a connection past the cap was served"
            _closed_after(sock)  # and closed by the server (else recv times out after 5 s)
            sock.close()
        assert srv.refused == 5 * CAP
        assert _refused(srv)  # a fresh client too, while every slot is held
        held.pop().close()  # one idle client leaves: its slot comes back
        assert _healthz_when_free(srv, "a freed slot to serve /healthz")["ok"]
    finally:
        for sock in held:
            sock.close()
        srv.stop()


def test_the_cap_comes_from_the_config() -> None:
    cfg = load_config(None, ["service.status_max_connections=3"])
    opts = service_options(4, 4, cfg=cfg)  # cfg's sections, with free ports
    core = SinkCore(mlp_arrays(np.random.default_rng(0), 4, (8,), 28), 10**9)
    service = LearnerService(core, opts).start()
    held = [socket.create_connection(("127.0.0.1", service.status_port), timeout=5) for _ in range(3)]
    try:
        with socket.create_connection(("127.0.0.1", service.status_port), timeout=5) as fourth:
            assert fourth.recv(4096).startswith(b"HTTP/1.1 503")
    finally:
        for sock in held:
            sock.close()
        service.stop()


def test_idle_connections_at_the_cap_are_dropped_at_the_deadline_and_healthz_answers() -> None:
    srv = StatusHTTPServer("127.0.0.1", 0, lambda: {}, lambda: (True, "serving"), request_timeout_s=TIMEOUT_S,
                           max_connections=CAP).start()  # fmt: skip
    idle = [_connect(srv) for _ in range(3 * CAP)]  # CAP of them hold every slot and send nothing
    try:
        assert _healthz_when_free(srv, "the deadline to free the slots held by idle clients")["ok"]
        for sock in idle:  # each was closed by the server: refused at once, or at its deadline
            _closed_after(sock)  # (else recv times out after 5 s)
    finally:
        for sock in idle:
            sock.close()
        srv.stop()
