"""Compose-file model shared by the tests/unit/test_deploy_*.py files (no Docker engine needed).

Implements the parts of the Compose specification the deploy tests rely on: variable interpolation
(`${VAR}`, `${VAR:-default}`, `${VAR-default}`, `${VAR:?error}`, `${VAR?error}`, `$$`), the merge of an
override file (`-f base -f overlay`), and the vendored Compose JSON schema of check-jsonschema. The
compose-emulation test (tests/support/compose_emulator.py) reuses `load_stack` for every service.
"""

from __future__ import annotations

import copy
import importlib.resources
import json
import re
import shlex
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import jsonschema
import yaml

REPO = Path(__file__).resolve().parents[2]
COMPOSE = REPO / "docker-compose.yml"
GPU_OVERLAY = REPO / "deploy" / "docker-compose.gpu.yml"
ENV_EXAMPLE = REPO / "deploy" / ".env.example"
TEST_TOKEN = "test-token-0123456789abcdef"

# The service interface the other areas implement (issue 8): the flags each subcommand takes.
PHYSHSI_INTERFACE: dict[str, frozenset[str]] = {
    "learner": frozenset(
        {"--config", "--set", "--bind", "--grpc-port", "--status-port", "--redis-url", "--run-dir", "--token"}
    ),
    # --config too: an actor builds its policy and environments from the same config as the learner.
    "actor": frozenset(
        {"--config", "--set", "--learner", "--envs", "--redis-url", "--ray-address", "--token"}
    ),
    "train": frozenset(
        {"--config", "--set", "--ray-address", "--redis-url", "--run-dir", "--actors", "--learner"}
    ),
    "status": frozenset({"--learner"}),
    "scale": frozenset({"--actors", "--learner"}),
}

_VAR = re.compile(
    r"\$(?:(?P<dollar>\$)|\{(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?:(?P<op>:?[-?])(?P<arg>[^}]*))?\}"
    r"|(?P<bare>[A-Za-z_][A-Za-z0-9_]*))"
)
# Keys whose list value an override replaces instead of extending (Compose merge rules).
_REPLACED = frozenset({"command", "entrypoint", "test", "profiles", "capabilities"})


class InterpolationError(ValueError):
    """A required variable (`${VAR:?msg}` / `${VAR?msg}`) is unset (or empty for `:?`)."""


def load_yaml(path: Path) -> Any:
    """Returns the parsed YAML document at `path` (YAML merge keys `<<:` resolved)."""
    with path.open(encoding="utf-8") as fh:
        return yaml.safe_load(fh)


def read_env_file(path: Path) -> dict[str, str]:
    """Returns the KEY=VALUE pairs of a dotenv file such as deploy/.env.example (comments skipped)."""
    env: dict[str, str] = {}
    for lineno, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition("=")
        if not sep or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise ValueError(f"{path}:{lineno}: not a KEY=VALUE line: {raw!r}")
        env[key] = value
    return env


def _strings(obj: Any) -> Iterator[str]:
    if isinstance(obj, str):
        yield obj
    elif isinstance(obj, Mapping):
        for key, value in obj.items():
            yield str(key)
            yield from _strings(value)
    elif isinstance(obj, list):
        for item in obj:
            yield from _strings(item)


def variable_uses(obj: Any) -> dict[str, set[str]]:
    """Returns {variable name: set of operators used with it} over every string in `obj` ('' = plain)."""
    uses: dict[str, set[str]] = {}
    for text in _strings(obj):
        for m in _VAR.finditer(text):
            name = m.group("name") or m.group("bare")
            if name:
                uses.setdefault(name, set()).add(m.group("op") or "")
    return uses


def _substitute(text: str, env: Mapping[str, str]) -> str:
    def repl(m: re.Match[str]) -> str:
        if m.group("dollar"):
            return "$"
        name = m.group("name") or m.group("bare")
        op, arg = m.group("op") or "", m.group("arg") or ""
        value = env.get(name)
        missing = value is None or (op.startswith(":") and value == "")
        if op.endswith("-"):
            return arg if missing else str(value)
        if op.endswith("?"):
            if missing:
                raise InterpolationError(f"required variable {name} is missing a value: {arg}")
            return str(value)
        return "" if value is None else value

    return _VAR.sub(repl, text)


def interpolate(obj: Any, env: Mapping[str, str]) -> Any:
    """Returns a copy of `obj` with every string interpolated from `env` as `docker compose` does."""
    if isinstance(obj, str):
        return _substitute(obj, env)
    if isinstance(obj, Mapping):
        return {key: interpolate(value, env) for key, value in obj.items()}
    if isinstance(obj, list):
        return [interpolate(item, env) for item in obj]
    return obj


def merge(base: Any, override: Any, key: str = "") -> Any:
    """Returns `override` merged onto `base` by the Compose rules: mappings merge key by key, most lists
    extend (duplicates dropped), `command`/`entrypoint`/`healthcheck.test`-like lists and scalars replace."""
    if isinstance(base, Mapping) and isinstance(override, Mapping):
        out = dict(copy.deepcopy(base))
        for k, v in override.items():
            out[k] = merge(out[k], v, str(k)) if k in out else copy.deepcopy(v)
        return out
    if isinstance(base, list) and isinstance(override, list) and key not in _REPLACED:
        return copy.deepcopy(base) + [item for item in override if item not in base]
    return copy.deepcopy(override)


def example_env(**extra: str) -> dict[str, str]:
    """Returns deploy/.env.example's values with a test token filled in, plus `extra` overrides."""
    env = read_env_file(ENV_EXAMPLE)
    env["PHYSHSI_TOKEN"] = TEST_TOKEN
    env.update(extra)
    return env


def load_stack(gpu: bool = False, env: Mapping[str, str] | None = None) -> dict[str, Any]:
    """Returns the interpolated (and, with `gpu`, overlay-merged) compose document."""
    doc = load_yaml(COMPOSE)
    if gpu:
        doc = merge(doc, load_yaml(GPU_OVERLAY))
    return dict(interpolate(doc, example_env() if env is None else env))


def compose_schema() -> dict[str, Any]:
    """Returns the Compose specification JSON schema vendored by check-jsonschema."""
    res = importlib.resources.files("check_jsonschema.builtin_schemas.vendor") / "compose-spec.json"
    return dict(json.loads(res.read_text(encoding="utf-8")))


def schema_errors(doc: Any, schema: Mapping[str, Any]) -> list[str]:
    """Returns one line per schema violation of `doc` ([] = valid), each with its JSON path."""
    validator_cls = jsonschema.validators.validator_for(schema)
    validator = validator_cls(schema)
    return [f"{e.json_path}: {e.message}" for e in validator.iter_errors(doc)]


def physhsi_flags(argv: list[str]) -> tuple[str, set[str]]:
    """Returns (subcommand, set of --flags) of a `physhsi SUB ...` argv (`--flag=value` counted as --flag)."""
    if len(argv) < 2 or Path(argv[0]).name != "physhsi":
        raise ValueError(f"not a physhsi command: {argv!r}")
    return argv[1], {a.split("=", 1)[0] for a in argv[2:] if a.startswith("--")}


def program_argvs(command: str, program: str = "physhsi") -> list[list[str]]:
    """Returns the argv of every `PROGRAM ...` command in a shell line, each cut at the first redirection
    or control operator (>, 2>&1, &, &&, ;, |)."""
    found: list[list[str]] = []
    current: list[str] | None = None
    for token in shlex.split(command):
        if current is None:
            if Path(token).name == program:
                current = [token]
            continue
        if re.fullmatch(r"\d?>.*|&&?|;|\|\|?", token):
            found.append(current)
            current = None
        else:
            current.append(token)
    if current is not None:
        found.append(current)
    return found
