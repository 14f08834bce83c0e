"""The study runner: specs and study files, the SQLite store, resuming after SIGKILL, executors
(the process pool; Ray in the slow tests, with a worker killed mid-run), and the report."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hybrid.cli import main
from hybrid.errors import UsageError
from hybrid.study.executors import BatchedExecutor, InlineExecutor, LocalExecutor, make_executor
from hybrid.study.runner import run_study
from hybrid.study.spec import PAPER_FACTORS, StudyFileError, StudySpec, load_study, paper_study
from hybrid.study.store import RunRow, Store
from hybrid.testing.studies import tiny_study_text, write_tiny_study
from tests.conftest import wait_for

ROOT = Path(__file__).resolve().parent.parent


def tiny_file(tmp_path: Path, cap: int = 300, trials: int = 2) -> Path:
    return write_tiny_study(tmp_path, cap, trials)


# -- specs ------------------------------------------------------------------------------------


def test_the_paper_study_is_64_configurations_x_10_trials_x_2_tasks():
    spec = paper_study()
    runs = spec.runs()
    assert len(spec.configurations()) == 64 == 2 * 2 * 2 * 4 * 2
    assert len(runs) == 1280
    assert len({r.key for r in runs}) == 1280
    assert {r.seed for r in runs} == set(range(10))
    assert {r.task for r in runs} == {"kitchen/boil-water-paper", "kitchen/make-ramen-paper"}
    assert all(r.config["iterations"] == 150_000 and r.config["stop"] == "first-optimal" for r in runs)
    assert set(runs[0].factors) == set(PAPER_FACTORS)
    assert [r.key for r in paper_study().runs()] == [r.key for r in runs]  # keys are stable
    quick = paper_study(quick=True)
    assert len(quick.runs()) == 128 and quick.iterations == 3_000 and quick.name == "paper-quick"
    assert paper_study(larger=True).tasks == ("kitchen/boil-water", "kitchen/make-ramen")


def test_a_study_file_is_read_with_its_factors_and_fixed_options(tmp_path):
    spec = load_study(tiny_file(tmp_path))
    assert spec.name == "tiny" and spec.trials == 2 and spec.iterations == 300
    assert spec.factors == {"reward": ("ir", "otr"), "memory": ("uer", "per")}
    runs = spec.runs()
    assert len(runs) == 8
    assert all(r.config["width"] == 16 and r.config["test_every"] == 1 for r in runs)
    assert load_study(tiny_file(tmp_path), quick=True).trials == 1


@pytest.mark.parametrize(
    ("text", "match", "line"),
    [
        ('name = "x"\ntrials = 2\nbogus = 1\n', r"unknown key 'bogus'", 3),
        (
            'trials = 2\niterations = 10\ntasks = ["kitchen/boil-water-paper"]\n[factors]\nrewards = ["ir"]\n',
            r"unknown factor 'rewards'",
            5,
        ),
        (
            'trials = 2\niterations = 10\ntasks = ["kitchen/boil-water-paper"]\n[factors]\nreward = ["ir", "xr"]\n',
            r"factor reward: unknown reward 'xr'",
            5,
        ),
        (
            'trials = 0\niterations = 10\ntasks = ["kitchen/boil-water-paper"]\n[factors]\nreward = ["ir"]\n',
            r"trials must be an integer of at least 1",
            1,
        ),
        (
            'trials = 2\niterations = 10\ntasks = ["kitchen/no-such-problem"]\n[factors]\nreward = ["ir"]\n',
            r"task 'kitchen/no-such-problem'",
            3,
        ),
        (
            'trials = 2\niterations = 10\ntasks = ["kitchen/boil-water-paper"]\n[factors]\nreward = ["ir"]\n'
            "[config]\nseed = 3\n",
            r"unknown training option 'seed'",
            7,
        ),
        ("trials = 2\niterations = = 10\n", r"not valid TOML", 2),
        (
            'iterations = 10\ntasks = ["kitchen/boil-water-paper"]\n[factors]\nreward = ["ir"]\n',
            r"trials is required",
            None,
        ),
    ],
)
def test_a_bad_study_file_names_the_file_line_and_key(tmp_path, text, match, line):
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(StudyFileError, match=match) as caught:
        load_study(path)
    assert caught.value.location.path == str(path)
    assert caught.value.location.line == line
    assert caught.value.exit_code == 2


def test_checkpoints_are_an_option_of_the_batched_executor(tmp_path, capsys):
    study = str(tiny_file(tmp_path))
    assert main(["study", study, "--store", str(tmp_path / "s.sqlite"), "--checkpoint-every", "5"]) == 2
    assert "--checkpoint-every is for --executor batched" in capsys.readouterr().err


def test_the_cli_reports_a_bad_study_file_without_a_traceback(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("trials = 2\nfactors = 3\n", encoding="utf-8")
    assert main(["study", str(path), "--json"]) == 2
    error = json.loads(capsys.readouterr().out)
    assert error["error"] == "study-file" and error["path"] == str(path) and error["line"] == 2


# -- the store --------------------------------------------------------------------------------


# What a run learned: the fields two executions of one run must agree on, bit for bit.
LEARNED = ("curves", "reference", "first_optimal_iteration", "iterations", "episodes", "stopped", "success")


def _assert_learned_the_same(got: dict, want: dict) -> None:
    """``got`` and ``want`` map keys to result rows: the same keys, and per key the same
    learning outcome (not the timing and worker columns, which differ by execution)."""
    assert got.keys() == want.keys()
    for key, row in got.items():
        for field in LEARNED:
            assert row[field] == want[key][field], (row["label"], field)


def _row(key: str, **changes) -> RunRow:
    row = {
        "key": key,
        "task": "kitchen/boil-water-paper",
        "seed": 0,
        "label": "IR",
        "factors": {"reward": "ir"},
        "config": {"estimate": "local", "reward": "ir"},
        "success": 1,
        "optimal": 1,
        "first_success_iteration": 100,
        "first_optimal_iteration": 100,
        "iterations": 100,
        "episodes": 3,
        "seconds": 1.0,
        "training_seconds": 0.5,
        "stopped": "first-optimal",
        "worker": "w",
        "finished": 0.0,
        "reference": {"exact_values": None, "optimal_length": 7},
        "curves": {
            "train": {"iteration": [50, 100], "return": [0.1, 0.5], "length": [50, 50]},
            "test": {
                "iteration": [100],
                "return": [0.6],
                "length": [7],
                "success": [True],
                "optimal": [True],
                "values_global": [],
                "values_local": [],
            },
            "atoms": {"names": ["(p)"], "global": [0.2], "local": [0.1]},
        },
    }
    row.update(changes)
    return RunRow(**row)


def test_the_store_writes_a_result_once_and_refuses_another_study(tmp_path):
    store = Store(tmp_path / "s.sqlite")
    assert store.connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    spec = load_study(tiny_file(tmp_path))
    store.bind(spec)
    store.bind(spec)  # the same study again is fine
    assert store.add(_row("a")) is True
    assert store.add(_row("a", seed=5)) is False  # the key is stored: not written twice
    assert store.count() == 1 and store.rows()[0]["seed"] == 0
    assert store.rows()[0]["curves"]["train"]["return"] == [0.1, 0.5]
    with pytest.raises(UsageError, match="holds the study 'tiny' with other settings"):
        store.bind(paper_study(quick=True))
    with pytest.raises(Exception, match="no study store here"):
        Store(tmp_path / "missing.sqlite", must_exist=True)


def test_make_executor_checks_its_options():
    assert isinstance(make_executor("local", 2), LocalExecutor)
    with pytest.raises(UsageError, match="--address is for --executor ray"):
        make_executor("local", 2, "127.0.0.1:6379")
    with pytest.raises(UsageError, match="unknown executor"):
        make_executor("slurm")
    with pytest.raises(UsageError, match="--batch is for --executor batched or ray"):
        make_executor("local", 2, batch=8)
    with pytest.raises(UsageError, match="--device is for --executor batched or ray"):
        make_executor("inline", device="cuda")
    with pytest.raises(UsageError, match="checkpoints of batches are for --executor batched"):
        make_executor("local", 2, checkpoints="inflight")
    with pytest.raises(UsageError, match="--checkpoint-every must be more than 0 seconds"):
        make_executor("batched", 2, checkpoints="inflight", checkpoint_every=0)
    assert make_executor("batched", 2).batch == 40  # the defaults: 40 a group; a run per Ray task
    pytest.importorskip("ray")
    assert make_executor("ray", 2).batch == 1
    assert make_executor("ray", 2, batch=16, device="cuda").batch == 16


# -- running ----------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tiny_store(tmp_path_factory):
    """The tiny study run in this process (8 runs of 300 iterations)."""
    folder = tmp_path_factory.mktemp("study")
    spec = load_study(tiny_file(folder))
    store = Store(folder / "tiny.sqlite")
    outcome = run_study(spec, store, InlineExecutor())
    return spec, store, outcome


def test_a_study_off_a_terminal_writes_status_lines(tiny_store, tmp_path):
    """status (what `hybrid study` gives a log in place of the bar): a line per result with
    status_every=0, or one at the end, with runs stored, the rate and the ETA."""
    spec, _, _ = tiny_store
    lines: list[str] = []
    outcome = run_study(
        spec, Store(tmp_path / "s.sqlite"), InlineExecutor(), limit=2, status=lines.append, status_every=0
    )
    assert outcome.ran == 2 and len(lines) == 3  # the last result's line says what the end would
    assert lines[0] == "tiny: 0/8 runs stored; training 2 now (executor inline)"
    assert lines[1].startswith("tiny: 1/8 runs stored, 1 this call in ") and ", ETA " in lines[1]
    assert lines[-1].startswith("tiny: 2/8 runs stored, 2 this call in ") and "ETA" not in lines[-1]
    assert "600 agent-iterations (" in lines[-1]
    quiet: list[str] = []  # at most one a minute: the start's line and the end's
    run_study(spec, Store(tmp_path / "q.sqlite"), InlineExecutor(), limit=2, status=quiet.append)
    assert len(quiet) == 2 and quiet[1].startswith("tiny: 2/8 runs stored")


def test_the_status_counts_what_this_call_trained_when_the_executor_reports_it(tiny_store, tmp_path):
    """Runs resumed from a checkpoint: the executor reports the 100 iterations each trained in this
    call, and their rows hold 300; the status line counts this call's work, not the rows'."""
    spec, store, _ = tiny_store
    stored = {r["key"]: r for r in store.rows()}

    class Resuming:
        name, task_major = "resuming", False

        def run(self, runs):
            for run in runs:
                yield 100
                yield RunRow.from_dict(stored[run.key])

        def close(self) -> None: ...

    lines: list[str] = []
    run_study(spec, Store(tmp_path / "r.sqlite"), Resuming(), limit=3, status=lines.append, status_every=0)
    assert lines[-1].startswith("tiny: 3/8 runs stored") and " 300 agent-iterations (" in lines[-1]


def test_the_eta_counts_as_done_what_resumed_runs_did_before_this_call(tiny_store, tmp_path):
    """A batch that goes on from an earlier call's checkpoint: the executor first says how far its
    runs had come (Resumed); the ETA counts that as done, and the rate (this call's work) does not."""
    import time

    from hybrid.study.job import Resumed

    spec, store, _ = tiny_store
    stored = {r["key"]: r for r in store.rows()}

    class Resuming:
        name, task_major = "resuming", False

        def __init__(self, before: int) -> None:
            self.before = before

        def run(self, runs):
            if self.before:
                yield Resumed(self.before)
            time.sleep(0.2)
            yield 30  # the three runs' last 10 iterations each, in this call
            for run in runs:
                yield RunRow.from_dict(stored[run.key])

        def close(self) -> None: ...

    def eta(before: int) -> str:
        lines: list[str] = []
        outcome = run_study(
            spec,
            Store(tmp_path / f"{before}.sqlite"),
            Resuming(before),
            limit=3,
            status=lines.append,
            status_every=0,
        )
        assert outcome.iterations == 30  # --json counts this call's work, not the rows' 900
        line = next(line for line in lines if " 30 agent-iterations (" in line)
        return line.rpartition(", ETA ")[2]

    assert eta(3 * 290) == "0 s"  # 3 runs of 300 iterations: 290 each before, 10 now
    assert eta(0) != "0 s"  # without it, 870 iterations left at 30 in 0.2 s


def test_a_study_stores_one_row_per_run_with_its_curves(tiny_store):
    spec, store, outcome = tiny_store
    assert outcome.ran == 8 and outcome.complete and outcome.iterations == 8 * 300
    rows = store.rows()
    assert sorted(r["key"] for r in rows) == sorted(r.key for r in spec.runs())
    row = rows[0]
    test = row["curves"]["test"]
    assert len(row["curves"]["train"]["return"]) == row["episodes"]
    assert len(test["return"]) == len(test["success"]) == len(test["values_local"]) == row["episodes"]
    assert len(test["values_local"][0]) == row["reference"]["optimal_length"] == 7
    assert len(row["reference"]["exact_values"]) == 7
    assert len(row["curves"]["atoms"]["names"]) == len(row["curves"]["atoms"]["global"]) == 10


def test_running_a_finished_study_again_runs_nothing(tiny_store):
    spec, store, _ = tiny_store
    before = {r["key"]: r["finished"] for r in store.rows(curves=False)}
    outcome = run_study(spec, store, InlineExecutor())
    assert outcome.ran == 0 and outcome.already_done == 8 and outcome.complete
    assert {r["key"]: r["finished"] for r in store.rows(curves=False)} == before


def test_the_same_seed_gives_the_same_results_in_a_pool_worker(tiny_store, tmp_path):
    """A run's numbers do not depend on where it ran: two runs again, in a process pool."""
    spec, store, _ = tiny_store
    again = Store(tmp_path / "again.sqlite")
    run_study(spec, again, LocalExecutor(2), limit=2)
    stored = {r["key"]: r for r in store.rows()}
    for row in again.rows():
        assert row["curves"] == stored[row["key"]]["curves"]
        assert row["first_optimal_iteration"] == stored[row["key"]]["first_optimal_iteration"]


def test_the_batched_executor_gives_the_single_agent_rows(tiny_store):
    """One computation for the 8 runs (one task, one network shape): the same curves, outcomes
    and references as the single-agent learner's rows, run by run."""
    from hybrid.study.executors import batches
    from hybrid.study.job import execute_batch

    spec, store, _ = tiny_store
    groups = batches(spec.runs(), 40)
    assert [len(g) for g in groups] == [8]
    _assert_learned_the_same(
        {r["key"]: r for r in execute_batch(groups[0])}, {r["key"]: r for r in store.rows()}
    )


def test_the_batched_executor_streams_each_row_as_its_run_leaves_the_batch(tiny_store, tmp_path):
    """Through the pool and its queue: the same rows as the single-agent learner's; and each row
    is handed on when its run stops, while the others of its group still train."""
    from hybrid.study.executors import BatchedExecutor, batches
    from hybrid.study.job import execute_batch

    spec, store, _ = tiny_store
    streamed = Store(tmp_path / "streamed.sqlite")
    lines: list[str] = []
    outcome = run_study(
        spec, streamed, BatchedExecutor(workers=2, batch=4), status=lines.append, status_every=0
    )
    assert outcome.ran == 8 and outcome.complete
    # the groups' progress comes ahead of their rows: agent-iterations counted before any run is
    # stored, and in the end exactly those of the stored runs (nothing counted twice)
    assert (
        lines[1].startswith("tiny: 0/8 runs stored, 0 this call in ")
        and " 0 agent-iterations" not in lines[1]
        and ", ETA " in lines[1]
    )
    assert (
        lines[-1].startswith("tiny: 8/8 runs stored")
        and f" {outcome.iterations:,} agent-iterations (" in lines[-1]
    )
    stored = {r["key"]: r for r in store.rows()}
    for row in streamed.rows():
        assert row["curves"] == stored[row["key"]]["curves"]

    group = batches(spec.runs(), 40)[0][:2]
    early, late = (
        dataclasses.replace(r, config={**r.config, **c})
        for r, c in zip(
            group, ({"iterations": 100, "stop": "none"}, {"iterations": 600, "stop": "none"}), strict=True
        )
    )
    emitted = []
    rows = execute_batch([late, early], emit=lambda row: emitted.append((row["key"], row["iterations"])))
    assert emitted == [(early.key, 100), (late.key, 600)]  # in the order they left the batch
    assert [r["key"] for r in rows] == [late.key, early.key]  # returned in the runs' order


def test_the_batched_executor_trains_runs_with_demonstrations_in_batches_of_their_own(tmp_path):
    """A study whose runs have demonstrations runs with --executor batched: the engine batches
    such runs only with runs of the same plans (the same seed and number), the others together,
    and every row equals the inline executor's."""
    from hybrid.study.executors import BatchedExecutor, batches

    text = tiny_study_text(cap=200).replace('memory = ["uer", "per"]', "demonstrations = [0, 3]")
    path = tmp_path / "demos.toml"
    path.write_text(text.replace("trials = 2", "trials = 1"), encoding="utf-8")
    spec = load_study(path)
    groups = batches(spec.runs(), 40)  # one seed: the runs with the same plans share a batch
    assert sorted(sorted(r.config["demonstrations"] for r in g) for g in groups) == [[0, 0], [3, 3]]
    inline, batched = Store(tmp_path / "inline.sqlite"), Store(tmp_path / "batched.sqlite")
    run_study(spec, inline, InlineExecutor())
    outcome = run_study(spec, batched, BatchedExecutor(workers=2, batch=40))
    assert outcome.ran == 4 and outcome.complete
    expected = {r["key"]: r for r in inline.rows()}
    for row in batched.rows():
        assert row["curves"] == expected[row["key"]]["curves"], row["label"]


def test_batches_split_by_task_and_network_shape():
    from hybrid.study.executors import batches

    groups = batches(paper_study(quick=True).runs(), 10)
    assert sum(len(g) for g in groups) == 128
    for group in groups:
        assert len({(r.task, r.config["net"]) for r in group}) == 1 and len(group) <= 10
    assert len(batches(paper_study(quick=True).runs(), 1000)) == 8  # 2 tasks x 4 networks


def test_an_executor_of_groups_gets_the_missing_runs_one_task_after_the_other(tmp_path):
    """A resumed study whose first task misses only late trials and whose second misses them all:
    an executor with task_major gets the first task's runs first (so its groups run first); the
    others get them trial by trial."""

    class Recorder:
        name = "recorder"

        def __init__(self, task_major: bool):
            self.task_major, self.given = task_major, []

        def run(self, runs):
            self.given = list(runs)
            return iter(())

        def close(self): ...

    spec = paper_study()
    store = Store(tmp_path / "resumed.sqlite")
    store.bind(spec)
    for run in spec.runs():
        if run.task == spec.tasks[0] and run.seed < 5:
            store.add(_row(run.key, task=run.task, seed=run.seed, label=run.label, factors=run.factors))
    grouped, plain = Recorder(True), Recorder(False)
    for executor in (grouped, plain):
        run_study(spec, store, executor)
    tasks = [spec.tasks.index(r.task) for r in grouped.given]
    assert tasks == sorted(tasks) and len(grouped.given) == 1280 - 5 * 64
    assert plain.given[0].task == spec.tasks[1] and plain.given[0].seed == 0  # trial by trial
    assert [r.seed for r in grouped.given if r.task == spec.tasks[0]][:2] == [5, 5]
    assert BatchedExecutor(2).task_major and not getattr(LocalExecutor(2), "task_major", False)


def test_batches_keep_runs_of_one_update_path_together():
    """The paper's study in batches of 40: each batch has one target source (so one update path),
    and every run is in exactly one batch."""
    from hybrid.study.executors import batches

    runs = paper_study().runs()
    groups = batches(runs, 40)
    assert sorted(r.key for g in groups for r in g) == sorted(r.key for r in runs)
    for group in groups:
        assert len({r.config["source"] for r in group}) == 1
        assert len({r.config["memory"] for r in group}) == 1
    # one task after the other, also for a resumed study missing runs of both tasks here and there
    missing = [r for r in runs if r.config["net"] == "drl1" or (r.config["net"] == "drl3" and r.seed > 6)]
    for grouped in (groups, batches(missing, 40)):
        order = [paper_study().tasks.index(g[0].task) for g in grouped]
        assert order == sorted(order) and len(set(order)) == 2


def _stored(path: Path) -> dict[str, float]:
    if not path.exists():
        return {}
    try:
        with sqlite3.connect(path, timeout=30) as connection:
            return dict(connection.execute("SELECT key, finished FROM results"))
    except sqlite3.OperationalError:  # the table is not there yet
        return {}


def _study_command(study: Path, store: Path, *options: str) -> list[str]:
    """`hybrid study` in a subprocess, on 2 workers."""
    return [
        sys.executable,
        "-m",
        "hybrid.cli",
        "study",
        str(study),
        "--store",
        str(store),
        "--workers",
        "2",
        *options,
    ]


def _kill_when(command: list[str], condition, what: str) -> None:
    """Start ``command`` and SIGKILL it once ``condition()`` holds."""
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_for(condition, 240, what)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()


@pytest.mark.parametrize(
    "executor", [[], ["--executor", "batched", "--batch", "2"]], ids=["local", "batched"]
)
def test_a_study_killed_with_sigkill_resumes_without_losing_or_repeating_a_run(tmp_path, executor):
    study = tiny_file(tmp_path, cap=400, trials=2)
    store = tmp_path / "killed.sqlite"
    command = _study_command(study, store, *executor)
    _kill_when(command, lambda: len(_stored(store)) >= 2, "two stored results")
    before = _stored(store)
    assert 2 <= len(before) < 8, "the study must be killed mid-way for this test to mean anything"
    finished = subprocess.run([*command, "--json"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr
    outcome = json.loads(finished.stdout)
    after = _stored(store)
    assert outcome["already_done"] == len(before) and outcome["ran"] == 8 - len(before)
    assert outcome["complete"] and outcome["duplicates"] == 0
    assert len(after) == 8
    assert all(after[key] == when for key, when in before.items())  # kept, not run again


def _supervised(function, payloads: list, keys: list[set[str]], retries: int = 3) -> list:
    """What a one-worker local executor's pool gives for ``function`` over ``payloads`` (a job whose
    worker dies is given again as it was)."""
    executor = LocalExecutor(workers=1)
    executor.retries = retries
    try:
        return list(
            executor._supervise(
                function,
                payloads,
                keys=keys,
                again=lambda payload, missing: payload,
                what=lambda payload: ("the job", "it runs again from its start"),
            )
        )
    finally:
        executor.close()


def test_a_run_whose_worker_dies_is_trained_again_in_another_worker(tiny_store, tmp_path, capsys):
    """A worker that dies mid-run (here by its own SIGKILL) is seen at once: the executor says so
    and gives the job to a new worker, whose row is the run's."""
    from hybrid.testing.dying import killed_once

    spec, store, _ = tiny_store
    run = spec.runs()[0]
    rows = _supervised(killed_once, [(tmp_path / "marker", run)], [{run.key}])
    assert (tmp_path / "marker").exists()  # the first worker did die
    assert "was killed by SIGKILL while it trained the job; it runs again from its start in " in (
        capsys.readouterr().err
    )
    assert [row["key"] for row in rows] == [run.key]
    _assert_learned_the_same({run.key: rows[0]}, {r["key"]: r for r in store.rows() if r["key"] == run.key})


def test_a_job_whose_workers_keep_dying_stops_with_a_clear_error(tiny_store):
    from hybrid.errors import WorkerLostError
    from hybrid.testing.dying import killed

    run = tiny_store[0].runs()[0]
    with pytest.raises(
        WorkerLostError, match=r"killed by SIGKILL while it trained the job, the second worker lost"
    ):
        _supervised(killed, [run], [{run.key}], retries=1)
    assert WorkerLostError.exit_code == 14


def test_a_worker_that_dies_before_its_first_job_is_seen_too():
    from hybrid.errors import WorkerLostError
    from hybrid.study.pool import WorkerPool
    from hybrid.testing.dying import failing, killed_at_start

    pool = WorkerPool(2, initializer=killed_at_start, retries=2)
    try:
        with pytest.raises(
            WorkerLostError, match="killed by SIGKILL while it trained the job, the third worker lost"
        ):
            list(pool.run(failing, ["never"], [{"k"}], lambda p, m: p, lambda p: ("the job", "again")))
    finally:
        pool.close()


def test_an_error_in_a_worker_is_raised_in_the_study_process_with_the_workers_traceback():
    from hybrid.testing.dying import failing

    with pytest.raises(ValueError, match="a bad run") as caught:
        _supervised(failing, ["a bad run"], [{"k"}])
    assert "in the worker" in str(caught.value.__cause__) and "in failing" in str(caught.value.__cause__)


def _pool_workers(pid: int) -> list[int]:
    """The study process's pool workers (spawned), not its resource tracker."""
    out = []
    for child in _descendants(pid):
        try:
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                out.append(child)
        except OSError:
            continue
    return out


@pytest.mark.slow
def test_a_batched_worker_killed_on_its_own_goes_on_in_another_from_its_checkpoint(tmp_path):
    """SIGKILL to one batched worker (the out-of-memory killer, a slip of `kill`) while the study
    process lives: the study sees it, its batch goes on in another worker from its checkpoint, and
    the study ends with every row an uninterrupted batch gives, each stored once."""
    from hybrid.study.executors import batches
    from hybrid.study.job import execute_batch

    study = tiny_file(tmp_path, cap=4000, trials=2)
    store = tmp_path / "lost.sqlite"
    folder = tmp_path / "lost.sqlite.inflight"
    command = _study_command(
        study, store, "--executor", "batched", "--batch", "4", "--checkpoint-every", "1", "--json"
    )
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: len(list(folder.glob("*.json"))) == 2, 240, "a checkpoint of each batch")
        workers = _pool_workers(process.pid)
        assert len(workers) == 2, workers
        os.kill(workers[0], signal.SIGKILL)
        out, err = process.communicate(timeout=300)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == 0, err
    assert (
        f"batched: a worker (pid {workers[0]}) was killed by SIGKILL while it trained a batch of 4 runs"
        in err
    )
    assert "it goes on from its checkpoint in another worker (retry 1 of 3)" in err
    outcome = json.loads(out)
    assert outcome["complete"] and outcome["ran"] == 8 and outcome["duplicates"] == 0
    want = {r["key"]: r for group in batches(load_study(study).runs(), 4) for r in execute_batch(group)}
    _assert_learned_the_same({r["key"]: r for r in Store(store).rows()}, want)


@pytest.mark.slow
def test_a_job_of_more_runs_than_rows_refills_them_and_resumes_without_loss_or_duplicates(tmp_path):
    """A job of 8 runs trained 3 at a time (the rest waiting, taking the rows of runs that leave):
    each row is the run trained alone (execute); stopped after a checkpoint saved while runs still
    waited, called again with the keys not yet given, it goes on from the checkpoint: every run's
    row once over the two calls, none lost, the same rows."""
    import torch

    from hybrid.study.executors import batches
    from hybrid.study.job import execute, execute_batch

    spec = load_study(tiny_file(tmp_path, cap=300))
    (job,) = batches(spec.runs(), 3, per_job=8)
    assert len(job) == 8
    want = {run.key: execute(run).to_dict() for run in job}
    path = tmp_path / "job.pt"

    class Killed(Exception):
        pass

    def progress(n: int) -> None:
        if path.is_file():
            raise Killed

    first: list = []
    with pytest.raises(Killed):
        execute_batch(
            job, emit=first.append, progress=progress, checkpoint=path, checkpoint_every=1e-9, slots=3
        )
    saved = torch.load(path, weights_only=False)["trainer"]
    assert saved.waiting and len(saved.agents) == 3  # runs still waited for a row
    given = {row.key for row in first}
    second: list = []
    execute_batch(job, emit=second.append, checkpoint=path, slots=3, wanted={run.key for run in job} - given)
    keys = [row.key for row in first + second]
    assert sorted(keys) == sorted(want) and len(keys) == len(set(keys))  # none lost, none twice
    _assert_learned_the_same({row.key: row.to_dict() for row in first + second}, want)
    assert not path.exists()


def test_a_batch_stopped_after_a_checkpoint_goes_on_from_it(tmp_path, capsys):
    """execute_batch with a checkpoint file: stopped mid-run (here by an exception, in the study by
    SIGKILL), called again, it goes on from the checkpoint; the rows are the uninterrupted batch's,
    and the executor gives the checkpointed group back first, with only the keys still wanted."""
    import torch

    from hybrid.study.executors import BatchedExecutor, _run_group, batches
    from hybrid.study.job import Resumed, execute_batch

    spec = load_study(tiny_file(tmp_path, cap=600))
    (group, other) = batches(spec.runs(), 4)
    want = {r["key"]: r for r in execute_batch(group)}
    # two workers: a job each, of one batch (no runs waiting for a row)
    executor = BatchedExecutor(workers=2, batch=4, checkpoints=tmp_path / "inflight", checkpoint_every=1e-9)
    (_, path, wanted), _ = executor.jobs(group + other)
    assert wanted is None and path.endswith(".pt")

    class Killed(Exception):
        pass

    def progress(n: int) -> None:
        if Path(path).is_file():
            raise Killed

    emitted: list[dict] = []
    with pytest.raises(Killed):
        execute_batch(group, emit=emitted.append, progress=progress, checkpoint=path, checkpoint_every=1e-9)
    saved = torch.load(path, weights_only=False)
    assert saved["trainer"].iteration > 0 and len(saved["rows"]) <= len(emitted)
    jobs = executor.jobs(group[1:] + other)  # group[0]'s row was stored meanwhile
    assert [j[0] for j in jobs] == [group, other] and jobs[0][1] == path
    assert jobs[0][2] == {run.key for run in group[1:]}
    before = [
        min(saved["trainer"].own_iteration(a), a.config.iterations)
        for a in saved["trainer"].agents
        if group[a.number].key in jobs[0][2]
    ]
    # the batched executor's job, as a worker runs it: what it had done comes first (the runner's
    # ETA counts it as done), then its progress and rows
    items: list = []
    _run_group((group, "cpu", path, 3600, jobs[0][2], True, None), items.append)
    assert items[0] == Resumed(sum(before)) and sum(before) > 0
    assert not any(isinstance(item, Resumed) for item in items[1:])
    rows = [item for item in items if type(item) is dict]  # a row crosses the pool as its columns
    assert {r["key"] for r in rows} >= jobs[0][2]
    assert not Path(path).exists() and not Path(path).with_suffix(".json").exists()
    resumed = {r["key"]: r for r in rows}
    _assert_learned_the_same(resumed, {key: want[key] for key in resumed})
    assert executor.jobs(group) == [(group, path, None)]  # nothing saved: the group starts afresh
    Path(path).write_bytes(b"not a checkpoint")  # a damaged file: a warning, and a fresh start
    rows = execute_batch(group, checkpoint=path, checkpoint_every=3600)
    assert "the batch starts afresh" in capsys.readouterr().err
    assert [r["curves"] for r in rows] == [want[run.key]["curves"] for run in group]


@pytest.mark.slow
def test_a_batched_study_killed_mid_batch_goes_on_from_its_checkpoint(tmp_path):
    """SIGKILL while every batch is in flight, after a checkpoint: the next call resumes the
    batches from their checkpoints (not from their start), and every row is the row an
    uninterrupted batch gives (and so the single-agent learner's)."""
    import torch

    study = tiny_file(tmp_path, cap=4000, trials=2)
    store = tmp_path / "killed.sqlite"
    folder = tmp_path / "killed.sqlite.inflight"
    command = _study_command(study, store, "--executor", "batched", "--batch", "4", "--checkpoint-every", "1")
    _kill_when(command, lambda: len(list(folder.glob("*.json"))) == 2, "a checkpoint of each batch")
    saved = [torch.load(p, weights_only=False)["trainer"].iteration for p in folder.glob("*.pt")]
    assert len(saved) == 2 and min(saved) > 0
    before = _stored(store)
    finished = subprocess.run([*command, "--json"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr
    assert f"runs go on from the checkpoints of 2 batches in {folder}" in finished.stderr
    outcome = json.loads(finished.stdout)
    assert outcome["complete"] and outcome["duplicates"] == 0 and outcome["ran"] == 8 - len(before)
    assert not list(folder.iterdir())  # a finished batch takes its checkpoint with it
    from hybrid.study.executors import batches
    from hybrid.study.job import execute_batch

    want = {r["key"]: r for group in batches(load_study(study).runs(), 4) for r in execute_batch(group)}
    _assert_learned_the_same({r["key"]: r for r in Store(store).rows()}, want)


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupted_batched_study_saves_its_batches_in_flight(tmp_path, signum):
    """Ctrl-C or SIGTERM to `hybrid study` while its batches train: each worker saves its batch at
    the end of the iteration (not at the next periodic checkpoint, seconds away), the study exits
    130 and says so, and the next call goes on from the saved batches to the rows an
    uninterrupted batch gives."""
    import torch

    from hybrid.study.executors import batches
    from hybrid.study.job import execute_batch

    study = tiny_file(tmp_path, cap=4000, trials=2)
    store = tmp_path / "stopped.sqlite"
    folder = tmp_path / "stopped.sqlite.inflight"
    command = _study_command(study, store, "--executor", "batched", "--batch", "4", "--checkpoint-every", "5")
    # SIGINT as a terminal's Ctrl-C finds it: a shell's background job (nohup, `&`, as a CI runner
    # may start pytest) starts with SIGINT ignored, the study inherits that, Python installs no
    # KeyboardInterrupt handler, and the study trained to its end with exit 0 (measured so)
    process = subprocess.Popen(
        command,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        wait_for(lambda: len(list(folder.glob("*.json"))) == 2, 240, "a periodic checkpoint of each batch")
        periodic = {
            p.name: torch.load(p, weights_only=False)["trainer"].iteration for p in folder.glob("*.pt")
        }
        signalled = time.time()
        process.send_signal(signum)
        _, err = process.communicate(timeout=120)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == 130, err
    assert f"2 batches in flight are saved in {folder}" in err and "Traceback" not in err
    for saved in folder.glob("*.pt"):
        assert saved.stat().st_mtime > signalled  # saved on the signal, not by the periodic clock
        assert torch.load(saved, weights_only=False)["trainer"].iteration >= periodic[saved.name]
    finished = subprocess.run([*command, "--json"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0, finished.stderr
    assert f"runs go on from the checkpoints of 2 batches in {folder}" in finished.stderr
    outcome = json.loads(finished.stdout)
    assert outcome["complete"] and outcome["duplicates"] == 0
    want = {r["key"]: r for group in batches(load_study(study).runs(), 4) for r in execute_batch(group)}
    _assert_learned_the_same({r["key"]: r for r in Store(store).rows()}, want)


def test_hybrid_study_and_report_from_the_command_line(tiny_store, tmp_path, capsys):
    _, store, _ = tiny_store
    assert main(["study", str(tiny_file(tmp_path)), "--store", str(store.path), "--json"]) == 0
    outcome = json.loads(capsys.readouterr().out)
    assert outcome["ran"] == 0 and outcome["complete"] and outcome["configurations"] == 4
    out = tmp_path / "report"
    assert main(["report", str(store.path), "--out", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["runs"] == 8 and (out / "report.md").is_file()
    for name in report["files"]:
        assert (out / name).stat().st_size > 0
    assert {"fig5_success_vs_iterations.png", "fig6_training_reward.png", "fig8_values.png"} <= set(
        report["files"]
    )
    assert len(report["table5"]) == 0  # the tiny study has no estimate factor
    (task,) = report["tasks"]
    assert task["runs"] == 8 and task["agent_iterations"] == sum(r["iterations"] for r in store.rows())
    assert task["at_cap"] == sum(r["iterations"] >= 300 for r in store.rows())
    assert f"| {task['task']} | 8 | " in (out / "report.md").read_text(encoding="utf-8")
    from hybrid.study.job import cpu_description

    assert report["trained_on"] == [{"cpu": cpu_description(), "runs": 8}]  # this machine's CPU
    assert f"Trained on: {cpu_description()} (8 runs)." in (out / "report.md").read_text(encoding="utf-8")
    assert {c["verdict"] for c in report["claims"]} <= {"holds", "does not hold", "not testable"}


def test_a_report_straight_from_an_export_or_its_parts_is_the_stores(tiny_store, tmp_path, capsys):
    """`hybrid report` of a folder of export parts (what a repository commits) or of an export
    file: the store's report, its command naming what was given; a missing task still errs."""
    from hybrid.study.store import export_parts

    _, store, _ = tiny_store
    folder = tmp_path / "parts"
    export_parts(store, folder, lean=True)
    assert main(["report", str(store.path), "--out", str(tmp_path / "a"), "--json"]) == 0
    want = json.loads(capsys.readouterr().out)
    assert main(["report", str(folder), "--out", str(tmp_path / "b"), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got == want
    header = (tmp_path / "b" / "report.md").read_text(encoding="utf-8").splitlines()[2]
    assert header.startswith(f"Generated by `hybrid report parts --out {tmp_path / 'b'}` on ")
    assert " from `parts`: 8 of 8 runs: 4 configurations x 2 trial(s) x 1 task(s), cap " in header
    (task,) = {row["task"] for row in store.rows()}
    assert main(["report", str(folder), "--task", task, "--out", str(tmp_path / "e"), "--json"]) == 0
    capsys.readouterr()
    header = (tmp_path / "e" / "report.md").read_text(encoding="utf-8").splitlines()[2]
    assert f" from `parts`: 8 of the 8 runs of {task}, in a study of 4 configurations x " in header
    (part,) = folder.iterdir()
    assert main(["report", str(part), "--out", str(tmp_path / "c"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["claims"] == want["claims"]
    assert main(["report", str(folder), "--task", "kitchen/nowhere", "--out", str(tmp_path / "d")]) == 2
    assert "has no task 'kitchen/nowhere'" in capsys.readouterr().err


# -- moving results between machines ---------------------------------------------------------


def test_an_export_merged_into_a_new_store_gives_back_every_run(tiny_store, tmp_path):
    from hybrid.study.store import export_store, merge_into

    spec, store, _ = tiny_store
    out = tmp_path / "tiny.jsonl.gz"
    assert export_store(store, out) == 8
    again = tmp_path / "again.jsonl.gz"
    export_store(store, again)
    assert out.read_bytes() == again.read_bytes()  # the same store, the same bytes: fit to commit
    elsewhere = Store(tmp_path / "elsewhere.sqlite")
    assert merge_into(elsewhere, out) == (8, 0)
    assert merge_into(elsewhere, out) == (0, 8)  # merging twice writes nothing twice
    assert elsewhere.spec() == spec
    by_key = {r["key"]: r for r in store.rows()}
    assert {r["key"]: r for r in elsewhere.rows()} == by_key
    assert run_study(spec, elsewhere, InlineExecutor()).ran == 0  # nothing left to train
    plain = tmp_path / "tiny.jsonl"  # uncompressed when the name says so
    export_store(store, plain)
    assert plain.read_text(encoding="utf-8").count("\n") == 9


def test_exports_keep_the_order_of_the_factors(tiny_store, tmp_path):
    """The header's keys are sorted, its factor_order is the study's; a first-version export,
    without it, reads with the factors sorted, and in a folder a later part's order wins."""
    from hybrid.study.store import export_store, read_export

    spec, store, _ = tiny_store
    assert list(spec.factors) != sorted(spec.factors)  # else this test shows nothing
    export_store(store, tmp_path / "new.jsonl")
    assert list(read_export(tmp_path / "new.jsonl")[0].factors) == list(spec.factors)
    lines = (tmp_path / "new.jsonl").read_text(encoding="utf-8").splitlines()
    header = json.loads(lines[0])
    del header["factor_order"]
    folder = tmp_path / "parts"
    folder.mkdir()
    old = "\n".join([json.dumps(header, sort_keys=True), *lines[1:4]]) + "\n"
    (folder / "part-0001.jsonl").write_text(old, encoding="utf-8")
    read = read_export(folder / "part-0001.jsonl")[0]
    assert read == spec and list(read.factors) == sorted(spec.factors)
    (folder / "part-0002.jsonl").write_text("\n".join([lines[0], *lines[4:]]) + "\n", encoding="utf-8")
    read, rows = read_export(folder)
    assert list(read.factors) == list(spec.factors) and len(rows) == 8


def test_a_lean_export_keeps_what_the_report_reads(tiny_store, tmp_path):
    """--lean: each run's values along the reference plan after its last test episode only; the
    report's figures of them (the over-estimation) come out the same, and every other column and
    curve is the store's."""
    from hybrid.study.report.statistics import overestimation
    from hybrid.study.store import export_store, merge_into

    _, store, _ = tiny_store
    full, lean = tmp_path / "full.jsonl", tmp_path / "lean.jsonl"
    export_store(store, full)
    export_store(store, lean, lean=True)
    assert lean.stat().st_size < full.stat().st_size
    assert '"steps": [' in full.read_text(encoding="utf-8")  # the iterations as differences
    merged = Store(tmp_path / "lean.sqlite")
    merge_into(merged, lean)
    original = {r["key"]: r for r in store.rows()}
    for row in merged.rows():
        want = original[row["key"]]
        test, want_test = row["curves"]["test"], want["curves"]["test"]
        for name in ("values_global", "values_local"):
            assert test.pop(name) == want_test.pop(name)[-1:]
        assert row == want
    assert overestimation(merged.rows()) == overestimation(store.rows())


def test_a_partial_export_resumes_on_another_machine(tiny_store, tmp_path):
    """A study run in part here, exported, merged into a store elsewhere and finished there."""
    from hybrid.study.store import export_store, merge_into

    spec, store, _ = tiny_store
    here = Store(tmp_path / "here.sqlite")
    run_study(spec, here, InlineExecutor(), limit=3)
    export_store(here, tmp_path / "part.jsonl.gz")
    there = Store(tmp_path / "there.sqlite")
    assert merge_into(there, tmp_path / "part.jsonl.gz") == (3, 0)
    assert merge_into(there, here.path) == (0, 3)  # a store merges as its export does
    assert run_study(spec, there, InlineExecutor()).ran == 5
    strip = ("seconds", "training_seconds", "finished", "worker", "curves")
    same = [
        {k: v for k, v in r.items() if k not in strip} for r in sorted(there.rows(), key=lambda r: r["key"])
    ]
    assert same == [
        {k: v for k, v in r.items() if k not in strip} for r in sorted(store.rows(), key=lambda r: r["key"])
    ]


def test_a_growing_study_exports_into_a_folder_one_new_part_at_a_time(tiny_store, tmp_path):
    from hybrid.errors import InputFileError
    from hybrid.study.store import export_parts, export_store, merge_into

    spec, _, _ = tiny_store
    here = Store(tmp_path / "here.sqlite")
    folder = tmp_path / "parts"
    run_study(spec, here, InlineExecutor(), limit=3)
    part, runs, held = export_parts(here, folder)
    assert (part.name, runs, held) == ("part-0001.jsonl.gz", 3, 0)
    first = part.read_bytes()
    assert export_parts(here, folder) == (None, 0, 3)  # nothing new: nothing written
    run_study(spec, here, InlineExecutor(), limit=2)
    part, runs, held = export_parts(here, folder)
    assert (part.name, runs, held) == ("part-0002.jsonl.gz", 2, 3)
    assert (folder / "part-0001.jsonl.gz").read_bytes() == first  # a part is written once
    there = Store(tmp_path / "there.sqlite")
    assert merge_into(there, folder) == (5, 0)
    assert sorted(r["key"] for r in there.rows()) == sorted(r["key"] for r in here.rows())
    stranger = Store(tmp_path / "stranger.sqlite")
    stranger.bind(paper_study(quick=True))
    run = paper_study(quick=True).runs()[0]
    stranger.add(_row(run.key, task=run.task, config=run.config, factors=run.factors))
    with pytest.raises(UsageError, match="holds runs of the study 'tiny'"):
        export_parts(stranger, folder)
    export_store(stranger, folder / "part-0003.jsonl.gz")  # put there by hand
    with pytest.raises(InputFileError, match=r"part-0003\.jsonl\.gz: a part of another study"):
        merge_into(Store(tmp_path / "third.sqlite"), folder)


def test_shards_of_a_study_on_two_machines_merge_into_the_whole_study(tiny_store, tmp_path, capsys):
    from hybrid.study.store import merge_into

    spec, store, _ = tiny_store
    study = str(tiny_file(tmp_path))
    for i in (1, 2):
        options = ["--store", str(tmp_path / f"m{i}.sqlite"), "--shard", f"{i}/2", "--executor", "inline"]
        assert main(["study", study, *options, "--json"]) == 0
        outcome = json.loads(capsys.readouterr().out)
        assert outcome["runs"] == outcome["ran"] == 4 and outcome["complete"] and outcome["shard"] == f"{i}/2"
    whole = Store(tmp_path / "whole.sqlite")
    assert merge_into(whole, tmp_path / "m1.sqlite") == (4, 0)
    assert merge_into(whole, tmp_path / "m2.sqlite") == (4, 0)  # no run in both shards
    assert whole.done_keys() == store.done_keys() and run_study(spec, whole, InlineExecutor()).ran == 0
    assert main(["study", study, "--store", str(tmp_path / "x.sqlite"), "--shard", "3/2"]) == 2
    assert "--shard must be I/N with 1 <= I <= N" in capsys.readouterr().err


def test_the_committed_parts_of_our_paper_study_are_runs_of_the_paper_study(tmp_path):
    """studies/paper-full/ holds our run of the paper's study, merged into a fresh store by the next
    session: every run in it must still be a run of `hybrid study paper` (a changed TrainConfig
    default, say, would change the keys and orphan them)."""
    from hybrid.study.store import merge_into

    folder = ROOT / "studies" / "paper-full"
    if not folder.is_dir():
        pytest.skip("no committed parts of the paper study in this checkout")
    store = Store(tmp_path / "paper-full.sqlite")
    store.bind(paper_study())
    added, already = merge_into(store, folder)
    assert added > 0 and already == 0
    assert store.done_keys() <= {run.key for run in paper_study().runs()}


def test_a_bad_export_names_its_line_and_adds_nothing(tiny_store, tmp_path):
    import gzip

    from hybrid.errors import InputFileError
    from hybrid.study.store import export_store, merge_into, read_export

    _spec, store, _ = tiny_store
    good = tmp_path / "good.jsonl"
    export_store(store, good)
    lines = good.read_text(encoding="utf-8").splitlines()

    def variant(name: str, new_lines: list[str]) -> Path:
        path = tmp_path / name
        path.write_text("\n".join(new_lines) + "\n", encoding="utf-8")
        return path

    cut = variant("cut.jsonl", [*lines[:4], lines[4][:50], *lines[5:]])
    with pytest.raises(InputFileError, match=r"cut.jsonl:5: not JSON"):
        read_export(cut)
    target = Store(tmp_path / "target.sqlite")
    with pytest.raises(InputFileError):
        merge_into(target, cut)
    assert target.count() == 0  # checked before anything is written
    edited = json.loads(lines[2])
    edited["config"]["seed"] = 99
    with pytest.raises(InputFileError, match=r"edited.jsonl:3: .*key does not match"):
        read_export(variant("edited.jsonl", [*lines[:2], json.dumps(edited), *lines[3:]]))
    stranger = dict(json.loads(lines[2]), key="0" * 20)
    with pytest.raises(InputFileError, match=r"stranger.jsonl:3: run 0{20} is not a run of the study 'tiny'"):
        read_export(variant("stranger.jsonl", [*lines[:2], json.dumps(stranger)]))
    with pytest.raises(InputFileError, match=r"other.jsonl:1: not an export"):
        read_export(variant("other.jsonl", ['{"hello": 1}']))
    damaged = tmp_path / "damaged.jsonl.gz"
    damaged.write_bytes(gzip.compress(good.read_bytes())[:-30])
    with pytest.raises(InputFileError, match="cannot read the export"):
        read_export(damaged)
    quick = Store(tmp_path / "quick.sqlite")
    quick.bind(paper_study(quick=True))
    with pytest.raises(UsageError, match="holds runs of the study 'tiny'"):
        merge_into(quick, good)


def test_hybrid_export_and_merge_from_the_command_line(tiny_store, tmp_path, capsys):
    _, store, _ = tiny_store
    out = tmp_path / "runs.jsonl.gz"
    assert main(["export", str(store.path), "--out", str(out), "--json"]) == 0
    exported = json.loads(capsys.readouterr().out)
    assert exported["runs"] == 8 and exported["bytes"] == out.stat().st_size
    into = tmp_path / "merged.sqlite"
    assert main(["merge", str(out), "--into", str(into), "--json"]) == 0
    merged = json.loads(capsys.readouterr().out)
    assert merged["sources"] == [{"source": str(out), "added": 8, "already_stored": 0}]
    assert merged["runs"] == merged["expected_runs"] == 8
    assert main(["merge", str(tmp_path / "nothing.jsonl.gz"), "--into", str(into)]) == 3
    assert "no such export" in capsys.readouterr().err
    parts = tmp_path / "parts"
    assert main(["export", str(store.path), "--out", str(parts), "--json"]) == 0
    exported = json.loads(capsys.readouterr().out)
    assert exported["part"] == str(parts / "part-0001.jsonl.gz") and exported["runs"] == 8
    assert main(["export", str(store.path), "--out", str(parts)]) == 0
    assert "holds all 8 runs" in capsys.readouterr().out


# -- the report's statistics ------------------------------------------------------------------


def _synthetic_store(
    tmp_path: Path,
    ir_success: float,
    otr_success: float,
    tasks: tuple[str, ...] = ("kitchen/boil-water-paper",),
) -> Store:
    """40 runs per reward level and task with the given success shares (and IR faster when it
    succeeds)."""
    spec = StudySpec(
        name="synthetic",
        factors={"reward": ("ir", "otr"), "memory": ("uer", "per")},
        tasks=tasks,
        trials=20,
        iterations=1000,
    )
    store = Store(tmp_path / "synthetic.sqlite")
    store.bind(spec)
    for i, run in enumerate(spec.runs()):
        share = ir_success if run.factors["reward"] == "ir" else otr_success
        index = run.seed + 20 * (run.factors["memory"] == "per")
        optimal = index < round(share * 40)
        speed = (200 if run.factors["reward"] == "ir" else 700) + 13 * (i % 7) if optimal else None
        store.add(
            _row(
                run.key,
                task=run.task,
                seed=run.seed,
                label=run.label,
                factors=run.factors,
                config=run.config,
                optimal=int(optimal),
                success=int(optimal),
                first_optimal_iteration=speed,
                first_success_iteration=speed,
                finished=float(i),
            )
        )
    return store


def test_a_claim_holds_when_the_data_says_so_and_not_otherwise(tmp_path):
    from hybrid.study.report import write_report

    clear = write_report(_synthetic_store(tmp_path / "a", 0.9, 0.3), tmp_path / "ra")
    verdicts = {c["claim"]: c for c in clear["claims"]}
    assert verdicts["IR beats OTR on success"]["verdict"] == "holds"
    assert verdicts["IR learns faster than OTR"]["verdict"] == "holds"
    assert "Bonferroni" in verdicts["IR beats OTR on success"]["statistic"]
    assert verdicts["agents without a target network learn faster"]["verdict"] == "not testable"
    reward = next(t for t in clear["anova"]["success"]["terms"] if t["term"] == "reward")
    assert reward["p"] < 0.001 and 0 < reward["eta_p2"] < 1

    equal = write_report(_synthetic_store(tmp_path / "b", 0.5, 0.5), tmp_path / "rb")
    verdicts = {c["claim"]: c for c in equal["claims"]}
    assert verdicts["IR beats OTR on success"]["verdict"] == "does not hold"


def test_a_claims_t_statistic_reads_as_its_better_level_minus_its_worse_one():
    """Post-hoc tests subtract the later level (sorted) from the earlier; a claim whose better
    level sorts second (trainable against target) shows the sign flipped to match its text."""
    from hybrid.study.report.statistics import check_claims

    test = {"factor": "source", "a": "target", "b": "trainable", "mean_a": 0.1, "mean_b": 0.8}
    comparisons = {"success": [{**test, "t": -5.0, "p": 0.001, "p_bonferroni": 0.002}], "speed": []}
    analysis = {response: {"terms": [], "df_resid": 10} for response in ("success", "speed")}
    claims = {c["claim"]: c for c in check_claims(None, [], analysis, comparisons, None)}
    claim = claims["agents without a target network are more successful"]
    assert claim["verdict"] == "holds"
    assert claim["statistic"] == "trainable 0.800 vs target 0.100, Welch t=5.00, Bonferroni p=0.002"


def test_a_report_of_one_task_of_the_study(tmp_path, capsys):
    """--task: the tables, claims and figures of that task's runs alone; a task the study lacks
    is a usage error (exit code 2) naming the study's tasks."""
    tasks = ("kitchen/boil-water-paper", "kitchen/make-ramen-paper")
    store = _synthetic_store(tmp_path, 0.9, 0.3, tasks=tasks)
    both = json.loads(_report_json(store, tmp_path / "both", capsys))
    assert both["runs"] == 160 and [t["task"] for t in both["tasks"]] == list(tasks)
    one = json.loads(_report_json(store, tmp_path / "one", capsys, "--task", tasks[1]))
    assert one["runs"] == 80 and one["expected_runs"] == 80 and one["task"] == tasks[1]
    assert [t["task"] for t in one["tasks"]] == [tasks[1]]
    text = (tmp_path / "one" / "report.md").read_text(encoding="utf-8")
    assert f"80 of the 80 runs of {tasks[1]}, in a study of " in text and f"--task {tasks[1]}" in text
    assert "pool the tasks" not in text and "pool the tasks" in (tmp_path / "both" / "report.md").read_text()
    assert main(["report", str(store.path), "--task", "kitchen/boil", "--json"]) == 2
    assert "its tasks: kitchen/boil-water-paper, kitchen/make-ramen-paper" in capsys.readouterr().out


def test_a_report_within_a_number_of_steps(tiny_store, tmp_path, capsys):
    """--within N: success is a test episode that reached the goal in at most N steps, and its
    iteration the learning speed, worked out from the stored test curves; with N the optimal
    length it is the default report's success."""
    from hybrid.study.report.statistics import first_within

    _, store, _ = tiny_store
    rows = store.rows()
    optimal = rows[0]["reference"]["optimal_length"]
    for row in rows:
        assert first_within(row, optimal) == row["first_optimal_iteration"]
        assert first_within(row, 500) == row["first_success_iteration"]
    strict = json.loads(_report_json(store, tmp_path / "strict", capsys))
    same = json.loads(_report_json(store, tmp_path / "same", capsys, "--within", str(optimal)))
    loose = json.loads(_report_json(store, tmp_path / "loose", capsys, "--within", "500"))
    assert same["configurations"] == strict["configurations"]
    assert same["within"] == {"kitchen/boil-water-paper": optimal}
    reached = sum(r["first_success_iteration"] is not None for r in rows) / len(rows)
    assert sum(c["success_rate"] * c["runs"] for c in loose["configurations"]) / len(rows) == pytest.approx(
        reached
    )
    assert "at most 500 steps" in (tmp_path / "loose" / "report.md").read_text(encoding="utf-8")
    assert main(["report", str(store.path), "--within", "0", "--json"]) == 2


def test_within_can_name_a_task_and_leave_the_others_at_the_optimal_length(tiny_store, tmp_path, capsys):
    """--within TASK=N judges that task's runs by N steps and every other task's by its optimal
    length (the paper's boil-water sequence is one step longer than the optimum; make-ramen's
    is not known to be); N alone is every task; a bad value is a usage error (exit code 2)."""
    from hybrid.errors import UsageError
    from hybrid.study.report.statistics import run_frame, within_steps

    _, store, _ = tiny_store
    tasks = ("kitchen/boil-water-paper", "kitchen/make-ramen-paper")
    assert within_steps(["8"], tasks) == dict.fromkeys(tasks, 8)
    assert within_steps(["9", "kitchen/boil-water-paper=8"], tasks) == {tasks[0]: 8, tasks[1]: 9}
    for bad, message in (
        ("eight", "neither STEPS nor TASK=STEPS"),
        ("kitchen/tea=8", "no task 'kitchen/tea'"),
    ):
        with pytest.raises(UsageError, match=message):
            within_steps([bad], tasks)
    rows = store.rows()
    other = [{**row, "task": tasks[1]} for row in rows]  # the same curves, as if of a second task
    frame = run_frame(rows + other, ["reward", "memory"], {tasks[0]: 500})
    reached = [float(r["first_success_iteration"] is not None) for r in rows]
    optimal = [float(r["first_optimal_iteration"] is not None) for r in rows]
    assert list(frame["success"]) == reached + optimal

    named = json.loads(_report_json(store, tmp_path / "named", capsys, "--within", f"{tasks[0]}=500"))
    loose = json.loads(_report_json(store, tmp_path / "loose", capsys, "--within", "500"))
    assert named["configurations"] == loose["configurations"] and named["within"] == {tasks[0]: 500}
    assert f"--within {tasks[0]}=500" in (tmp_path / "named" / "report.md").read_text(encoding="utf-8")
    assert main(["report", str(store.path), "--within", "kitchen/tea=8", "--json"]) == 2
    assert "its tasks: kitchen/boil-water-paper" in capsys.readouterr().out


def _report_json(store: Store, out: Path, capsys, *options: str) -> str:
    assert main(["report", str(store.path), "--out", str(out), *options, "--json"]) == 0
    return capsys.readouterr().out


def test_the_report_needs_finished_runs(tmp_path):
    from hybrid.study.report import write_report

    store = Store(tmp_path / "empty.sqlite")
    store.bind(paper_study(quick=True))
    with pytest.raises(UsageError, match="holds no finished runs yet"):
        write_report(store, tmp_path / "r")


# -- Ray (slow: a local Ray instance) ---------------------------------------------------------


def _descendants(pid: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
                children.setdefault(int(fields[1]), []).append(int(entry.name))
            except (OSError, IndexError):
                continue
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def _ray_workers_running_a_run(pid: int) -> list[int]:
    out = []
    for child in _descendants(pid):
        try:
            title = Path(f"/proc/{child}/cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if "ray::_ray_execute" in title:
            out.append(child)
    return out


@pytest.mark.slow
def test_ray_trains_groups_as_the_batched_executor_does(tiny_store, tmp_path):
    """--executor ray --batch 4: each Ray task trains a group as one computation; the rows come
    back through the queue, one per run, with the single-agent learner's curves."""
    pytest.importorskip("ray")
    from hybrid.study.executors import RayExecutor

    spec, store, _ = tiny_store
    grouped = Store(tmp_path / "ray-batched.sqlite")
    outcome = run_study(spec, grouped, RayExecutor(workers=2, batch=4))
    assert outcome.ran == 8 and outcome.complete and outcome.duplicates == 0
    stored = {r["key"]: r for r in store.rows()}
    for row in grouped.rows():
        assert row["curves"] == stored[row["key"]]["curves"], row["label"]


@pytest.mark.slow
@pytest.mark.parametrize("grouped", [False, True], ids=["a-run-per-task", "batch-4"])
def test_ray_runs_a_study_into_the_same_store_and_survives_a_killed_worker(tmp_path, grouped):
    pytest.importorskip("ray")
    study = tiny_file(tmp_path, cap=1500, trials=2)
    store = tmp_path / "ray.sqlite"
    command = _study_command(
        study, store, "--executor", "ray", *(["--batch", "4"] if grouped else []), "--json"
    )
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(
        lambda: _ray_workers_running_a_run(process.pid) or process.poll() is not None, 240, "a Ray worker"
    )
    killed = _ray_workers_running_a_run(process.pid)
    assert killed, "the study ended before a worker could be killed"
    os.kill(killed[0], signal.SIGKILL)
    out, err = process.communicate(timeout=600)
    assert process.returncode == 0, err
    outcome = json.loads(out)
    assert outcome["executor"] == "ray" and outcome["complete"] and outcome["ran"] == 8
    if not grouped:  # a retried group gives again the rows it had given before its worker died
        assert outcome["duplicates"] == 0
    assert len(_stored(store)) == 8
    # the same study file and store with the local pool: nothing left to run
    again = subprocess.run([*command[:7], "--json"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert json.loads(again.stdout)["ran"] == 0


def test_welch_tests_of_a_level_whose_values_are_all_equal_warn_nothing():
    """A level that succeeded in every run against one that did not: a valid test, and scipy's
    precision warning about the constant group stays out of the report's output."""
    import warnings

    import numpy as np

    from hybrid.study.report.statistics import welch

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        t, p = welch(np.ones(40), np.array([1.0, 0.0] * 20))
    assert t > 0 and 0 < p < 0.01


def test_claims_are_judged_under_both_readings():
    """A memory effect that is small beside the gap between two tasks: the blocked ANOVA (the
    task as a block, the paper's kind of test) finds it, the pooled Welch test drowns it in the
    tasks' variance. Each claim carries both readings."""
    import pandas as pd

    from hybrid.study.report.statistics import PAPER_READING, anova, check_claims, post_hoc

    successes = {("easy", "per"): 38, ("easy", "uer"): 34, ("hard", "per"): 6, ("hard", "uer"): 2}
    records = [
        {
            "task": task,
            "memory": memory,
            "reward": reward,
            "success": float(i < wins // 2 + (reward == "ir") * (wins % 2)),
        }
        for (task, memory), wins in successes.items()
        for reward in ("ir", "otr")
        for i in range(20)
    ]
    frame = pd.DataFrame.from_records(records).assign(
        speed=lambda f: f["success"].where(f["success"] > 0) * 1000
    )
    factors = ["memory", "reward"]
    analysis = {response: anova(frame, factors, response) for response in ("success", "speed")}
    comparisons = {response: post_hoc(frame, factors, response) for response in ("success", "speed")}
    claims = {c["claim"]: c for c in check_claims(frame, factors, analysis, comparisons, None)}
    per = claims["PER beats UER on success"]
    assert per["paper_reading"] == PAPER_READING == "blocked"
    assert per["readings"]["blocked"]["verdict"] == "holds"
    assert per["readings"]["pooled"]["verdict"] == "does not hold"
    assert per["verdict"] == per["readings"]["pooled"]["verdict"]  # the field the reports gave before
    assert per["readings"]["blocked"]["statistic"].startswith("per 0.550 vs uer 0.450, F(1, ")
    assert "Welch t=" in per["readings"]["pooled"]["statistic"]
    untestable = claims["agents without a target network are more successful"]
    assert untestable["readings"]["blocked"]["verdict"] == "not testable"


def test_a_file_that_is_not_a_store_is_refused_and_left_as_it_was(tmp_path, capsys):
    """hybrid report reads its input without writing (a zero-byte file stays zero bytes), and an
    SQLite file of other tables is refused by study and report alike (exit 3), not adopted."""
    empty = tmp_path / "empty.sqlite"
    empty.write_bytes(b"")
    assert main(["report", str(empty), "--out", str(tmp_path / "r")]) == 3
    assert "is not a hybrid study store (it holds no tables)" in capsys.readouterr().err
    assert empty.stat().st_size == 0 and not (tmp_path / "r").exists()
    other = tmp_path / "other.sqlite"
    with sqlite3.connect(other) as connection:
        connection.execute("CREATE TABLE people (name TEXT)")
    before = other.read_bytes()
    study = ROOT / "docs" / "small-study.toml"
    assert main(["study", str(study), "--store", str(other), "--limit", "1"]) == 3
    assert main(["report", str(other)]) == 3
    err = capsys.readouterr().err
    assert err.count("other.sqlite is not a hybrid study store (its tables: people)") == 2
    assert other.read_bytes() == before


def test_a_ray_address_with_no_cluster_is_a_clear_error_that_leaves_no_store(tmp_path, capsys):
    import socket

    with socket.socket() as probe:  # a port nothing listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    store = tmp_path / "s.sqlite"
    began = time.perf_counter()
    code = main(
        ["study", str(ROOT / "docs" / "small-study.toml"), "--store", str(store), "--executor", "ray",
         "--address", f"127.0.0.1:{port}"]
    )  # fmt: skip
    assert code == 2 and time.perf_counter() - began < 30
    assert f"cannot reach the Ray cluster at 127.0.0.1:{port}" in capsys.readouterr().err
    assert not store.exists()


def test_the_estimates_schedules_train_every_agent_iteration_once():
    """bench_study's schedules (--estimate, --breakdown): a job's (agents, iterations) pieces add up
    to its runs' agent-iterations, emptying or refilled, and never hold more agents than its slots."""
    from bench.bench_study import batch_segments
    from hybrid.study.executors import batches

    runs = [
        r for r in paper_study().runs() if r.task == "kitchen/boil-water-paper" and r.config["net"] == "drl1"
    ]
    lengths = {run.key: 1_000 + 137 * (n % 11) for n, run in enumerate(runs)}
    (job,) = batches(runs[:24], 8, 24)
    for refill in (False, True):
        pieces = batch_segments(job, lengths, 8, refill)
        assert sum(k * n for k, n in pieces) == sum(lengths[run.key] for run in job)
        assert max(k for k, _ in pieces) == 8 and all(n > 0 for _, n in pieces)
