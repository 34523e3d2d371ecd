"""The learner's HTTP status endpoint: GET / (dashboard), /status (JSON), /history, /metrics, /healthz,
/previews (the policy previews' metadata, newest first) and /previews/ID (one preview's animated WebP).

A stdlib ThreadingHTTPServer in a daemon thread: a few read-only routes do not need an ASGI stack, and it
starts and stops synchronously, which keeps port-0 binding and shutdown in tests simple.

`/` is a page without data (physhsi/data/dashboard.html, with the chart series of `dashboard_series()`
put into its script, so their metric names and status fields come from physhsi/metric_keys.py only) and
`/healthz` a liveness probe, so both stay open; the data routes (previews included) need the bearer token
when one is configured. The page sends the token it was opened with (`/?token=...`) as an Authorization
header, and fetches a preview's clip the same way, showing it from a blob: URL (hence `img-src blob:`), so
no token goes into an address. `/metrics` exposes the families of `metric_keys.PROMETHEUS`.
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
from typing import Any, ClassVar

from prometheus_client import CollectorRegistry, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, Metric

from learner.service.previews import PreviewStore
from physhsi import metric_keys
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


# Where the page's script takes the series table (`dashboard_series`): replaced when the page is served.
SERIES_MARK = b"/* physhsi:series */ null"


def dashboard_series() -> dict[str, Any]:
    """Returns what the dashboard charts: {"x": the metric key of the x axis, "paths": {metric key: status
    field}} (`metric_keys.STATUS_PATHS`; a /history point has the same field paths)."""
    return {"x": metric_keys.SAMPLES_RECEIVED, "paths": dict(metric_keys.STATUS_PATHS)}


def dashboard_html() -> bytes:
    """Returns the dashboard page (UTF-8 HTML) from the physhsi package data, `dashboard_series()` put in."""
    try:
        page = resources.files("physhsi").joinpath(DASHBOARD).read_bytes()
    except OSError as exc:
        raise PhyshsiError(
            f"physhsi package data '{DASHBOARD}' is missing ({exc}); reinstall physhsi"
        ) from exc
    if page.count(SERIES_MARK) != 1:
        raise PhyshsiError(f"physhsi package data '{DASHBOARD}' lacks one {SERIES_MARK.decode()!r}")
    series = json.dumps(dashboard_series()).replace("<", "\\u003c")  # no "</script>" inside the script
    return page.replace(SERIES_MARK, series.encode())


def _number(value: Any) -> float:
    return float("nan") if value is None else float(value)


def _samples(
    label: str, source: str | dict[str, str], status: dict[str, Any]
) -> Iterator[tuple[list[str], Any]]:
    """Yields (label values, value) of one `metric_keys.PROMETHEUS` row's source."""
    if isinstance(source, dict):  # {label value: status field}
        for label_value, path in source.items():
            yield [label_value], metric_keys.status_value(status, path)
        return
    value = metric_keys.status_value(status, source)
    if label:  # a {label value: number} section
        yield from (([key], item) for key, item in (value if isinstance(value, dict) else {}).items())
    else:
        yield [], len(value) if isinstance(value, list) else value


def status_metrics(status: dict[str, Any]) -> Iterator[Metric]:
    """Yields Prometheus metric families (prefix physhsi_) for one status document.

    The families, their help and status fields are `metric_keys.PROMETHEUS` and `PROMETHEUS_ACTOR`; an
    unknown (null) value is NaN.
    """
    for name, kind, doc, label, source in metric_keys.PROMETHEUS:
        family = CounterMetricFamily if kind == metric_keys.COUNTER else GaugeMetricFamily
        fam = family(name, doc, labels=[label] if label else [])
        for labels, value in _samples(label, source, status):
            fam.add_metric(labels, _number(value))
        yield fam
    actors = metric_keys.status_value(status, metric_keys.ACTORS_FIELD)
    rows = actors if isinstance(actors, list) else []
    for name, doc, key in metric_keys.PROMETHEUS_ACTOR:
        fam = GaugeMetricFamily(name, doc, labels=["actor"])
        for row in rows:
            fam.add_metric([row[metric_keys.ACTOR_ID]], _number(row[key]))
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


class _Handler(BaseHTTPRequestHandler):
    """One connection's requests: the open routes (page, liveness), then the data routes behind the token.

    `_make_handler` subclasses it with the routes, the token and `timeout` (seconds, per socket read/write
    as StreamRequestHandler.setup applies it, and for the whole connection).
    """

    routes: ClassVar[_Routes]
    token: ClassVar[str] = ""
    timeout: ClassVar[float] = 10.0

    def setup(self) -> None:
        """Starts the connection deadline (the socket timeout alone does not stop a trickling client)."""
        super().setup()
        self._deadline = threading.Timer(self.timeout, self._expire)
        self._deadline.daemon = True
        self._deadline.start()

    def _expire(self) -> None:
        with contextlib.suppress(OSError):  # already closed
            self.connection.shutdown(socket.SHUT_RDWR)  # the blocked read returns EOF at once

    def finish(self) -> None:
        """Cancels the deadline and flushes, quietly when the client has left."""
        self._deadline.cancel()
        with contextlib.suppress(*_DISCONNECTS):
            super().finish()

    def log_message(self, format: str, *args: Any) -> None:
        """Logs nothing: keeps stderr quiet."""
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
        """Answers one GET: an open route, else (with the bearer token) a data route, else 401 / 404."""
        path = self.path.split("?", 1)[0]
        if path in ("/", "/index.html"):
            self._send(200, self.routes.page, "text/html; charset=utf-8", _PAGE_HEADERS)
        elif path == "/healthz":
            ok, detail = self.routes.health()
            self._json(200 if ok else 503, {"ok": ok, "detail": detail})
        elif not token_matches(self.headers.get("Authorization"), self.token):
            self._json(401, {"error": "missing or wrong bearer token"})
        else:
            self._data(path)

    def _data(self, path: str) -> None:
        """Answers a GET of a data route (the token already checked); 404 for an unknown path or preview."""
        routes = self.routes
        if path == "/status":
            self._json(200, routes.status())
        elif path == "/history":
            self._json(200, routes.history())
        elif path == "/metrics":
            self._send(200, generate_latest(routes.registry), "text/plain; version=0.0.4; charset=utf-8")
        elif path == "/previews":
            self._json(200, {"keep": routes.previews.keep, "previews": routes.previews.list()})
        elif path.startswith("/previews/"):
            found = routes.preview(path)
            if found is None:
                self._json(404, {"error": "no such preview"})
            else:
                self._send(200, found[0], found[1], _MEDIA_HEADERS)
        else:
            self._json(404, {"error": "not found"})


def _make_handler(routes: _Routes, token: str, timeout_s: float) -> type[BaseHTTPRequestHandler]:
    """Returns a `_Handler` class serving `routes`, behind `token`, with a `timeout_s` seconds deadline."""
    return type("Handler", (_Handler,), {"routes": routes, "token": token, "timeout": timeout_s})
