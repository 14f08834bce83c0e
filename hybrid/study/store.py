"""The result store: one SQLite file per study (stdlib sqlite3, write-ahead log).

Each finished run is one row of ``results``, written in one transaction, keyed by the run's key
(:func:`hybrid.study.spec.run_key`): a study killed at any moment, SIGKILL included, loses at most
the runs in flight, never a finished one, and running it again skips every key already stored.
The row carries the run's outcome, its curves (training and test return per episode, test
success, the Q estimates along the reference plan, the value of each single atom) and its
reference (optimal length, exact values along the reference plan) as JSON. The ``meta`` table
holds the study's specification, so a store is never filled by two different studies.
"""

from __future__ import annotations

import json
import sqlite3
import time
from pathlib import Path

from hybrid.errors import InputFileError, UsageError
from hybrid.study.spec import StudySpec

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS results (
    key TEXT PRIMARY KEY,
    task TEXT NOT NULL,
    seed INTEGER NOT NULL,
    label TEXT NOT NULL,
    factors TEXT NOT NULL,
    config TEXT NOT NULL,
    success INTEGER NOT NULL,
    optimal INTEGER NOT NULL,
    first_success_iteration INTEGER,
    first_optimal_iteration INTEGER,
    iterations INTEGER NOT NULL,
    episodes INTEGER NOT NULL,
    seconds REAL NOT NULL,
    training_seconds REAL NOT NULL,
    stopped TEXT NOT NULL,
    worker TEXT,
    finished REAL NOT NULL,
    reference TEXT NOT NULL,
    curves TEXT NOT NULL
);
"""
COLUMNS = (
    "key",
    "task",
    "seed",
    "label",
    "factors",
    "config",
    "success",
    "optimal",
    "first_success_iteration",
    "first_optimal_iteration",
    "iterations",
    "episodes",
    "seconds",
    "training_seconds",
    "stopped",
    "worker",
    "finished",
    "reference",
    "curves",
)
JSON_COLUMNS = ("factors", "config", "reference", "curves")


class Store:
    """A study's SQLite store at ``path`` (created with its folder unless ``must_exist``)."""

    def __init__(self, path: str | Path, must_exist: bool = False):
        self.path = Path(path)
        if must_exist and not self.path.is_file():
            raise InputFileError(
                f"{self.path}: no study store here", hint="give the store that `hybrid study` wrote (--store)"
            )
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.connection = sqlite3.connect(self.path, timeout=60, isolation_level=None)
            self.connection.execute("PRAGMA journal_mode=WAL")
            self.connection.executescript(SCHEMA)
        except (OSError, sqlite3.DatabaseError) as exc:
            raise InputFileError(f"{self.path}: cannot open the study store: {exc}") from None

    def spec(self) -> StudySpec | None:
        row = self.connection.execute("SELECT value FROM meta WHERE key = 'spec'").fetchone()
        return StudySpec.from_dict(json.loads(row[0])) if row else None

    def bind(self, spec: StudySpec) -> None:
        """Record ``spec`` in a new store; refuse a store that holds another study."""
        stored = self.spec()
        if stored is None:
            with self.connection:
                self.connection.execute("BEGIN IMMEDIATE")
                self.connection.execute(
                    "INSERT OR IGNORE INTO meta VALUES ('spec', ?)", (json.dumps(spec.to_dict()),)
                )
                self.connection.execute(
                    "INSERT OR IGNORE INTO meta VALUES ('created', ?)", (time.strftime("%Y-%m-%dT%H:%M:%S"),)
                )
            stored = self.spec()
        if stored != spec:
            raise UsageError(
                f"{self.path} holds the study {stored.name!r} with other settings than this one",
                hint="choose another --store for this study, or run the study it holds",
            )

    def done_keys(self) -> set[str]:
        return {row[0] for row in self.connection.execute("SELECT key FROM results")}

    def iterations_by_task(self) -> dict[str, tuple[int, int]]:
        """task -> (runs stored, their agent-iterations)."""
        query = "SELECT task, COUNT(*), SUM(iterations) FROM results GROUP BY task"
        return {task: (runs, total) for task, runs, total in self.connection.execute(query)}

    def add(self, row: dict) -> bool:
        """Write one finished run in one transaction; False if its key was already stored."""
        values = [json.dumps(row[c]) if c in JSON_COLUMNS else row.get(c) for c in COLUMNS]
        with self.connection:
            self.connection.execute("BEGIN IMMEDIATE")
            cursor = self.connection.execute(
                f"INSERT OR IGNORE INTO results ({', '.join(COLUMNS)}) VALUES ({', '.join('?' * len(COLUMNS))})",
                values,
            )
        return cursor.rowcount == 1

    def count(self) -> int:
        return self.connection.execute("SELECT COUNT(*) FROM results").fetchone()[0]

    def rows(self, curves: bool = True) -> list[dict]:
        """Every stored result, JSON columns decoded (``curves=False`` leaves the curves out)."""
        columns = [c for c in COLUMNS if curves or c != "curves"]
        out = []
        for values in self.connection.execute(f"SELECT {', '.join(columns)} FROM results ORDER BY finished"):
            row = dict(zip(columns, values, strict=True))
            for c in JSON_COLUMNS:
                if c in row:
                    row[c] = json.loads(row[c])
            out.append(row)
        return out

    def close(self) -> None:
        self.connection.close()


def default_store(spec: StudySpec) -> Path:
    """Where a study's store goes unless --store says otherwise: studies/<name>.sqlite."""
    return Path("studies") / f"{spec.name}.sqlite"
