"""The learner's HTTP status endpoint: GET / (dashboard), /status (JSON), /history, /metrics, /healthz,
/previews (the policy previews' metadata, newest first) and /previews/ID (one preview's animated WebP).

A stdlib ThreadingHTTPServer in a daemon thread: a few read-only routes do not need an ASGI stack, and it
starts and stops synchronously, which keeps port-0 binding and shutdown in tests simple.

`/` is a static page without data (physhsi/data/dashboard.html) and `/healthz` a liveness probe, so both
stay open; the data routes (previews included) need the bearer token when one is configured. The page
sends the token it was opened with (`/?token=...`) as an Authorization header, and fetches a preview's
clip the same way, showing it from a blob: URL (hence `img-src blob:`), so no token goes into an address.
"""

from __future__ import annotations

import contextlib
import json
import logging
import socket
import sys
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from typing import Any

from prometheus_client import CollectorRegistry, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, Metric

from learner.service.previews import PreviewStore
from physhsi.errors import PhyshsiError
from transport.auth import token_matches

log = logging.getLogger(__name__)
StatusFn = Callable[[], dict[str, Any]]
HealthFn = Callable[[], tuple[bool, str]]
HistoryFn = Callable[[], list[dict[str, Any]]]
DASHBOARD = "data/dashboard.html"  # inside the physhsi package (package data)
# The page is self-contained: inline script and style, fetches only its own origin, links nowhere. The
# no-referrer policy keeps a ?token= in the address out of any Referer header.
_PAGE_HEADERS = {
    "Content-Security-Policy": "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; "
    "connect-src 'self'; img-src 'self' data: blob:",
    "Referrer-Policy": "no-referrer",
    "X-Content-Type-Options": "nosniff",
    "Cache-Control": "no-cache",
}

MAX_CONNECTIONS = 32  # default cap on open connections (service.status_max_connections)

# A preview's clip never changes once made (a new one gets a new ID), but it is still private data.
_MEDIA_HEADERS = {"Cache-Control": "private, max-age=3600", "X-Content-Type-Options": "nosniff"}


def dashboard_html() -> bytes:
    """Returns the dashboard page (UTF-8 HTML) from the physhsi package data."""
    try:
        return resources.files("physhsi").joinpath(DASHBOARD).read_bytes()
    except OSError as exc:
        raise PhyshsiError(
            f"physhsi package data '{DASHBOARD}' is missing ({exc}); reinstall physhsi"
        ) from exc


def _gauge(name: str, doc: str, value: float | None, **labels: str) -> Metric:
    fam = GaugeMetricFamily(name, doc, labels=list(labels))
    fam.add_metric(list(labels.values()), float("nan") if value is None else float(value))
    return fam


def status_metrics(status: dict[str, Any]) -> Iterator[Metric]:
    """Yields Prometheus metric families (prefix physhsi_) for one status document."""
    s = status["samples"]
    yield _gauge("physhsi_weight_version", "newest published weight version", status["weight_version"])
    for key in ("received", "accepted", "trained"):
        yield CounterMetricFamily(f"physhsi_samples_{key}", f"transitions {key}", value=s[key])
    rate = GaugeMetricFamily(
        "physhsi_samples_per_second", "accepted transitions per second", labels=["window"]
    )
    rate.add_metric(["10s"], s["per_second_10s"])
    rate.add_metric(["60s"], s["per_second_60s"])
    yield rate
    yield CounterMetricFamily("physhsi_updates", "learner updates", value=status["updates"])
    frags = CounterMetricFamily("physhsi_fragments", "fragments by outcome", labels=["outcome"])
    for key, value in status["fragments"].items():
        frags.add_metric([key], value)
    yield frags
    yield _gauge(
        "physhsi_queue_depth", "accepted fragments waiting for the trainer", status["queue"]["depth"]
    )
    loss = GaugeMetricFamily("physhsi_loss", "losses of the last update", labels=["name"])
    for key, value in status["losses"].items():
        loss.add_metric([key], value)
    yield loss
    yield _gauge("physhsi_task_reward_mean", "mean goal reward", status["rewards"]["task_mean"])
    yield _gauge("physhsi_style_reward_mean", "mean style reward", status["rewards"]["style_mean"])
    yield _gauge("physhsi_disc_agent_accuracy", "disc accuracy on agent samples",
                 status["discriminator"]["agent_accuracy"])  # fmt: skip
    episodes, evaluation = status["episodes"], status["eval"]
    yield CounterMetricFamily("physhsi_episodes_finished", "finished episodes", value=episodes["finished"])
    yield _gauge(
        "physhsi_episode_return_mean", "mean return of the last 200 episodes", episodes["return_mean"]
    )
    yield _gauge("physhsi_episode_success_rate", "success rate of the last 200 episodes",
                 episodes["success_rate"])  # fmt: skip
    yield _gauge(
        "physhsi_eval_success_rate", "success rate of the latest evaluation", evaluation["success_rate"]
    )
    yield _gauge("physhsi_actors_registered", "registered actors", len(status["actors"]))
    yield from _actor_metrics(status["actors"])


def _actor_metrics(actors: list[dict[str, Any]]) -> Iterator[Metric]:
    specs = {
        "samples_per_second": ("physhsi_actor_samples_per_second", "accepted transitions/s over 10 s"),
        "policy_lag": ("physhsi_actor_policy_lag", "learner version minus the actor's policy version"),
        "rejects": ("physhsi_actor_rejects", "invalid fragments"),
        "restarts": ("physhsi_actor_restarts", "new incarnations"),
        "stale": ("physhsi_actor_stale", "1 when no heartbeat/fragment within stale_after_seconds"),
    }
    for key, (name, doc) in specs.items():
        fam = GaugeMetricFamily(name, doc, labels=["actor"])
        for row in actors:
            value = row[key]
            fam.add_metric([row["id"]], float("nan") if value is None else float(value))
        yield fam


class _StatusCollector:
    def __init__(self, status: StatusFn) -> None:
        self._status = status

    def collect(self) -> Iterator[Metric]:
        yield from status_metrics(self._status())


# A client that goes away mid-request or mid-response is routine (a closed browser tab, a probe timing
# out), not a server error worth a traceback.
_DISCONNECTS = (ConnectionError, TimeoutError)


_BUSY = b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"


class _QuietHTTPServer(ThreadingHTTPServer):
    """Threaded server with at most `max_connections` connections (one thread each) open at a time.

    A connection beyond the cap gets a bare 503 (sent without blocking) and is closed at once, so idle or
    slow clients hold at most that many threads, each for at most the handler's deadline.
    """

    daemon_threads = True

    def __init__(self, address: tuple[str, int], handler: type[BaseHTTPRequestHandler], cap: int) -> None:
        self.max_connections = max(1, int(cap))
        self.open_connections = 0
        self.refused = 0
        self._count_lock = threading.Lock()
        super().__init__(address, handler)

    def verify_request(self, request: Any, client_address: Any) -> bool:
        """Takes a connection slot; returns False (the socket is then closed) when none is free."""
        with self._count_lock:
            if self.open_connections < self.max_connections:
                self.open_connections += 1
                return True
            self.refused += 1
        log.debug("status client %s refused: %d connections open", client_address, self.max_connections)
        with contextlib.suppress(OSError):  # a full send buffer or a gone client: just close
            request.send(_BUSY, socket.MSG_DONTWAIT)
            request.recv(1 << 16, socket.MSG_DONTWAIT)  # what already arrived: closing on unread data resets
        return False

    def process_request(self, request: Any, client_address: Any) -> None:
        """Starts the connection's thread; gives the slot back if that fails."""
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._release()
            raise

    def process_request_thread(self, request: Any, client_address: Any) -> None:
        """Serves one connection in its thread, then gives its slot back."""
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._release()

    def _release(self) -> None:
        with self._count_lock:
            self.open_connections -= 1

    def handle_error(self, request: Any, client_address: Any) -> None:
        """Logs a client disconnect as one debug line; anything else keeps the default traceback."""
        exc = sys.exc_info()[1]
        if isinstance(exc, _DISCONNECTS):
            log.debug("status client %s went away: %s", client_address, exc)
            return
        super().handle_error(request, client_address)


class StatusHTTPServer:
    """Serves the routes on (host, port) in a background thread; port 0 picks a free port.

    `history` returns the GET /history points (oldest first); without it /history is an empty list.
    `previews` holds the policy previews behind /previews (without it the list is empty).
    `request_timeout_s` bounds each connection: a client that has not sent its whole request and read the
    answer within that many seconds is disconnected (idle and slowloris connections would otherwise hold
    a thread each, forever). At most `max_connections` are open at once; one more gets a 503 and is closed.
    """

    def __init__(
        self,
        host: str,
        port: int,
        status: StatusFn,
        health: HealthFn,
        token: str = "",
        history: HistoryFn | None = None,
        request_timeout_s: float = 10.0,
        previews: PreviewStore | None = None,
        max_connections: int = MAX_CONNECTIONS,
    ) -> None:
        registry = CollectorRegistry(auto_describe=False)
        registry.register(_StatusCollector(status))  # type: ignore[arg-type]
        store = previews if previews is not None else PreviewStore(None)
        routes = _Routes(status, health, history or list, registry, dashboard_html(), store)
        handler = _make_handler(routes, token, request_timeout_s)
        self._httpd = _QuietHTTPServer((host, port), handler, max_connections)
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="status-http", daemon=True)

    @property
    def refused(self) -> int:
        """Returns how many connections were refused because `max_connections` were open."""
        return self._httpd.refused

    @property
    def port(self) -> int:
        """Returns the bound TCP port."""
        return int(self._httpd.server_address[1])

    def start(self) -> StatusHTTPServer:
        """Starts serving; returns self."""
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stops serving and closes the socket."""
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(timeout=5.0)


@dataclass(frozen=True)
class _Routes:
    """What the handler serves: data callbacks, the metrics registry and the page bytes."""

    status: StatusFn
    health: HealthFn
    history: HistoryFn
    registry: CollectorRegistry
    page: bytes
    previews: PreviewStore

    def preview(self, path: str) -> tuple[bytes, str] | None:
        """Returns (clip, media type) for a `/previews/ID` path, None for a bad or unknown ID."""
        text = path[len("/previews/") :]
        # ASCII digits only: no sign, spaces or path tricks, and no Unicode digits int() would refuse
        if not (text.isascii() and text.isdigit()) or len(text) > 12:
            return None
        return self.previews.media(int(text))


def _make_handler(routes: _Routes, token: str, timeout_s: float) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        timeout = timeout_s  # per socket read/write (StreamRequestHandler.setup applies it)

        def setup(self) -> None:
            super().setup()
            # The socket timeout alone does not stop a client that trickles one byte per read; this
            # deadline covers the whole connection.
            self._deadline = threading.Timer(timeout_s, self._expire)
            self._deadline.daemon = True
            self._deadline.start()

        def _expire(self) -> None:
            with contextlib.suppress(OSError):  # already closed
                self.connection.shutdown(socket.SHUT_RDWR)  # the blocked read returns EOF at once

        def finish(self) -> None:
            self._deadline.cancel()
            with contextlib.suppress(*_DISCONNECTS):  # flushing to a client that left
                super().finish()

        def log_message(self, format: str, *args: Any) -> None:  # keep stderr quiet
            return

        def _send(self, code: int, body: bytes, ctype: str, headers: dict[str, str] | None = None) -> None:
            self.send_response(code)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            for key, value in (headers or {}).items():
                self.send_header(key, value)
            self.end_headers()
            self.wfile.write(body)

        def _json(self, code: int, doc: Any) -> None:
            self._send(code, json.dumps(doc).encode(), "application/json", {"Cache-Control": "no-store"})

        def do_GET(self) -> None:  # http.server API
            path = self.path.split("?", 1)[0]
            if path in ("/", "/index.html"):
                return self._send(200, routes.page, "text/html; charset=utf-8", _PAGE_HEADERS)
            if path == "/healthz":
                ok, detail = routes.health()
                return self._json(200 if ok else 503, {"ok": ok, "detail": detail})
            if not token_matches(self.headers.get("Authorization"), token):
                return self._json(401, {"error": "missing or wrong bearer token"})
            if path == "/status":
                return self._json(200, routes.status())
            if path == "/history":
                return self._json(200, routes.history())
            if path == "/metrics":
                metrics = generate_latest(routes.registry)
                return self._send(200, metrics, "text/plain; version=0.0.4; charset=utf-8")
            if path == "/previews":
                return self._json(200, {"keep": routes.previews.keep, "previews": routes.previews.list()})
            if path.startswith("/previews/"):
                found = routes.preview(path)
                if found is None:
                    return self._json(404, {"error": "no such preview"})
                return self._send(200, found[0], found[1], _MEDIA_HEADERS)
            return self._json(404, {"error": "not found"})

    return Handler
