#!/usr/bin/env python3
"""Container health probe, installed in the image as `physhsi-healthcheck`.

    physhsi-healthcheck [--timeout SECONDS] URL [URL ...]

Exits 0 when every URL answers HTTP 2xx within the timeout, 1 when any does not (the reason goes to
stdout, which Docker keeps in `docker inspect`), 2 on bad usage. Standard library only, so it works in
any image with a Python 3 and needs neither curl nor wget; proxies from the environment are ignored
because a probe of 127.0.0.1 must never leave the container.
"""

from __future__ import annotations

import argparse
import sys
import urllib.error
import urllib.request
from collections.abc import Sequence

_OPENER = urllib.request.build_opener(urllib.request.ProxyHandler({}))


def probe(url: str, timeout: float) -> tuple[bool, str]:
    """Returns (healthy, one-line reason) for one GET of `url`; healthy means an HTTP 2xx answer."""
    try:
        with _OPENER.open(url, timeout=timeout) as resp:
            code = int(resp.status)
    except urllib.error.HTTPError as exc:
        return False, f"{url}: HTTP {exc.code}"
    except (urllib.error.URLError, OSError, ValueError) as exc:
        reason = getattr(exc, "reason", exc)
        return False, f"{url}: {reason}"
    if 200 <= code < 300:
        return True, f"{url}: HTTP {code}"
    return False, f"{url}: HTTP {code}"


def _parse(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="physhsi-healthcheck", description=__doc__.splitlines()[0])
    parser.add_argument("--timeout", type=float, default=3.0, help="seconds per URL (default 3)")
    parser.add_argument("urls", nargs="+", metavar="URL", help="http:// or https:// URL to GET")
    args = parser.parse_args(argv)
    for url in args.urls:
        if not url.startswith(("http://", "https://")):
            parser.error(f"not an http(s) URL: {url!r}")
    if args.timeout <= 0:
        parser.error(f"--timeout must be positive, got {args.timeout}")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Probes every URL; returns the process exit status (0 healthy, 1 unhealthy, 2 usage error)."""
    args = _parse(argv)
    healthy = True
    for url in args.urls:
        ok, reason = probe(url, args.timeout)
        print(("ok " if ok else "FAIL ") + reason)
        healthy = healthy and ok
    return 0 if healthy else 1


if __name__ == "__main__":
    sys.exit(main())
