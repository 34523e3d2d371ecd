"""Import layering (issue 15): dependencies point one way, from the launch layer down to the library.

    launch/  (CLI, training driver, periodic eval)         imported by nothing
    learner/ (pure core + service shell)   actors/          never import each other or launch/
    transport/ (the wire both sides share)                  imports neither side
    physhsi/ (the shared library)                           no learner/actors/transport/launch/Ray/gRPC
    tests/ modules import no test module: what test files share lives in tests/support/

Imports are read with `ast` (module-level and function-local, `TYPE_CHECKING` blocks included), nothing is
imported. A module imports `a.b` when it says `import a.b`, `from a import b` (b a submodule) or
`from a.b import name`. Circles are looked for twice: between modules, and between the packages of
physhsi/ (`physhsi.envs`, `physhsi.motion`, ...; a top-level module such as `physhsi.features` is its own).
"""

from __future__ import annotations

import ast
from collections.abc import Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# What the shared library may not import: the service layers above it, the wire and the cluster runtime.
ABOVE_LIBRARY = ("learner", "actors", "transport", "launch", "ray", "grpc", "protos", "redis")
# The learner's pure core: learner/*.py outside learner/service/ (ppo, amp, gae, learner, checkpoint, ...).
SERVICE_ONLY = ("grpc", "protos", "redis", "transport", "ray", "actors", "launch")


def _module_name(path: Path) -> str:
    """Returns the dotted module name of a .py file under ROOT (a package for its __init__.py)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules(top: str) -> dict[str, Path]:
    """Returns {module name: path} of a package folder or one module file (`top` without .py)."""
    path = ROOT / top
    files = sorted(path.rglob("*.py")) if path.is_dir() else [path.with_suffix(".py")]
    return {_module_name(p): p for p in files}


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Returns the absolute names `name` (at `path`) imports: submodules where they resolve, else the
    module a name is taken from."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                out.add(sub if sub in known else base)
    return out


def _graph(tops: Iterable[str]) -> dict[str, set[str]]:
    """Returns {module: names it imports} over the packages or modules `tops` (paths under ROOT)."""
    modules: dict[str, Path] = {}
    for top in tops:
        modules.update(_modules(top))
    known = set(modules)
    return {name: _imports(name, path, known) for name, path in modules.items()}


def _package(module: str) -> str:
    """Returns the physhsi/ package (or top-level module) a module belongs to: its first two name parts."""
    return ".".join(module.split(".")[:2])


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Returns the strongly connected components with more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def _physhsi_edges() -> dict[str, set[str]]:
    """Returns the import graph of physhsi/ restricted to its own modules (no self-edges)."""
    graph = _graph(["physhsi"])
    return {m: {d for d in deps if d in graph and d != m} for m, deps in graph.items()}


def test_no_module_import_circle_in_physhsi() -> None:
    assert _cycles(_physhsi_edges()) == []


def test_no_package_import_circle_in_physhsi() -> None:
    packages: dict[str, set[str]] = {}
    for module, deps in _physhsi_edges().items():
        src = _package(module)
        packages.setdefault(src, set()).update(_package(d) for d in deps if _package(d) != src)
    assert _cycles(packages) == []


def _offenders(tops: Iterable[str], banned: Iterable[str]) -> list[str]:
    """Returns "module imports dep" for each import of `tops` whose root package is in `banned`."""
    roots = tuple(banned)
    return sorted(
        f"{module} imports {dep}"
        for module, deps in _graph(tops).items()
        for dep in deps
        if dep.split(".")[0] in roots
    )


def test_the_library_imports_nothing_above_it() -> None:
    assert _offenders(["physhsi"], ABOVE_LIBRARY) == []


def test_the_learner_core_imports_no_service_code() -> None:
    core = [str(p.relative_to(ROOT).with_suffix("")) for p in sorted((ROOT / "learner").glob("*.py"))]
    assert "learner/ppo" in core and "learner/service" not in core
    assert _offenders(core, SERVICE_ONLY) == []


def test_learner_and_actors_do_not_import_each_other() -> None:
    assert _offenders(["actors"], ["learner", "launch"]) == []
    assert _offenders(["learner"], ["actors", "launch", "ray"]) == []


def test_transport_imports_neither_side() -> None:
    assert _offenders(["transport"], ["learner", "actors", "launch"]) == []


def test_nothing_below_the_launch_layer_imports_it() -> None:
    tops = ["physhsi", "learner", "actors", "transport"]
    assert _offenders(tops, ["launch"]) == []
    # ...and it really does stand on both sides (a check that reads no file would pass the line above)
    launch_deps = {dep.split(".")[0] for deps in _graph(["launch"]).values() for dep in deps}
    assert {"physhsi", "learner", "actors", "transport"} <= launch_deps


def test_the_reader_sees_function_local_imports() -> None:
    graph = _graph(["physhsi"])
    assert "physhsi.motion.library" in graph["physhsi.envs.motion_hooks"]  # inside task_motion_library()
    assert "physhsi.features" in graph["physhsi.envs.vec_env"]  # `from physhsi import features as F`


def test_the_checker_sees_a_circle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def _is_test_module(module: str) -> bool:
    """Whether a dotted module name names a pytest test file (test_*.py)."""
    return module.rpartition(".")[2].startswith("test_")


def _test_module_imports(graph: dict[str, set[str]]) -> list[str]:
    """Returns "module imports test module" for each import, by a module of tests/, of a test_*.py module:
    by its dotted name (`tests.integration.test_x`) or by its bare file name (`test_x`, importable where
    pytest put the test's folder on sys.path)."""
    tests = {m for m in graph if _is_test_module(m)}
    bare = {m.rpartition(".")[2] for m in tests}
    return sorted(
        f"{module} imports {dep}"
        for module, deps in graph.items()
        for dep in deps
        if dep != module and (dep in tests or dep in bare)
    )


def test_no_test_module_imports_another() -> None:
    """Helpers shared between test files live in tests/support/ (issue 15), never in a test_*.py."""
    assert _test_module_imports(_graph(["tests"])) == []


def test_the_checker_sees_a_test_module_import() -> None:
    graph = {
        "tests.integration.test_a": {"tests.integration.test_b", "tests.support.browser"},
        "tests.integration.test_b": {"test_c", "physhsi.scene.families"},
        "tests.unit.test_c": {"tests.support.learner_core"},
        "tests.support.browser": {"tests.unit.test_c"},
        "tests.support.learner_core": set(),
    }
    assert _test_module_imports(graph) == [
        "tests.integration.test_a imports tests.integration.test_b",
        "tests.integration.test_b imports test_c",
        "tests.support.browser imports tests.unit.test_c",
    ]
    # `from physhsi.scene.families import test_objects` takes a name from a library module
    assert "physhsi.scene.families" in _graph(["tests"])["tests.integration.test_scene_family_sets"]
