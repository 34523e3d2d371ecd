"""Shared-token authentication for the learner's gRPC and HTTP endpoints, and the safe-bind rule.

Loopback binds may run without a token; any other bind address refuses to start without one. When a token
is set, every gRPC call needs metadata `authorization: Bearer <token>` (UNAUTHENTICATED otherwise) and every
HTTP request except /healthz needs the same header (401 otherwise). The grpc.health.v1 service stays open
so orchestrators can probe liveness without the secret.
"""

from __future__ import annotations

import hmac
import ipaddress
import os
from collections.abc import Callable
from typing import Any

import grpc

from physhsi.errors import ConfigError

TOKEN_ENV = "PHYSHSI_TOKEN"
_OPEN_METHOD_PREFIX = "/grpc.health.v1.Health/"


def is_loopback(host: str) -> bool:
    """Returns True for 'localhost' and loopback IPv4/IPv6 literals (e.g. 127.0.0.1, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def resolve_token(cli_token: str | None, cfg_token: str = "") -> str:
    """Returns the token from --token, else $PHYSHSI_TOKEN, else the config ('' = none)."""
    return cli_token or os.environ.get(TOKEN_ENV, "") or cfg_token


def check_bind(host: str, token: str) -> None:
    """Raises ConfigError when `host` is not loopback and no token is configured."""
    if not is_loopback(host) and not token:
        raise ConfigError(
            f"service.bind: refusing to bind non-loopback address {host!r} without a shared token "
            f"(pass --token or set ${TOKEN_ENV})"
        )


def bearer_metadata(token: str) -> tuple[tuple[str, str], ...]:
    """Returns the gRPC call metadata carrying `token` (empty when there is no token)."""
    return (("authorization", f"Bearer {token}"),) if token else ()


def token_matches(header_value: str | None, token: str) -> bool:
    """Returns True when `header_value` is exactly 'Bearer <token>' (constant-time compare)."""
    if not token:
        return True
    if not header_value:
        return False
    return hmac.compare_digest(header_value.encode(), f"Bearer {token}".encode())


def _deny(kind: str) -> grpc.RpcMethodHandler:
    def abort(request: Any, context: grpc.ServicerContext) -> Any:
        context.abort(
            grpc.StatusCode.UNAUTHENTICATED, "missing or wrong bearer token (metadata 'authorization')"
        )

    factory: Callable[..., grpc.RpcMethodHandler] = getattr(grpc, f"{kind}_rpc_method_handler")
    return factory(abort)


class TokenInterceptor(grpc.ServerInterceptor):
    """Rejects calls whose `authorization` metadata is not 'Bearer <token>' with UNAUTHENTICATED."""

    def __init__(self, token: str) -> None:
        self._token = token

    def intercept_service(
        self,
        continuation: Callable[[grpc.HandlerCallDetails], grpc.RpcMethodHandler | None],
        handler_call_details: grpc.HandlerCallDetails,
    ) -> grpc.RpcMethodHandler | None:
        """Returns the real handler for authorized (or health) calls, else one that aborts."""
        method = handler_call_details.method  # type: ignore[attr-defined]
        if method.startswith(_OPEN_METHOD_PREFIX):
            return continuation(handler_call_details)
        meta = dict(handler_call_details.invocation_metadata or ())  # type: ignore[attr-defined]
        value = meta.get("authorization")
        if token_matches(value if isinstance(value, str) else None, self._token):
            return continuation(handler_call_details)
        handler = continuation(handler_call_details)
        if handler is None:
            return None
        kind = (
            ("stream" if handler.request_streaming else "unary")
            + "_"
            + ("stream" if handler.response_streaming else "unary")
        )
        return _deny(kind)
