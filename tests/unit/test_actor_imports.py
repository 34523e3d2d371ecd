"""The rollout actors never render: no module under actors/ imports the preview or the renderer.

Rendering belongs to the periodic evaluation in the learner's process (launch/periodic_eval.py); on an
actor it would cost the hot path and need offscreen GL on every rollout node. Imports are read with `ast`,
so one inside a function or behind `if TYPE_CHECKING` counts too.
"""

from __future__ import annotations

import ast
from pathlib import Path

ACTORS = Path(__file__).resolve().parents[2] / "actors"
FORBIDDEN = ("physhsi.evaluation.preview", "physhsi.envs.render")


def imported_modules(source: str) -> set[str]:
    """Returns every module an `import` / `from ... import` in `source` names, with `from a import b` also
    as `a.b` (b may be a submodule)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{alias.name}" for alias in node.names)
    return found


def _forbidden(modules: set[str]) -> set[str]:
    return {m for m in modules for bad in FORBIDDEN if m == bad or m.startswith(bad + ".")}


def test_the_check_sees_every_import_form() -> None:
    source = (
        "import physhsi.envs.render\n"
        "from physhsi.evaluation import preview\n"
        "def f():\n    from physhsi.evaluation.preview import render_preview\n"
        "from physhsi.envs import tasks\n"
    )
    assert _forbidden(imported_modules(source)) == {
        "physhsi.envs.render", "physhsi.evaluation.preview", "physhsi.evaluation.preview.render_preview",
    }  # fmt: skip


def test_no_actor_module_imports_the_preview_or_the_renderer() -> None:
    files = sorted(ACTORS.rglob("*.py"))
    assert len(files) >= 3, f"no actor modules found under {ACTORS}"
    offenders = {
        str(path.relative_to(ACTORS.parent)): sorted(bad)
        for path in files
        if (bad := _forbidden(imported_modules(path.read_text())))
    }
    assert offenders == {}, f"the rollout actors must not render: {offenders}"
