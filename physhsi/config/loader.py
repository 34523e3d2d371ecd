"""Load, override, validate and dump configs.

A config file is YAML whose keys mirror the dataclasses in `physhsi.config.schema`; it only overrides
defaults. Unknown keys and wrong types raise `ConfigError` naming the key path and the file.
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
import urllib.parse
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import yaml

from physhsi.config.schema import Config
from physhsi.errors import ConfigError

T = TypeVar("T")


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", str(tp))


_FLOAT_RE = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def _coerce_scalar(tp: type, value: Any, where: str) -> Any:
    """Returns `value` as `tp` (bool/int/float/str), refusing lossy or surprising conversions."""
    if tp is bool:
        if isinstance(value, bool):
            return value
    elif tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif tp is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, str) and _FLOAT_RE.fullmatch(value.strip()):
            return float(value)  # YAML 1.1 reads '1e-4' (no dot) as a string; it is a number to a user
    elif tp is str:
        if isinstance(value, str):
            return value
    else:  # pragma: no cover - schema uses only the types above
        raise ConfigError(f"{where}: unsupported schema type {tp!r}")
    raise ConfigError(f"{where}: expected {_type_name(tp)}, got {type(value).__name__} {value!r}")


def _coerce(tp: Any, value: Any, where: str) -> Any:
    """Returns `value` converted to the annotated type `tp`, or raises ConfigError naming `where`."""
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping of {tp.__name__} fields, got {value!r}")
        return build(tp, value, where)
    origin = typing.get_origin(tp)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, Sequence) or isinstance(value, str):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__} {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{where}: expected a list of {len(args)} values, got {len(value)}")
        return tuple(_coerce(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if origin in (typing.Union, types.UnionType):
        errors = []
        for arg in typing.get_args(tp):
            if arg is type(None):
                if value is None:
                    return None
                continue
            try:
                return _coerce(arg, value, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if errors else f"{where}: expected None, got {value!r}")
    return _coerce_scalar(tp, value, where)


@dataclasses.dataclass(frozen=True)
class Retired:
    """A key removed from the schema: why, and the value saved configs and checkpoints hold for it."""

    reason: str
    old_default: Any = 0
    any_value: bool = False  # dropped at any value: a duplicate that never had an effect of its own


# Keys that were removed from the schema. Saved configs and checkpoints still hold them at their old
# default (or None), which is dropped; any other value is refused with the reason (`any_value`: dropped).
RETIRED: dict[str, Retired] = {
    "service.obs_dim": Retired(
        "the observation sizes come from physhsi.envs (or `physhsi learner --obs-dim/--amp-dim`)"
    ),
    "service.amp_dim": Retired(
        "the observation sizes come from physhsi.envs (or `physhsi learner --obs-dim/--amp-dim`)"
    ),
    "env.num_envs": Retired("actors.envs_per_actor sets the environments per actor", 16, any_value=True),
    "actors.send_queue_size": Retired("it was never read: an actor sends each fragment as it is made", 4),
}


def _retired(path: str, value: Any) -> bool:
    """Returns True when `path` is a retired key at its old default (to drop); raises ConfigError if set."""
    entry = RETIRED.get(path)
    if entry is None:
        return False
    if entry.any_value or value is None or value == entry.old_default:
        return True
    raise ConfigError(f"config key '{path}' was removed: {entry.reason}")


def build(cls: type[T], data: Mapping[str, Any], where: str = "") -> T:
    """Returns an instance of dataclass `cls` from defaults overridden by `data` (nested mappings)."""
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        path = f"{where}.{key}" if where else str(key)
        if _retired(path, value):
            continue
        if key not in names:
            valid = ", ".join(sorted(names))
            raise ConfigError(f"unknown config key '{path}' (valid keys here: {valid})")
        kwargs[key] = _coerce(hints[key], value, path)
    return cls(**kwargs)


def to_dict(obj: Any) -> Any:
    """Returns a plain YAML-ready structure (dicts, lists, scalars) for a config dataclass."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple):
        return [to_dict(v) for v in obj]
    return obj


def _deep_merge(base: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _deep_merge(dict(out[key]), value)
        else:
            out[key] = value
    return out


def parse_set(item: str) -> dict[str, Any]:
    """Returns the nested override mapping for one `a.b.c=value` string; the value is parsed as YAML."""
    if "=" not in item:
        raise ConfigError(f"--set '{item}': expected KEY.PATH=VALUE")
    key, raw = item.split("=", 1)
    parts = key.strip().split(".")
    if not key.strip() or any(not p for p in parts):
        raise ConfigError(f"--set '{item}': empty key")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set '{item}': value is not valid YAML ({exc})") from exc
    nested: dict[str, Any] = {parts[-1]: value}
    for part in reversed(parts[:-1]):
        nested = {part: nested}
    return nested


def with_values(cfg: Config, values: Mapping[str, Any]) -> Config:
    """Returns `cfg` with the dotted keys of `values` replaced (e.g. {"service.grpc_port": 0}), type-checked
    like a config file's keys but not validated against the invariants (tests and benchmarks use values,
    such as status_port -1 = no HTTP server, that a run may not)."""
    data = to_dict(cfg)
    for key, value in values.items():
        section, _, name = key.partition(".")
        if section not in data or name not in data[section]:
            raise ConfigError(f"{key}: unknown config key")
        data[section][name] = value
    return build(Config, data)


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config file ({exc.strerror})") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: invalid YAML: {exc}") from exc
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping, got {type(data).__name__}")
    return data


def load_config(path: str | Path | None = None, overrides: Sequence[str] = ()) -> Config:
    """Returns the resolved Config: defaults, then the YAML file at `path`, then `--set` overrides."""
    data: dict[str, Any] = {}
    source = "defaults"
    if path is not None:
        data = _read_yaml(Path(path))
        source = str(path)
    try:
        cfg = build(Config, data)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    for item in overrides:
        merged = _deep_merge(to_dict(cfg), parse_set(item))
        try:
            cfg = build(Config, merged)
        except ConfigError as exc:
            raise ConfigError(f"--set {item}: {exc}") from None
    validate(cfg, source)
    return cfg


def validate(cfg: Config, source: str = "config") -> None:
    """Raises ConfigError naming `source` and the first broken value invariant (`physhsi.config.invariants`)."""
    from physhsi.config.invariants import violations

    problems = violations(cfg)
    if problems:
        raise ConfigError(f"{source}: {problems[0]}")


def dump_config(cfg: Config) -> str:
    """Returns the resolved config as YAML text that `load_config` reads back identically."""
    return yaml.safe_dump(to_dict(cfg), sort_keys=False, default_flow_style=False)


REDACTED = "REDACTED"  # stands in for a password in a saved URL
_SECRET_QUERY_KEYS = {"password", "passwd", "pass"}


def redact_url(url: str) -> str:
    """Returns `url` with the password of its user-info and any `password=` query value replaced by REDACTED.

    The host, port, user name, database and other query values stay, so the saved config still says where
    the run's Redis was.
    """
    parts = urllib.parse.urlsplit(url)
    netloc = parts.netloc
    if parts.password is not None:
        userinfo, host = netloc.rsplit("@", 1)
        netloc = f"{userinfo.split(':', 1)[0]}:{REDACTED}@{host}"
    query = urllib.parse.parse_qsl(parts.query, keep_blank_values=True)
    if any(k.lower() in _SECRET_QUERY_KEYS for k, _ in query):
        query = [(k, REDACTED if k.lower() in _SECRET_QUERY_KEYS else v) for k, v in query]
        return urllib.parse.urlunsplit(parts._replace(netloc=netloc, query=urllib.parse.urlencode(query)))
    return urllib.parse.urlunsplit(parts._replace(netloc=netloc))


def is_redacted(url: str) -> bool:
    """Returns True when `url` carries a password that `redact_url` replaced."""
    parts = urllib.parse.urlsplit(url)
    query = urllib.parse.parse_qsl(parts.query, keep_blank_values=True)
    return parts.password == REDACTED or any(
        k.lower() in _SECRET_QUERY_KEYS and v == REDACTED for k, v in query
    )


def without_secrets(cfg: Config) -> Config:
    """Returns `cfg` fit to write into a file: the shared token blanked (it comes from $PHYSHSI_TOKEN) and
    the Redis password redacted (a resumed run gets the real URL from --redis-url)."""
    service = dataclasses.replace(cfg.service, token="", redis_url=redact_url(cfg.service.redis_url))
    return dataclasses.replace(cfg, service=service)


def save_config(cfg: Config, path: str | Path) -> Path:
    """Writes the resolved config YAML, without secrets, to `path` (atomically) and returns the path."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_suffix(target.suffix + ".tmp")
    tmp.write_text(dump_config(without_secrets(cfg)))
    tmp.replace(target)
    return target
