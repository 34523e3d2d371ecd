"""The schema's own documentation: every config key with its type, value and help text (field metadata).

`physhsi config show --help-fields` prints `format_fields(cfg)`; the help texts live beside the fields in
`physhsi.config.schema` (`metadata["help"]`), so this module holds no text of its own.
"""

from __future__ import annotations

import dataclasses
import textwrap
import typing
from dataclasses import dataclass
from typing import Any

from physhsi.config.schema import Config


@dataclass(frozen=True)
class FieldDoc:
    """One leaf config key: its dotted path, type name and help text."""

    key: str
    type_name: str
    help: str


def _type_name(tp: Any) -> str:
    name = getattr(tp, "__name__", None)
    return name if name is not None and not typing.get_args(tp) else str(tp).replace("typing.", "")


def field_docs(cls: type = Config, prefix: str = "") -> list[FieldDoc]:
    """Returns the leaf fields of dataclass `cls` (nested sections flattened to dotted keys), in order."""
    hints = typing.get_type_hints(cls)
    out: list[FieldDoc] = []
    for f in dataclasses.fields(cls):
        key = f"{prefix}{f.name}"
        tp = hints[f.name]
        if dataclasses.is_dataclass(tp) and isinstance(tp, type):
            out.extend(field_docs(tp, f"{key}."))
        else:
            out.append(FieldDoc(key, _type_name(tp), str(f.metadata.get("help", ""))))
    return out


def section_docs(cls: type = Config) -> dict[str, str]:
    """Returns section name -> help text for the nested sections of `cls`."""
    hints = typing.get_type_hints(cls)
    return {
        f.name: str(f.metadata.get("help", ""))
        for f in dataclasses.fields(cls)
        if dataclasses.is_dataclass(hints[f.name])
    }


def _value(cfg: Config, key: str) -> Any:
    obj: Any = cfg
    for part in key.split("."):
        obj = getattr(obj, part)
    return list(obj) if isinstance(obj, tuple) else obj


def format_fields(cfg: Config) -> str:
    """Returns one block per key: `key: type = value` (the resolved value), then its help text indented."""
    sections = section_docs()
    lines: list[str] = []
    current = None
    for doc in field_docs():
        head = doc.key.split(".", 1)[0] if "." in doc.key else None
        if head != current and head is not None:
            lines.append(f"# {head}: {sections.get(head, '')}")
            current = head
        lines.append(f"{doc.key}: {doc.type_name} = {_value(cfg, doc.key)!r}")
        lines.extend(textwrap.wrap(doc.help, width=100, initial_indent="    ", subsequent_indent="    "))
    return "\n".join(lines) + "\n"
