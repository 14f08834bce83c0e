"""Claims: several `hybrid study` processes on one store divide the study without training a run
twice. The store's claim, renew, expiry and release (real SQLite); real `hybrid study` processes
started together, killed with SIGKILL, frozen with SIGSTOP, and a run held by a process elsewhere
left to it by every executor."""

from __future__ import annotations

import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from hybrid.study.spec import load_study
from hybrid.study.store import COLUMNS, JSON_COLUMNS, Claimant, Heartbeat, RunRow, Store
from hybrid.testing.studies import write_tiny_study
from tests.conftest import wait_for

ROOT = Path(__file__).resolve().parent.parent


def tiny_file(folder: Path, cap: int = 300, trials: int = 2) -> Path:
    """The tiny study of tests/test_study.py: 4 configurations x ``trials`` seeds."""
    return write_tiny_study(folder, cap, trials)


def _row(key: str) -> RunRow:
    """A result row for ``key`` with every column (what the store needs to hold a run)."""
    row = {c: ({} if c in JSON_COLUMNS else 0) for c in COLUMNS}
    row.update(key=key, task="kitchen/boil-water-paper", label="x", stopped="cap", finished=time.time())
    return RunRow(**row)


def _study(study: Path, store: Path, *options: str) -> list[str]:
    return [sys.executable, "-m", "hybrid.cli", "study", str(study), "--store", str(store), *options]


def _interruptible() -> None:
    # as a terminal's Ctrl-C finds it: a shell's background job (as CI may be) starts with SIGINT
    # ignored, its children inherit that, and Python then installs no KeyboardInterrupt handler
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(command: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        command,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=_interruptible,
    )


def _finish(process: subprocess.Popen, timeout: float = 600) -> tuple[dict, str]:
    """The process's --json outcome and its stderr, once it exits 0."""
    out, err = process.communicate(timeout=timeout)
    assert process.returncode == 0, err
    assert "Traceback" not in err
    return json.loads(out), err


def _claims(store: Path) -> list[tuple]:
    """(key, owner, host, pid, expires) of every claim row, expired or not."""
    if not store.exists():
        return []
    try:
        with sqlite3.connect(store, timeout=30) as connection:
            return connection.execute("SELECT key, owner, host, pid, expires FROM claims").fetchall()
    except sqlite3.OperationalError:  # no table yet
        return []


def _trained_once(outcomes: list[dict], store: Path, runs: int) -> None:
    """Every run stored, none trained twice: the rows the processes received (stored, or found
    stored already: duplicates) add up to the study's runs, and each of them is in the store."""
    assert sum(o["ran"] + o["duplicates"] for o in outcomes) == runs
    assert all(o["duplicates"] == 0 for o in outcomes)
    rows = Store(store).rows(curves=False)
    assert len(rows) == len({r["key"] for r in rows}) == runs
    assert not _claims(store)  # every claim went with its row or its process


# -- the store ----------------------------------------------------------------------------------


def test_a_claim_is_one_owners_until_it_is_stored_released_or_expires(tmp_path):
    store = Store(tmp_path / "s.sqlite")
    here, me = socket.gethostname(), os.getpid()
    now = time.time()  # leases of 10 s: none ends during the test but where ``at`` says so

    def claim(keys, owner, together=False, at=now, lease=10.0):
        return store.claim(keys, owner, lease, together, host=here, pid=me, now=at)

    assert claim(["a", "b"], "A") == ["a", "b"]
    assert claim(["a", "b", "c"], "B") == ["c"]  # a and b are A's
    assert claim(["a", "c"], "B", together=True) == []  # a batch is one owner's or none's
    assert claim(["c", "d"], "B", together=True) == ["c", "d"]
    assert claim(["a"], "A") == ["a"]  # an owner claims its own again (a worker that replaced one)
    assert store.held_by_others("B") == {"a", "b"} and store.held_by_others("A") == {"c", "d"}
    # renew: A's leases move on; B's do not
    assert store.renew("A", 10.0, now=now + 8) == 2
    assert claim(["a", "d"], "C", at=now + 12) == ["d"]  # d expired at now + 10; a lives to now + 18
    assert claim(["a"], "C", at=now + 19) == ["a"]  # expired: taken over
    # a stored run is nobody's: its claim goes with the row, and it cannot be claimed again
    store.add(_row("b"))
    assert "b" not in store.claims(now=now) and claim(["b"], "C") == []
    # release: what is left of an owner's claims goes; others may claim them at once
    assert store.release("B") == 1  # c (d was taken by C)
    assert claim(["c"], "C") == ["c"]
    assert store.release("C", ["a"]) == 1 and set(store.claims(now=now)) == {"c", "d"}


def test_a_claim_of_a_process_gone_from_this_host_is_free_at_once_one_elsewhere_at_its_lease(tmp_path):
    store = Store(tmp_path / "s.sqlite")
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    store.claim(["dead"], "A", 60.0, host=socket.gethostname(), pid=gone.pid)
    store.claim(["away"], "A", 1.0, host="another-machine", pid=gone.pid)
    store.claim(["alive"], "A", 60.0)  # this process: alive
    assert set(store.claims()) == {"away", "alive"}
    assert store.claim(["dead", "away", "alive"], "B", 60.0) == ["dead"]
    time.sleep(1.1)
    assert store.claim(["away", "alive"], "B", 60.0) == ["away"]
    assert store.held_by_others("B") == {"alive"}


def test_the_heartbeat_renews_a_short_lease_and_releases_every_claim_when_it_stops(tmp_path):
    store = Store(tmp_path / "s.sqlite")
    claimant = Claimant.here(store, lease=0.6)
    assert claimant.claim(["a", "b"]) == ["a", "b"]
    heartbeat = Heartbeat(claimant)
    heartbeat.start()
    try:
        time.sleep(2.0)  # more than three leases: without the renewals they would have expired
        assert store.held_by_others("other") == {"a", "b"}
    finally:
        heartbeat.stop()
    assert not store.claims() and not _claims(store.path)
    with pytest.raises(Exception, match="--lease must be more than 0 seconds"):
        Claimant.here(store, lease=0)


# -- processes ----------------------------------------------------------------------------------


@pytest.mark.slow
def test_two_processes_started_together_divide_a_study_and_say_what_the_store_holds(tmp_path):
    """The issue's case: two `hybrid study` processes on one store. Together they train each of
    the 8 runs once, and each one's last status line counts what the store holds."""
    study, store = tiny_file(tmp_path), tmp_path / "shared.sqlite"
    command = _study(study, store, "--workers", "1", "--json")
    processes = [_start(command) for _ in range(2)]
    finished = [_finish(p) for p in processes]
    outcomes = [outcome for outcome, _ in finished]
    _trained_once(outcomes, store, 8)
    for outcome, err in finished:
        assert outcome["stored"] + outcome["others_training"] == 8  # each run stored, or another's
        last = err.strip().splitlines()[-1]
        assert last.startswith(f"tiny: {outcome['stored']}/8 runs stored, {outcome['ran']} this call in ")
    assert any(o["complete"] and o["stored"] == 8 for o in outcomes)


def test_a_study_process_killed_mid_run_leaves_its_run_to_the_next(tmp_path):
    """SIGKILL while the process trains: its claim is still in the store, but its process is gone
    from this host, so the next process trains that run at once (on another host, after the
    lease); nothing is trained twice and no claim is left."""
    study, store = tiny_file(tmp_path), tmp_path / "killed.sqlite"
    first = _start(_study(study, store, "--workers", "1", "--lease", "600"))
    try:
        wait_for(lambda: len(_claims(store)) >= 1, 240, "the first process's claim")
    finally:
        os.kill(first.pid, signal.SIGKILL)
        first.communicate()
    claims = _claims(store)
    assert claims and all(pid == first.pid and expires > time.time() for _, _, _, pid, expires in claims)
    stored_before = len(Store(store).rows(curves=False))
    outcome, _ = _finish(_start(_study(study, store, "--workers", "1", "--json")))
    assert outcome["complete"] and outcome["claimed_elsewhere"] == 0 and outcome["duplicates"] == 0
    assert outcome["ran"] == 8 - stored_before
    assert {key for key, *_ in claims} <= {r["key"] for r in Store(store).rows(curves=False)}
    assert not _claims(store)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["sigterm", "ctrl-c"])
def test_an_interrupted_study_releases_its_claims(tmp_path, signum):
    """SIGTERM (or Ctrl-C) while a run trains, under a lease of 10 minutes: the process exits 130
    and its claims are gone from the store at once, for the next process to take."""
    study, store = tiny_file(tmp_path, cap=3000), tmp_path / "stopped.sqlite"
    process = _start(_study(study, store, "--workers", "1", "--lease", "600"))
    try:
        wait_for(lambda: len(_claims(store)) >= 1, 240, "a claim")
        process.send_signal(signum)
        _, err = process.communicate(timeout=120)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == 130, err
    assert "hybrid: interrupted;" in err and "Traceback" not in err
    assert not _claims(store)


@pytest.mark.slow
def test_a_frozen_process_loses_its_claim_when_its_lease_ends(tmp_path):
    """SIGSTOP to a study process and its worker: alive, but its heartbeat no longer renews. While
    its lease (--lease 8) lasts, another process leaves its run alone and says another process
    trains it; once the lease has ended, another process takes the run and finishes the study."""
    study, store = tiny_file(tmp_path, cap=2000), tmp_path / "frozen.sqlite"
    frozen = _start(_study(study, store, "--workers", "1", "--lease", "8"))
    try:
        wait_for(lambda: len(_claims(store)) >= 1, 240, "the first process's claim")
        os.killpg(frozen.pid, signal.SIGSTOP)
        (key, _, _, _, expires), *others = _claims(store)
        assert not others
        now = time.time()
        assert expires > now
        looking, _ = _finish(_start(_study(study, store, "--limit", "0", "--json")))
        if time.time() < expires:  # (the machine may be slow enough for the lease to end first)
            assert looking["others_training"] == 1 and looking["ran"] == 0
        wait_for(lambda: time.time() > expires, 30, "the end of the lease")
        outcome, _ = _finish(_start(_study(study, store, "--workers", "1", "--json")))
        assert outcome["complete"] and outcome["ran"] + looking["ran"] == 8 and outcome["duplicates"] == 0
        assert key in {r["key"] for r in Store(store).rows(curves=False)}
    finally:
        os.killpg(frozen.pid, signal.SIGKILL)
        frozen.communicate()


@pytest.mark.slow
def test_three_processes_on_one_store_train_each_of_24_runs_once(tmp_path):
    study, store = tiny_file(tmp_path, trials=6), tmp_path / "three.sqlite"
    assert len(load_study(study).runs()) == 24
    command = _study(study, store, "--workers", "1", "--json")
    processes = [_start(command) for _ in range(3)]
    outcomes = [_finish(p)[0] for p in processes]
    _trained_once(outcomes, store, 24)
    assert Counter(o["complete"] for o in outcomes)[True] >= 1
    assert sum(o["ran"] > 0 for o in outcomes) >= 2  # the study was divided, not one process's


EXECUTORS = [
    pytest.param(["--executor", "local", "--workers", "2"], id="local", marks=pytest.mark.slow),
    pytest.param(["--executor", "batched", "--workers", "1", "--batch", "4"], id="batched"),
    pytest.param(["--executor", "ray", "--workers", "2"], id="ray", marks=pytest.mark.slow),
    pytest.param(
        ["--executor", "ray", "--workers", "1", "--batch", "4"], id="ray-batch", marks=pytest.mark.slow
    ),
]


def _executor(name: str):
    from hybrid.study.executors import BatchedExecutor, InlineExecutor, LocalExecutor, RayExecutor

    if name.startswith("ray"):
        pytest.importorskip("ray")
        return RayExecutor(2, batch=4 if name == "ray-batch" else 1)
    return {
        "inline": lambda: InlineExecutor(),
        "local": lambda: LocalExecutor(2),
        "batched": lambda: BatchedExecutor(1, batch=4),
    }[name]()


@pytest.mark.parametrize(
    "name",
    ["inline", "batched", *(pytest.param(n, marks=pytest.mark.slow) for n in ("local", "ray", "ray-batch"))],
)
def test_an_executor_claims_each_run_where_it_starts_it(tmp_path, name):
    """An executor handed all 8 runs, one of them claimed by a process on another machine after
    the list was made: it trains the other 7 (the batched executor, that run's batch of 4 as a
    batch of 3) and gives a ClaimedElsewhere for the eighth."""
    from hybrid.study.executors import ClaimedElsewhere

    spec = load_study(tiny_file(tmp_path))
    store = Store(tmp_path / "s.sqlite")
    store.bind(spec)
    runs = spec.runs()
    held = runs[2].key
    store.claim([held], "elsewhere:1:x", 3600.0, host="another-machine", pid=1)
    executor = _executor(name)
    executor.claims = Claimant.here(store)
    try:
        items = [item for item in executor.run(runs) if isinstance(item, (RunRow, ClaimedElsewhere))]
    finally:
        executor.close()
    assert [item["key"] for item in items if isinstance(item, ClaimedElsewhere)] == [held]
    rows = [item for item in items if not isinstance(item, ClaimedElsewhere)]
    assert sorted(row["key"] for row in rows) == sorted(run.key for run in runs if run.key != held)
    assert set(store.claims()) == {run.key for run in runs}  # this process's 7 (not stored here) and the 8th


@pytest.mark.parametrize("options", EXECUTORS)
def test_hybrid_study_leaves_a_run_that_another_process_holds_to_it(tmp_path, options):
    """A claim of a process on another machine, under a long lease, in a real store: `hybrid
    study` trains the other 7 runs with every executor, and says that another process trains the
    eighth; its own claims go with their rows."""
    if "ray" in options:
        pytest.importorskip("ray")
    study, store_path = tiny_file(tmp_path), tmp_path / "held.sqlite"
    spec = load_study(study)
    store = Store(store_path)
    store.bind(spec)
    held = spec.runs()[1].key
    assert store.claim([held], "elsewhere:1:x", 3600.0, host="another-machine", pid=1) == [held]
    outcome, err = _finish(_start(_study(study, store_path, *options, "--json")))
    assert outcome["ran"] == 7 and outcome["duplicates"] == 0 and not outcome["complete"]
    assert outcome["stored"] == 7 and outcome["others_training"] == 1
    assert "1 being trained by other processes" in err.splitlines()[0]
    assert held not in {r["key"] for r in store.rows(curves=False)}
    assert [key for key, *_ in _claims(store_path)] == [held]  # its own claims went with their rows
