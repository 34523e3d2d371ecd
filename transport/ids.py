"""Rules for the identifiers actors send (actor ids, incarnations, hosts, task names).

They become dict keys, Redis hash fields, log lines and `physhsi status` table cells, so they are short
and plain: 1-128 characters from `[A-Za-z0-9._:@/-]` (no spaces, no control or escape characters).
"""

from __future__ import annotations

import re

from physhsi.errors import DataError

MAX_ID_CHARS = 128
ID_CHARSET = "A-Za-z0-9._:@/-"
_ID_RE = re.compile(rf"[{ID_CHARSET}]{{1,{MAX_ID_CHARS}}}")


def id_problem(value: str, allow_empty: bool = False) -> str | None:
    """Returns why `value` is not a valid identifier (a short phrase), or None when it is one."""
    if not value:
        return None if allow_empty else "must not be empty"
    if len(value) > MAX_ID_CHARS:
        return f"is {len(value)} characters long (at most {MAX_ID_CHARS})"
    if _ID_RE.fullmatch(value) is None:
        return f"may only contain the characters [{ID_CHARSET}]"
    return None


def check_id(where: str, value: str, allow_empty: bool = False) -> None:
    """Raises DataError naming `where` (e.g. "fragment field 'actor_id'") when `value` is not a valid id.

    The offending value is not echoed: it may be megabytes long or carry terminal escape sequences.
    """
    problem = id_problem(value, allow_empty)
    if problem is not None:
        raise DataError(f"{where}: {problem}")
