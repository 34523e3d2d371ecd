"""The benchmark scripts stay runnable: `make bench` runs each with `--quick`, so each must parse it, and every
project module or name it imports (function-local imports included) must still exist after a move or rename.

Nothing is timed here (benchmarks report ratios in docs/benchmarks.md); this only catches a script that a
refactor broke, which no other test runs.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FILES = sorted((ROOT / "bench").glob("*.py"))
# The benchmarks `make bench` runs (bench/run_all.sh): files with a __main__ block; the rest are modules they share.
SCRIPTS = [p for p in FILES if 'if __name__ == "__main__":' in p.read_text()]
FIRST_PARTY = ("physhsi", "learner", "actors", "transport", "launch", "protos", *(p.stem for p in FILES))
# Needs its own venv (ray[rllib]); `make bench` skips it too (bench/run_all.sh).
NOT_IN_MAKE_BENCH = {"rllib_compare.py"}


def _is_project(module: str | None) -> bool:
    """Returns True when the absolute module name `module` is one of the project's packages."""
    return bool(module) and str(module).split(".")[0] in FIRST_PARTY


def _project_imports(path: Path) -> list[tuple[str, str | None]]:
    """Returns (module, name or None) for every first-party import in the script, at any depth."""
    found: list[tuple[str, str | None]] = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(a.name, None) for a in node.names if _is_project(a.name)]
        elif isinstance(node, ast.ImportFrom) and not node.level and _is_project(node.module):
            found += [(str(node.module), a.name) for a in node.names]
    return found


def _is_submodule(module: str, name: str) -> bool:
    """Returns True when `name` is a submodule of the package `module` (`from physhsi import features`)."""
    try:
        return importlib.util.find_spec(f"{module}.{name}") is not None
    except ModuleNotFoundError:  # `module` is a plain module, not a package
        return False


@pytest.mark.parametrize("script", FILES, ids=lambda p: p.name)
def test_every_project_import_of_a_bench_script_resolves(
    script: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(str(ROOT / "bench"))  # the scripts import their sibling modules so
    missing = []
    for module, name in _project_imports(script):
        if importlib.util.find_spec(module) is None:
            missing.append(module)
        elif name is not None and not (
            hasattr(importlib.import_module(module), name) or _is_submodule(module, name)
        ):
            missing.append(f"{module}.{name}")
    assert missing == [], f"{script.name} imports what no longer exists: {missing}"


@pytest.mark.parametrize(
    "script", [s for s in SCRIPTS if s.name not in NOT_IN_MAKE_BENCH], ids=lambda p: p.name
)
def test_a_bench_script_parses_quick(script: Path) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa")}
    out = subprocess.run(
        [sys.executable, str(script), "--help"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert "--quick" in out.stdout, f"{script.name} has no --quick, which `make bench` passes"


def test_the_import_reader_sees_function_local_and_sibling_imports() -> None:
    imports = _project_imports(ROOT / "bench" / "mechanism.py")
    assert ("learner.checkpoint", "load_learner") in imports  # imported inside check_style()
    assert ("hopper_rollouts", "HopperCollector") in _project_imports(ROOT / "bench" / "ppo_vs_sb3.py")
    assert "hopper_rollouts.py" not in {p.name for p in SCRIPTS} and "ppo_vs_sb3.py" in {
        p.name for p in SCRIPTS
    }
