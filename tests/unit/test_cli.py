"""The `physhsi` entry point: help, config show, one-line errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from launch.cli.main import COMMANDS, main


def test_help_lists_every_command(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


def test_config_show_prints_resolved_yaml(capsys: pytest.CaptureFixture[str], repo_root: Path) -> None:
    rc = main(["config", "show", "--config", str(repo_root / "configs/smoke.yaml"), "--set", "ppo.gamma=0.5"])
    assert rc == 0
    data = yaml.safe_load(capsys.readouterr().out)
    assert data["ppo"]["gamma"] == 0.5
    assert data["name"] == "smoke"


def test_bad_key_is_one_line_error(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["config", "show", "--set", "ppo.nope=1"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown config key 'ppo.nope'" in err[0]


def test_missing_file_is_clear(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    rc = main(["config", "show", "--config", str(tmp_path / "absent.yaml")])
    assert rc == 2
    assert "absent.yaml: cannot read config file" in capsys.readouterr().err


def test_console_script_runs() -> None:
    exe = Path(sys.executable).parent / "physhsi"
    proc = subprocess.run([str(exe), "config", "show", "--set", "ppo.x=1"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    proc = subprocess.run(
        [str(exe), "--debug", "config", "show", "--set", "ppo.x=1"], capture_output=True, text=True
    )
    assert "Traceback" in proc.stderr
