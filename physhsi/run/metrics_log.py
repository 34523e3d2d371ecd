"""An append-only CSV of training scalars in the run directory (`RUN_DIR/metrics.csv`).

One row per progress tick. Columns are fixed by the first row written; later rows may omit columns (empty
cells) but must not add new ones, so the file stays a plain rectangular CSV that any tool can read. (A run
resumed from an older run directory therefore keeps that run's columns.) Columns of an older file that
were renamed since (`metric_keys.LEGACY_COLUMNS`) are written from, and read back as, today's key.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path

from physhsi import metric_keys
from physhsi.errors import DataError

METRICS_FILE = "metrics.csv"
# The columns of a new run's file: named as in `physhsi.metric_keys` (and the learner, and the dashboard).
DEFAULT_COLUMNS = metric_keys.CSV_COLUMNS


class MetricsLog:
    """Appends rows of scalars to `run_dir/metrics.csv` (resuming a run appends to the same file)."""

    def __init__(self, run_dir: str | Path, columns: tuple[str, ...] = DEFAULT_COLUMNS) -> None:
        self.path = Path(run_dir) / METRICS_FILE
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists() and self.path.stat().st_size > 0:
            with self.path.open(newline="") as fh:
                header = next(csv.reader(fh), None)
            self.columns = tuple(header) if header else columns
        else:
            self.columns = columns
            with self.path.open("w", newline="") as fh:
                csv.writer(fh).writerow(self.columns)

    def append(self, row: Mapping[str, float | int | None]) -> None:
        """Writes one row; unknown keys are ignored, missing ones left empty, NaN written empty."""
        cells = []
        for col in self.columns:
            value = row.get(metric_keys.LEGACY_COLUMNS.get(col, col))
            if value is None or (isinstance(value, float) and math.isnan(value)):
                cells.append("")
            else:
                cells.append(f"{value:.6g}" if isinstance(value, float) else str(value))
        with self.path.open("a", newline="") as fh:
            csv.writer(fh).writerow(cells)

    def last_row(self) -> dict[str, float] | None:
        """Returns the last data row as column -> value (NaN for empty or non-numeric cells), None if none."""
        last = None
        with self.path.open(newline="") as fh:
            reader = csv.reader(fh)
            next(reader, None)
            for last in reader:  # noqa: B007 - only the last row is wanted
                pass
        if not last:
            return None
        return {_current(name): _number(cell) for name, cell in zip(self.columns, last, strict=False)}


def _current(column: str) -> str:
    """Returns today's key of a metrics.csv column (the same name unless it was renamed since)."""
    return metric_keys.LEGACY_COLUMNS.get(column, column)


def _number(cell: str) -> float:
    try:
        return float(cell) if cell else math.nan
    except ValueError:
        return math.nan


def read_metrics(run_dir: str | Path) -> dict[str, list[float]]:
    """Returns column -> values (NaN for empty cells) from `run_dir/metrics.csv`; DataError if unreadable.

    A renamed column of an older file comes back under today's key (`metric_keys.LEGACY_COLUMNS`).
    """
    path = Path(run_dir) / METRICS_FILE
    if not path.is_file():
        raise DataError(f"{path}: no metrics file (is {run_dir} a physhsi run directory?)")
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if not header:
            raise DataError(f"{path}: empty metrics file")
        data: dict[str, list[float]] = {_current(name): [] for name in header}
        for line_no, row in enumerate(reader, start=2):
            if len(row) != len(header):
                raise DataError(f"{path}: line {line_no} has {len(row)} cells, header has {len(header)}")
            for name, cell in zip(header, row, strict=True):
                try:
                    data[_current(name)].append(float(cell) if cell else math.nan)
                except ValueError as exc:
                    raise DataError(
                        f"{path}: line {line_no}, column '{name}': not a number: {cell!r}"
                    ) from exc
    return data
