"""The results table of a sweep: DIR/results.parquet (pyarrow) and DIR/results.csv (ours).

One row per flight, in the run table's order, rewritten (to a temporary file, then renamed) each
time a row arrives, so a sweep stopped at any moment leaves every finished row on disk in both
files. Reopening the directory resumes: rows of keys already there are kept, only the missing
ones (and ``failed`` ones: a worker's death is not a result of the flight's parameters) run again.
DIR/sweep.json describes the sweep (SPEC, axes, controllers, size) for the report and analyze.py.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Iterable

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

from quad_msgs_py.run_status import disk_full

PARQUET, CSV, DESCRIPTION = "results.parquet", "results.csv", "sweep.json"
FAILED = "failed"  # the status of a flight that raised (quad_studies.sweep.flight): a row, not a crashed sweep
# Columns that differ between two runs of one flight (time, place, Ray's retries); everything else
# is bit for bit.
RUN_COLUMNS = ("wall_s", "rtf", "startup_s", "task_s", "host", "pid", "attempt")


def read_rows(directory: str | Path) -> list[dict[str, Any]]:
    """The rows of DIR/results.parquet (none if there is no file)."""
    path = Path(directory) / PARQUET
    return pq.read_table(path).to_pylist() if path.is_file() else []


class StoreError(RuntimeError):
    """A file of the sweep directory could not be written (a full disk...): one line. The files
    already there stay as they were (each is replaced whole, or not at all)."""


def write_error(path: Path, exc: OSError) -> StoreError:
    what = "disk full" if disk_full(exc) else "cannot write"
    return StoreError(f"{what}: {path} ({os.strerror(exc.errno) if exc.errno else exc})")


def _replace(path: Path, write) -> None:
    tmp = path.with_name(path.name + ".tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise write_error(path, exc) from None


class ResultStore:
    """The rows of one sweep directory, by key."""

    def __init__(self, directory: str | Path, order: Iterable[str]) -> None:
        self.dir = Path(directory)
        self.order = {key: i for i, key in enumerate(order)}  # key -> position in the run table
        self.rows = {row["key"]: row for row in read_rows(self.dir)
                     if row["key"] in self.order and row["status"] != FAILED}

    def missing(self) -> list[str]:
        """Keys of the run table without a finished row, in table order."""
        return [key for key in self.order if key not in self.rows]

    def describe(self, description: dict[str, Any]) -> None:
        _replace(self.dir / DESCRIPTION, lambda p: p.write_text(json.dumps(description, indent=2) + "\n"))

    def add(self, row: dict[str, Any]) -> None:
        """Keep ``row`` and rewrite both files."""
        self.rows[row["key"]] = row
        self.write()

    def table(self) -> pa.Table:
        rows = sorted(self.rows.values(), key=lambda r: self.order[r["key"]])
        columns: dict[str, None] = {}
        for row in rows:
            columns.update(dict.fromkeys(row))
        return pa.Table.from_pylist([{c: row.get(c) for c in columns} for row in rows])

    def write(self) -> None:
        table = self.table()
        _replace(self.dir / PARQUET, lambda p: pq.write_table(table, p))
        _replace(self.dir / CSV, lambda p: pa_csv.write_csv(table, p))
