"""The learner's HTTP status endpoint: GET /status (JSON), /metrics (Prometheus text), /healthz.

A stdlib ThreadingHTTPServer in a daemon thread: three read-only routes do not need an ASGI stack, and it
starts and stops synchronously, which keeps port-0 binding and shutdown in tests simple.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from prometheus_client import CollectorRegistry, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, Metric

from learner.service.auth import token_matches

StatusFn = Callable[[], dict[str, Any]]
HealthFn = Callable[[], tuple[bool, str]]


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


class StatusHTTPServer:
    """Serves the routes on (host, port) in a background thread; port 0 picks a free port."""

    def __init__(self, host: str, port: int, status: StatusFn, health: HealthFn, token: str = "") -> None:
        registry = CollectorRegistry(auto_describe=False)
        registry.register(_StatusCollector(status))  # type: ignore[arg-type]
        handler = _make_handler(status, health, registry, token)
        self._httpd = ThreadingHTTPServer((host, port), handler)
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="status-http", daemon=True)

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


def _make_handler(
    status: StatusFn, health: HealthFn, registry: CollectorRegistry, token: str
) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:  # keep stderr quiet
            return

        def _send(self, code: int, body: bytes, ctype: str) -> None:
            self.send_response(code)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def do_GET(self) -> None:  # http.server API
            path = self.path.split("?", 1)[0]
            if path == "/healthz":
                ok, detail = health()
                body = json.dumps({"ok": ok, "detail": detail}).encode()
                return self._send(200 if ok else 503, body, "application/json")
            if not token_matches(self.headers.get("Authorization"), token):
                return self._send(401, b'{"error": "missing or wrong bearer token"}', "application/json")
            if path == "/status":
                return self._send(200, json.dumps(status()).encode(), "application/json")
            if path == "/metrics":
                return self._send(200, generate_latest(registry), "text/plain; version=0.0.4; charset=utf-8")
            return self._send(404, b'{"error": "not found"}', "application/json")

    return Handler
