"""The results of a study, keyed by content hash, on disk after every result.

``DIR/results.json`` (``{"schema": ..., "rows": [...]}``, for scripts and for
resuming) and ``DIR/results.csv`` (the same rows, for a spreadsheet) are
rewritten whole after each finished row: written to a temporary file beside
them and moved over the old one with ``os.replace``, an atomic rename on one
file system. An interrupt (Ctrl-C, a killed process) at any instant leaves the
previous complete files, so they always hold every row finished before it.

Starting again on the same folder loads ``results.json``; the rows whose key
is already there are not run again (:meth:`ResultStore.missing`). Rows of
other keys (an earlier study in the same folder) are kept: the store is a
cache of results by content, and a study's report shows its own rows only.
A row whose run failed for a reason outside the variant (a worker that died,
an interrupt) carries ``retry: true`` and is run again.

Rewriting the whole file per row costs ~1 ms per 100 rows here, small against
a run of ~1 s per simulated cycle second.
"""
from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

from crane_twin import outputs
from crane_twin.errors import CraneTwinError
from crane_twin.outputs import check_target

__all__ = ["ResultStore", "StoreError", "RESULTS_SCHEMA", "atomic_write_text", "check_results_folder"]

RESULTS_SCHEMA = "crane_twin.design.results/1"


class StoreError(CraneTwinError):
    """A results folder cannot be read or written."""


def check_results_folder(out, command: str, overwrite: bool = False) -> Path:
    """The results folder of ``command``: new, empty, or one holding its store to resume.

    Parameters
    ----------
    out : path-like
        ``--out``.
    command : str
        ``"sweep"`` or ``"optimize"`` (they resume each other's stores).
    overwrite : bool
        ``--overwrite``: write beside files that are not the command's
        (only its own are replaced).

    Raises
    ------
    OutputError
        ``out`` is a file, or holds files that are not a sweep's or an
        optimisation's and ``overwrite`` is false
        (:func:`crane_twin.outputs.check_target`).
    """
    return check_target(out, command, overwrite)


def atomic_write_text(path, text: str) -> None:
    """Replace ``path`` by a file holding ``text`` (:func:`crane_twin.outputs.atomic_write_text`).

    Raises
    ------
    StoreError
        The folder cannot be written.
    """
    outputs.atomic_write_text(path, text, StoreError)


def _csv_value(value):
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


class ResultStore:
    """Rows keyed by ``row["key"]``, persisted in ``directory`` after each :meth:`add`.

    Parameters
    ----------
    directory : path-like
        The results folder; ``results.json`` in it, if present, is loaded.

    Raises
    ------
    StoreError
        ``results.json`` exists but is not a results file of this schema.
    """

    JSON_NAME = "results.json"
    CSV_NAME = "results.csv"

    def __init__(self, directory):
        self.directory = Path(directory)
        self.rows = {}
        self._planned = {}  # key -> rank of the order rows are written in (plan)
        path = self.json_path
        if path.exists():
            try:
                content = json.loads(path.read_text())
            except (OSError, ValueError) as error:
                raise StoreError(f"{path} cannot be read as results ({error}); move it away or choose another --out") from None
            if not isinstance(content, dict) or content.get("schema") != RESULTS_SCHEMA or \
                    not isinstance(content.get("rows"), list):
                raise StoreError(f"{path} is not a results file of schema {RESULTS_SCHEMA}; "
                                 f"move it away or choose another --out")
            for row in content["rows"]:
                if isinstance(row, dict) and isinstance(row.get("key"), str):
                    self.rows[row["key"]] = row

    @property
    def json_path(self) -> Path:
        return self.directory / self.JSON_NAME

    @property
    def csv_path(self) -> Path:
        return self.directory / self.CSV_NAME

    def __len__(self):
        return len(self.rows)

    def __contains__(self, key):
        return key in self.rows

    def get(self, key):
        return self.rows.get(key)

    def is_done(self, key: str, need_convergence: bool = False) -> bool:
        """Whether the row of ``key`` is finished (and, if asked, carries its convergence check)."""
        row = self.rows.get(key)
        if row is None or row.get("retry"):
            return False
        return not (need_convergence and row.get("status") == "ok" and row.get("converged") is None)

    def missing(self, keys, need_convergence: bool = False) -> list:
        """The keys of ``keys`` not yet done, in order, each once."""
        return [k for k in dict.fromkeys(keys) if not self.is_done(k, need_convergence)]

    def plan(self, keys) -> None:
        """Rows of ``keys`` (a study's plan) are written in this order, whatever order they finish
        in; rows of other keys (earlier studies) follow, as they were. Repeated calls append."""
        for key in keys:
            self._planned.setdefault(key, len(self._planned))

    def ordered(self) -> list:
        """The rows as written: planned keys in plan order, then the others in their order."""
        rank = self._planned
        rows = list(self.rows.values())
        return sorted(rows, key=lambda row: (0, rank[row["key"]]) if row["key"] in rank else (1, 0))

    def add(self, row: dict) -> None:
        """Store a finished row (replacing one of the same key) and rewrite both files."""
        self.rows[row["key"]] = row
        self.write()

    def columns(self, rows=None) -> list:
        """Every column of ``rows`` (default all), in the order first seen."""
        cols = {}
        for row in (self.rows.values() if rows is None else rows):
            cols.update(dict.fromkeys(row))
        return list(cols)

    def csv_text(self, rows=None) -> str:
        """The rows as CSV (header of :meth:`columns`; empty cells for None or missing)."""
        rows = self.ordered() if rows is None else list(rows)
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        cols = self.columns(rows)
        writer.writerow(cols)
        for row in rows:
            writer.writerow([_csv_value(row.get(c)) for c in cols])
        return buffer.getvalue()

    def write(self) -> None:
        """Rewrite ``results.json`` and ``results.csv`` atomically."""
        self.directory.mkdir(parents=True, exist_ok=True)
        rows = self.ordered()
        atomic_write_text(self.json_path, json.dumps({"schema": RESULTS_SCHEMA, "rows": rows}, indent=1) + "\n")
        atomic_write_text(self.csv_path, self.csv_text(rows))
