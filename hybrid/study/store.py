"""The result store: one SQLite file per study (stdlib sqlite3, write-ahead log).

Each finished run is one row of ``results``, written in one transaction, keyed by the run's key
(:func:`hybrid.study.spec.run_key`): a study killed at any moment, SIGKILL included, loses at most
the runs in flight, never a finished one, and running it again skips every key already stored.
The row carries the run's outcome, its curves (training and test return per episode, test
success, the Q estimates along the reference plan, the value of each single atom) and its
reference (optimal length, exact values along the reference plan) as JSON. The ``meta`` table
holds the study's specification, so a store is never filled by two different studies.

Several study processes on one machine share a store through ``claims``: a process claims a run
(or a batch's runs together) right before it trains it, with its host, its process id and a lease
that its heartbeat renews while it trains (:class:`Claimant`, :class:`Heartbeat`); another process
skips a run claimed under a live lease, and takes one whose lease expired (its process died). A
claim goes when the run's row is stored or when its process stops. SQLite's locks hold between
processes of one machine only: across machines, divide a study with the Ray executor (or shards
merged afterwards), not with a store on a network file system.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterable
from dataclasses import dataclass, fields, replace
from itertools import accumulate, pairwise
from pathlib import Path

import numpy as np

from hybrid.errors import InputFileError, UsageError
from hybrid.study.spec import StudySpec


@dataclass(frozen=True)
class RunRow:
    """One finished run as the store holds it: a row of the ``results`` table, whose columns are
    made from these fields (one copy of the schema). ``factors``, ``config``, ``reference`` and
    ``curves`` are stored as JSON. A row also reads like the dict it replaced (``row["key"]``): the
    report's frame and the exports read columns by name."""

    key: str  # the run's key (hybrid.study.spec.run_key): its task and whole configuration
    task: str
    seed: int
    label: str  # the configuration's factor levels, as the report names it
    factors: dict  # factor -> level
    config: dict  # the whole TrainConfig
    success: int  # 1: some test episode reached the goal
    optimal: int  # 1: some test episode's plan was optimal
    first_success_iteration: int | None
    first_optimal_iteration: int | None
    iterations: int
    episodes: int
    seconds: float  # the whole run (a batch's: until the run left it)
    training_seconds: float
    stopped: str  # the stop rule that ended it, or "cap"
    worker: str | None  # host:pid (CPU) that trained it
    finished: float  # when it was stored (Unix time)
    reference: dict  # optimal length, exact values along the reference plan
    curves: dict  # training and test curves, Q estimates, single atoms' values

    def __getitem__(self, column: str):
        return getattr(self, column)

    def to_dict(self) -> dict:
        return {name: getattr(self, name) for name in COLUMNS}

    @classmethod
    def from_dict(cls, data: dict) -> RunRow:
        """A row from its columns (an export's line, another store's row; ``worker`` may lack)."""
        return cls(**{name: data.get(name) for name in COLUMNS})


# field annotation -> SQL column type
_SQL_TYPES = {
    "str": "TEXT NOT NULL",
    "int": "INTEGER NOT NULL",
    "float": "REAL NOT NULL",
    "dict": "TEXT NOT NULL",
    "int | None": "INTEGER",
    "str | None": "TEXT",
}
COLUMNS = tuple(f.name for f in fields(RunRow))
JSON_COLUMNS = tuple(f.name for f in fields(RunRow) if f.type == "dict")
SCHEMA = (
    "CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);\n"
    "CREATE TABLE IF NOT EXISTS results (\n"
    + ",\n".join(
        f"    {f.name} {'TEXT PRIMARY KEY' if f.name == 'key' else _SQL_TYPES[f.type]}"
        for f in fields(RunRow)
    )
    + "\n);\n"
    """CREATE TABLE IF NOT EXISTS claims (
    key TEXT PRIMARY KEY,
    owner TEXT NOT NULL,
    host TEXT NOT NULL,
    pid INTEGER NOT NULL,
    claimed REAL NOT NULL,
    expires REAL NOT NULL
);
"""
)


class Store:
    """A study's SQLite store at ``path`` (created with its folder unless ``must_exist``).

    An SQLite file that holds other tables than a store's is refused, never adopted; ``read_only``
    (the report) opens an existing store without writing to it, so that reading a file that is not
    a store leaves it as it was."""

    def __init__(self, path: str | Path, must_exist: bool = False, read_only: bool = False):
        self.path = Path(path)
        if (must_exist or read_only) and not self.path.is_file():
            raise InputFileError(
                f"{self.path}: no study store here", hint="give the store that `hybrid study` wrote (--store)"
            )
        try:
            if read_only:
                self.connection = sqlite3.connect(
                    f"{self.path.resolve().as_uri()}?mode=ro", uri=True, timeout=60, isolation_level=None
                )
                self._check_is_a_store(required=True)
            else:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self.connection = sqlite3.connect(self.path, timeout=60, isolation_level=None)
                self._check_is_a_store(required=False)
                self.connection.execute("PRAGMA journal_mode=WAL")
                self.connection.executescript(SCHEMA)
        except (OSError, sqlite3.DatabaseError) as exc:
            raise InputFileError(f"{self.path}: cannot open the study store: {exc}") from None

    def _check_is_a_store(self, required: bool) -> None:
        """Refuse an SQLite file whose tables are not a store's (``required``: an empty file too)."""
        tables = {
            row[0] for row in self.connection.execute("SELECT name FROM sqlite_master WHERE type = 'table'")
        }
        if (tables or required) and not {"meta", "results"} <= tables:
            self.connection.close()
            found = f"its tables: {', '.join(sorted(tables))}" if tables else "it holds no tables"
            raise InputFileError(
                f"{self.path} is not a hybrid study store ({found})",
                hint="give the store that `hybrid study` wrote (--store), or a new file name for a new study",
            )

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

    def add(self, row: RunRow) -> bool:
        """Write one finished run in one transaction, which also drops the run's claim; False if
        its key was already stored."""
        values = [json.dumps(getattr(row, c)) if c in JSON_COLUMNS else getattr(row, c) for c in COLUMNS]
        with self.connection:
            self.connection.execute("BEGIN IMMEDIATE")
            cursor = self.connection.execute(
                f"INSERT OR IGNORE INTO results ({', '.join(COLUMNS)}) VALUES ({', '.join('?' * len(COLUMNS))})",
                values,
            )
            self.connection.execute("DELETE FROM claims WHERE key = ?", (row.key,))
        return cursor.rowcount == 1

    # -- claims: which process trains which run ---------------------------------------------------

    def claim(
        self,
        keys: Iterable[str],
        owner: str,
        lease: float,
        together: bool = False,
        host: str | None = None,
        pid: int | None = None,
        now: float | None = None,
    ) -> list[str]:
        """Claim for ``owner`` the runs ``keys`` that are neither stored nor claimed by another
        owner under a live lease, until ``now + lease``; the keys
        claimed, in their order. ``together``: none of them when another owner holds any (a batch
        that goes on from a checkpoint is one process's or none's); the stored ones drop out
        either way. A claim whose lease expired, or whose process is gone from this host, is taken
        over. One transaction: two processes never claim one run."""
        keys = list(dict.fromkeys(keys))
        now = time.time() if now is None else now
        host = socket.gethostname() if host is None else host
        pid = os.getpid() if pid is None else pid
        with self.connection:
            self.connection.execute("BEGIN IMMEDIATE")
            free, held = [], False
            for key in keys:
                if self.connection.execute("SELECT 1 FROM results WHERE key = ?", (key,)).fetchone():
                    continue
                claim = self.connection.execute(
                    "SELECT owner, host, pid, expires FROM claims WHERE key = ?", (key,)
                ).fetchone()
                if claim is None or claim[0] == owner or not _live(claim[1], claim[2], claim[3], now):
                    free.append(key)
                else:
                    held = True
            if together and held:
                return []
            self.connection.executemany(
                "INSERT OR REPLACE INTO claims VALUES (?, ?, ?, ?, ?, ?)",
                [(key, owner, host, pid, now, now + lease) for key in free],
            )
        return free

    def renew(self, owner: str, lease: float, now: float | None = None) -> int:
        """Extend every claim of ``owner`` to ``now + lease``; the claims renewed."""
        now = time.time() if now is None else now
        with self.connection:
            self.connection.execute("BEGIN IMMEDIATE")
            cursor = self.connection.execute(
                "UPDATE claims SET expires = ? WHERE owner = ?", (now + lease, owner)
            )
        return cursor.rowcount

    def release(self, owner: str, keys: Iterable[str] | None = None) -> int:
        """Drop the claims of ``owner`` (on ``keys`` only, when given); the claims dropped."""
        with self.connection:
            self.connection.execute("BEGIN IMMEDIATE")
            if keys is None:
                cursor = self.connection.execute("DELETE FROM claims WHERE owner = ?", (owner,))
            else:
                cursor = self.connection.executemany(
                    "DELETE FROM claims WHERE owner = ? AND key = ?", [(owner, key) for key in keys]
                )
        return cursor.rowcount

    def claims(self, now: float | None = None) -> dict[str, dict]:
        """The live claims (lease not expired, process not gone from this host): key -> owner,
        host, pid, claimed, expires."""
        now = time.time() if now is None else now
        query = "SELECT key, owner, host, pid, claimed, expires FROM claims WHERE expires >= ?"
        return {
            key: {"owner": owner, "host": host, "pid": pid, "claimed": claimed, "expires": expires}
            for key, owner, host, pid, claimed, expires in self.connection.execute(query, (now,))
            if _live(host, pid, expires, now)
        }

    def held_by_others(self, owner: str, keys: Iterable[str] | None = None) -> set[str]:
        """The keys (of ``keys``, when given) that another owner holds under a live lease."""
        held = {key for key, claim in self.claims().items() if claim["owner"] != owner}
        return held if keys is None else held & set(keys)

    def count(self) -> int:
        return self.connection.execute("SELECT COUNT(*) FROM results").fetchone()[0]

    def rows(self, curves: bool = True) -> list[dict]:
        """Every stored result as its columns (:meth:`RunRow.to_dict`), JSON columns decoded
        (``curves=False`` leaves the curves out)."""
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


DEFAULT_LEASE = 60.0  # seconds; `hybrid study --lease`


def _live(host: str, pid: int, expires: float, now: float) -> bool:
    """Whether a claim still holds: its lease has not expired and, on this host, its process is
    there (a process killed here frees its runs at once; one elsewhere, when its lease ends; a
    process frozen here, with SIGSTOP, when its lease ends too). A pid reused by another process
    keeps the claim until its lease ends: never less than the lease says."""
    if expires < now:
        return False
    if host != socket.gethostname():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    try:  # a zombie (killed, not yet reaped by its parent) is gone too
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except (OSError, IndexError):  # not Linux
        return True
    return state not in ("Z", "X")


@dataclass(frozen=True)
class Claimant:
    """One study process as the owner of claims in the store at ``path``: picklable, so that the
    pool workers it starts claim their runs under its name (they die with it). ``owner`` is unique
    to one call of one process; ``host`` and ``pid`` say which."""

    path: str
    owner: str
    host: str
    pid: int
    lease: float = DEFAULT_LEASE

    @classmethod
    def here(cls, store: Store, lease: float = DEFAULT_LEASE) -> Claimant:
        """This process, for ``store``."""
        if not lease > 0:
            raise UsageError(f"--lease must be more than 0 seconds, got {lease:g}")
        host, pid = socket.gethostname(), os.getpid()
        return cls(str(store.path), f"{host}:{pid}:{uuid.uuid4().hex[:8]}", host, pid, lease)

    def claim(self, keys: Iterable[str], together: bool = False) -> list[str]:
        """:meth:`Store.claim` for this process, from any process (the store opened for it)."""
        store = Store(self.path)
        try:
            return store.claim(keys, self.owner, self.lease, together, host=self.host, pid=self.pid)
        finally:
            store.close()

    def unstored(self, keys: Iterable[str]) -> set[str]:
        """The keys that the store does not hold yet."""
        store = Store(self.path)
        try:
            return set(keys) - store.done_keys()
        finally:
            store.close()


class Heartbeat:
    """A thread that renews a :class:`Claimant`'s claims every third of its lease until
    :meth:`stop`, which also releases every claim left (the process stops training)."""

    def __init__(self, claimant: Claimant):
        self.claimant = claimant
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, name="hybrid-claims-heartbeat", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _beat(self) -> None:
        store = Store(self.claimant.path)  # a connection of this thread's own
        try:
            while not self._stop.wait(self.claimant.lease / 3):
                with contextlib.suppress(sqlite3.Error):  # locked for a minute: at the next beat
                    store.renew(self.claimant.owner, self.claimant.lease)
        finally:
            store.close()

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        store = Store(self.claimant.path)
        try:
            store.release(self.claimant.owner)
        finally:
            store.close()


def default_store(spec: StudySpec) -> Path:
    """Where a study's store goes unless --store says otherwise: studies/<name>.sqlite."""
    return Path("studies") / f"{spec.name}.sqlite"


# -- moving results between machines ------------------------------------------------------------
# An export is gzip-compressed JSON Lines: a header line (the format, its version, the study's
# specification, the number of runs), then one stored run per line, sorted by key, its JSON
# columns as objects. The same store always gives the same bytes (gzip's timestamp is zero), so an
# export can be committed next to the figures it makes and merged into a store on another machine.
# A list of floats that are all float32 values (the network's Q estimates) is written as
# {"f32": [...]} in float32's shortest digits, and a non-decreasing list of integers (the curves'
# iterations) as {"steps": [first, differences...]}; readers restore both: the same values, in a
# fraction of the bytes. ``lean`` leaves out what the report does not read, the network's values
# along the reference plan after each test episode but the last.

EXPORT_FORMAT = "hybrid-study-store"
EXPORT_VERSION = 1


def _open_text(path: Path, mode: str, compressed: bool):
    import gzip
    import io

    if compressed:
        raw = open(path, mode + "b")  # noqa: SIM115 - closed with the wrapper
        if mode == "w":
            return io.TextIOWrapper(
                gzip.GzipFile(filename="", mode="wb", fileobj=raw, mtime=0), encoding="utf-8"
            )
        return io.TextIOWrapper(gzip.GzipFile(fileobj=raw, mode="rb"), encoding="utf-8")
    return open(path, mode, encoding="utf-8")


def _compact(value):
    if isinstance(value, list):
        if value and all(type(v) is float for v in value):
            narrow = np.asarray(value, dtype=np.float32)
            if np.array_equal(narrow.astype(np.float64), np.asarray(value), equal_nan=True):
                return {"f32": [float(str(v)) for v in narrow]}
        if len(value) > 1 and all(type(v) is int for v in value) and all(a <= b for a, b in pairwise(value)):
            return {"steps": [value[0], *(b - a for a, b in pairwise(value))]}
        return [_compact(v) for v in value]
    if isinstance(value, dict):
        return {k: _compact(v) for k, v in value.items()}
    return value


def _widen(value):
    if isinstance(value, dict):
        if len(value) == 1 and "f32" in value:
            return np.asarray(value["f32"], dtype=np.float32).astype(np.float64).tolist()
        if len(value) == 1 and "steps" in value:
            return list(accumulate(value["steps"]))
        return {k: _widen(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_widen(v) for v in value]
    return value


def _lean(row: dict) -> dict:
    test = row["curves"]["test"]
    kept = {k: test[k][-1:] for k in LEAN_CURVES if k in test}
    return {**row, "curves": {**row["curves"], "test": {**test, **kept}}}


LEAN_CURVES = ("values_global", "values_local")  # --lean keeps their last entry only


def export_store(
    store: Store, path: str | Path, skip: frozenset[str] | set[str] = frozenset(), lean: bool = False
) -> int:
    """Write the runs of ``store`` (less the keys in ``skip``) to ``path`` (``.jsonl.gz``, or plain
    ``.jsonl``); the runs written. ``lean``: the values along the reference plan of each run's last
    test episode only (all the report reads of them), not of every test episode.

    The file is written beside its place and moved there whole, so an export cut short never
    replaces a good one."""
    spec = store.spec()
    if spec is None:
        raise InputFileError(
            f"{store.path}: this store holds no study yet", hint="run `hybrid study` into it first"
        )
    path = Path(path)
    rows = sorted((r for r in store.rows() if r["key"] not in skip), key=lambda r: r["key"])
    partial = path.with_name(path.name + ".partial")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with _open_text(partial, "w", path.suffix == ".gz") as out:
            header = {
                "format": EXPORT_FORMAT,
                "version": EXPORT_VERSION,
                "spec": spec.to_dict(),
                "runs": len(rows),
                "lean": lean,
                "factor_order": list(
                    spec.factors
                ),  # the keys are written sorted; the report keeps this order
            }
            out.write(json.dumps(header, sort_keys=True) + "\n")
            for row in rows:
                out.write(json.dumps(_compact(_lean(row) if lean else row), sort_keys=True) + "\n")
        partial.replace(path)
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise InputFileError(f"{path}: cannot write the export: {exc}") from None
    return len(rows)


def is_parts_folder(path: str | Path) -> bool:
    """An export given as a folder of parts (a folder, or a name without .jsonl / .gz)."""
    path = Path(path)
    return path.is_dir() or (not path.exists() and path.suffix not in (".jsonl", ".gz", ".sqlite", ".db"))


def export_parts(store: Store, folder: str | Path, lean: bool = False) -> tuple[Path | None, int, int]:
    """Add the runs of ``store`` that no part in ``folder`` holds as one new part,
    ``part-NNNN.jsonl.gz`` (none when every run is there already): a study exported as it grows,
    each part written once (what a version-control history keeps best).
    (the new part or None, runs written, runs the folder held already)."""
    folder = Path(folder)
    spec = store.spec()
    held: set[str] = set()
    parts = _parts_of(folder) if folder.is_dir() else []
    if parts:
        held_spec, rows = read_export(folder)
        if spec is not None and held_spec != spec:
            raise UsageError(
                f"{folder} holds runs of the study {held_spec.name!r}, and {store.path} another study's",
                hint="export into a folder of its own",
            )
        held = {r["key"] for r in rows}
    if spec is not None and not (store.done_keys() - held):
        return None, 0, len(held)
    number = 1 + max((int(p.stem.split("-")[1].split(".")[0]) for p in parts), default=0)
    path = folder / f"part-{number:04d}.jsonl.gz"
    return path, export_store(store, path, skip=held, lean=lean), len(held)


def _parts_of(folder: Path) -> list[Path]:
    import re

    return sorted(p for p in folder.iterdir() if re.fullmatch(r"part-\d{4,}\.jsonl(\.gz)?", p.name))


def read_export(path: str | Path) -> tuple[StudySpec, list[dict]]:
    """The study and the runs of an export file, or of every part of a folder of parts, every
    line checked (the file and line of the first bad one in the error)."""
    path = Path(path)
    if path.is_dir():
        parts = _parts_of(path)
        if not parts:
            raise InputFileError(f"{path}: no export parts (part-NNNN.jsonl.gz) here")
        spec, rows, ordered = _read_export_file(parts[0])
        for part in parts[1:]:
            other, more, other_ordered = _read_export_file(part)
            if other != spec:  # equal factors in any order
                raise InputFileError(
                    f"{part}: a part of another study ({other.name!r}) than {parts[0].name} ({spec.name!r})",
                    hint="keep each study's parts in a folder of their own",
                )
            if other_ordered and not ordered:  # the first parts' headers did not keep the order
                spec, ordered = other, True
            rows.extend(more)
        return spec, rows
    spec, rows, _ = _read_export_file(path)
    return spec, rows


def _read_export_file(path: Path) -> tuple[StudySpec, list[dict], bool]:
    """(the study, its runs, whether the header gave the factors' order)."""
    from hybrid.errors import Location
    from hybrid.study.spec import run_key

    if not path.is_file():
        raise InputFileError(f"{path}: no such export", hint="give a file that `hybrid export` wrote")

    def fail(message: str, line: int, hint: str | None = None):
        raise InputFileError(message, location=Location(str(path), line), hint=hint)

    rows: list[dict] = []
    spec = None
    expected = None
    ordered: list[Path] = []
    try:
        with _open_text(path, "r", path.suffix == ".gz") as lines:
            for number, text in enumerate(lines, start=1):
                if not text.strip():
                    continue
                try:
                    data = _widen(json.loads(text))
                except json.JSONDecodeError as exc:
                    fail(f"not JSON ({exc.msg})", number, "the file is damaged: export it again")
                if spec is None:
                    if not isinstance(data, dict) or data.get("format") != EXPORT_FORMAT:
                        fail(
                            "not an export of a hybrid study store",
                            number,
                            "give a file that `hybrid export` wrote",
                        )
                    if data.get("version") != EXPORT_VERSION:
                        fail(
                            f"export format version {data.get('version')!r}; this hybrid reads version {EXPORT_VERSION}",
                            number,
                            "export it again with this version of hybrid",
                        )
                    try:
                        spec = StudySpec.from_dict(data["spec"])
                        order = data.get("factor_order")  # absent in the first exports
                        if order is not None:
                            if sorted(order) != sorted(spec.factors):
                                raise ValueError(
                                    f"factor_order {order} is not the factors' {list(spec.factors)}"
                                )
                            spec = replace(spec, factors={name: spec.factors[name] for name in order})
                            ordered.append(path)
                    except (KeyError, TypeError, ValueError) as exc:
                        fail(f"the header's study specification is not one: {exc}", number)
                    expected = {run.key for run in spec.runs()}
                    continue
                if not isinstance(data, dict):
                    fail("a run must be a JSON object", number)
                missing = [c for c in COLUMNS if c not in data and c != "worker"]
                if missing:
                    fail(
                        f"the run lacks {', '.join(missing)}", number, "the file is damaged: export it again"
                    )
                if data["key"] not in expected:
                    fail(f"run {data['key']} is not a run of the study {spec.name!r}", number)
                if run_key(data["task"], data["config"]) != data["key"]:
                    fail(
                        f"run {data['key']}: its key does not match its task and configuration",
                        number,
                        "the run was edited after it was stored: export the store again",
                    )
                rows.append(data)
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise InputFileError(
            f"{path}: cannot read the export: {exc}", hint="the file is damaged: export it again"
        ) from None
    if spec is None:
        raise InputFileError(f"{path}: the export is empty", hint="give a file that `hybrid export` wrote")
    return spec, rows, bool(ordered)


def merge_into(store: Store, source: str | Path) -> tuple[int, int]:
    """Add the runs of ``source`` (an export, or another store) that ``store`` lacks.

    Every run of the source is read and checked before any is written, so a bad source adds
    nothing; a run whose key ``store`` holds already is kept as it is. (added, already there)."""
    source = Path(source)
    if source.suffix in (".sqlite", ".db"):
        other = Store(source, must_exist=True)
        spec, rows = other.spec(), other.rows()
        other.close()
        if spec is None:
            raise InputFileError(f"{source}: this store holds no study yet")
    else:
        spec, rows = read_export(source)
    try:
        store.bind(spec)
    except UsageError as error:
        raise UsageError(
            f"{source} holds runs of the study {spec.name!r}, and {store.path} another study's",
            hint="merge into a store of the same study (or a new one)",
        ) from error
    added = sum(store.add(RunRow.from_dict(row)) for row in rows)
    return added, len(rows) - added
