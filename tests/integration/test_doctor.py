"""`physhsi doctor` runs every installation check for real (physics, torch, modules, redis, rendering)."""

import pytest

from launch.cli.main import main


def test_doctor_passes_on_a_complete_install(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["doctor"])
    out = capsys.readouterr().out
    assert rc == 0, out
    for name in ("physics", "torch", "modules", "redis", "render"):
        assert f"ok    {name}" in out
