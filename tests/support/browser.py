"""HTTP and headless-Chromium access to the status port's dashboard (tests/integration/test_dashboard*.py)."""

from __future__ import annotations

import shutil
import subprocess
import urllib.error
import urllib.request
from pathlib import Path

import pytest

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]  # fmt: skip


def http_get(url: str, token: str = "") -> tuple[int, dict[str, str], bytes]:
    """Returns (status code, headers, body) of GET `url`, with `token` as a bearer token if given; an HTTP
    error status is returned, not raised."""
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=10) as resp:
            return int(resp.status), dict(resp.headers), resp.read()
    except urllib.error.HTTPError as exc:
        return int(exc.code), dict(exc.headers), exc.read()


def chromium() -> str:
    """Returns the path of Debian's `chromium`; fails the test where it is not installed."""
    path = shutil.which("chromium")
    if path is None:
        pytest.fail("chromium is not installed: the dashboard test needs Debian's `chromium` "
                    "(run `bash deploy/install-system-deps.sh` as root)")  # fmt: skip
    return path


def browse(url: str, profile: Path, *extra: str) -> str:
    """Runs headless Chromium on `url` for 5 s of virtual time; returns its stdout (the DOM with --dump-dom)."""
    cmd = [
        chromium(),
        *CHROMIUM_FLAGS,
        f"--user-data-dir={profile}",
        "--virtual-time-budget=5000",
        *extra,
        url,
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, f"chromium failed ({done.returncode}): {done.stderr[-2000:]}"
    return done.stdout
