"""The benchmarks' small library: timing, the machine line, the docs sections, shared set-ups.

Every benchmark is a thin script under bench/, run from the repository root as
``python -m bench.NAME`` (``.venv/bin/python -m bench.bench_vector``); it measures the compared
systems side by side in one process run, writes its raw figures to bench/results/NAME.json and its
table between its markers in docs/benchmarks.md (or its own page) with :func:`write_docs`. The
machine is shared, so figures are ratios measured in the same run, CPU time where it matters
(:func:`timed`, :func:`best_of`) and medians (:func:`rate`, :func:`median_ms`).
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TypeVar

from hybrid.study.job import cpu_description  # the machine line of every benchmark

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
BENCHMARKS_PAGE = ROOT / "docs" / "benchmarks.md"

__all__ = [
    "BENCHMARKS_PAGE",
    "RESULTS",
    "ROOT",
    "before_and_after",
    "best_of",
    "cpu_description",
    "keep_measured_date",
    "median_ms",
    "quartiles",
    "quiet_stdout",
    "rate",
    "sb3_dqn_rate",
    "subprocess_lines",
    "subprocess_rate",
    "timed",
    "veil500_folder",
    "write_docs",
]


# -- timing -----------------------------------------------------------------------------------


def rate(run: Callable[[float], tuple[int, float]], seconds: float, repeats: int) -> float:
    """Median of ``repeats`` measurements of ``run(budget) -> (count, elapsed)``: counts per second."""
    return statistics.median(count / elapsed for count, elapsed in (run(seconds) for _ in range(repeats)))


def median_ms(run: Callable[[], object], repeats: int) -> float:
    """The median wall-clock milliseconds of ``repeats`` calls of ``run``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def timed(run: Callable[[], object]) -> tuple[float, float, object]:
    """(wall seconds, CPU seconds of this process, what ``run()`` returned)."""
    wall, cpu = time.perf_counter(), time.process_time()
    out = run()
    return time.perf_counter() - wall, time.process_time() - cpu, out


def cpu_per_call(run: Callable[[], object], seconds: float) -> float:
    """CPU seconds of this process per call of ``run``, called at least twice and until the calls
    have taken ``seconds`` of CPU in all (each call timed by :func:`timed`)."""
    spent, calls = 0.0, 0
    while spent < seconds or calls < 2:
        spent += timed(run)[1]
        calls += 1
    return spent / calls


def best_of(run: Callable[[], object], repeats: int) -> float:
    """The least CPU time (``time.process_time``) of ``repeats`` runs: on a shared machine wall time
    mostly measures the neighbours."""
    times = []
    for _ in range(repeats):
        start = time.process_time()
        run()
        times.append(time.process_time() - start)
    return min(times)


def provenance() -> dict:
    """The date, Python and machine every benchmark report opens with."""
    return {
        "date": time.strftime("%Y-%m-%d"),
        "python": platform.python_version(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
    }


def run_line(report: dict) -> str:
    """The opening words of a report's table: when, on which Python and machine."""
    return f"Run {report['date']}, Python {report['python']}, {report['machine']} (shared); "


def subprocess_lines(folder: Path, script: str, *arguments: object) -> list[dict]:
    """Run ``python -c script arguments...`` with the code in ``folder`` (its working directory and
    PYTHONPATH: this checkout, or a checkout of earlier code beside it) in a fresh process; the
    JSON objects it prints, one a line."""
    import subprocess

    done = subprocess.run(
        [sys.executable, "-c", script, *map(str, arguments)],
        cwd=folder,
        env={**os.environ, "PYTHONPATH": str(folder)},
        capture_output=True,
        text=True,
        check=True,
    )
    return [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]


def subprocess_rate(folder: Path, script: str, *arguments: object) -> float:
    """:func:`subprocess_lines`' last line as a rate: its ``agent_iterations`` over its ``cpu`` seconds."""
    out = subprocess_lines(folder, script, *arguments)[-1]
    return out["agent_iterations"] / out["cpu"]


Sample = TypeVar("Sample")


def before_and_after(
    before: Path,
    rounds: int,
    measure: Callable[[Path, object], Sample],
    items: Sequence[object] = (None,),
    report: Callable[[int, object, dict[str, list[Sample]]], None] | None = None,
) -> dict[object, dict[str, list[Sample]]]:
    """The code in ``before`` (a checkout of earlier code) against this code, alternately: in each
    of ``rounds`` rounds and for each of ``items`` (a network, say; one None by default),
    ``measure(folder, item)`` under the code before, then under this code (``folder`` the checkout
    to run, a fresh process of it: :func:`subprocess_lines`). Each item's samples by side
    ("before", "after"), in the rounds' order; ``report(round, item, its samples)`` after each pair
    (round from 1), so a long comparison shows where it is."""
    folders = (("before", before.resolve()), ("after", ROOT))
    samples: dict[object, dict[str, list[Sample]]] = {item: {"before": [], "after": []} for item in items}
    for round_number in range(1, rounds + 1):
        for item in items:
            for side, folder in folders:
                samples[item][side].append(measure(folder, item))
            if report is not None:
                report(round_number, item, samples[item])
    return samples


def quartiles(values: list[int] | list[float]) -> dict:
    """Median and interquartile range of ``values`` (None each for no values)."""
    import numpy as np

    if not values:
        return {"median": None, "q1": None, "q3": None}
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return {"median": float(median), "q1": float(q1), "q3": float(q3)}


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence file descriptor 1 (pymimir's C++ grounder prints every atom it reaches)."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)


# -- the compared systems, set up once ---------------------------------------------------------


def sb3_dqn_rate(task, iterations: int) -> tuple[float, float]:
    """Stable-Baselines3's DQN on the flat wrapper, matched to hybrid's hyperparameters (a
    [128, 128] MLP): agent-iterations per wall-clock second and per CPU second, after a warm-up."""
    from stable_baselines3 import DQN

    from baselines.rl import matched_dqn
    from hybrid.env import FlatActionWrapper, HybridEnv

    env = FlatActionWrapper(HybridEnv(task))
    model = DQN(
        "MlpPolicy", env, policy_kwargs={"net_arch": [128, 128]}, device="cpu", verbose=0, **matched_dqn(0)
    )
    model.learn(total_timesteps=200)  # warm-up: allocations and the first updates
    wall, cpu, _ = timed(lambda: model.learn(total_timesteps=iterations, reset_num_timesteps=False))
    return iterations / wall, iterations / cpu


# -- where figures go ------------------------------------------------------------------------


def write_docs(table: str, section: str, path: Path = BENCHMARKS_PAGE, heading: str | None = None) -> None:
    """Replace the text between the section's markers in ``path`` (docs/benchmarks.md unless
    given); a file or a section that is not there yet is added, under ``heading`` when given."""
    start, end = f"<!-- {section}:start -->", f"<!-- {section}:end -->"
    text = path.read_text(encoding="utf-8") if path.exists() else f"# Benchmarks\n\n{start}\n{end}\n"
    if start not in text:
        text = text.rstrip("\n") + ("\n\n" + f"## {heading}\n" if heading else "\n") + f"\n{start}\n{end}\n"
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    path.write_text(f"{head}{start}\n{table}\n{end}{tail}", encoding="utf-8")


def keep_measured_date(data: dict, path: Path) -> dict:
    """``data`` (a summary about to be written to ``path``), with the date and machine of the
    summary already there when its results are the same: figures summarised again keep the
    date they were measured on."""
    if path.is_file():
        before = json.loads(path.read_text())
        if before.get("results") == data["results"]:
            return {**data, "date": before["date"], "machine": before["machine"]}
    return data


def veil500_folder(given: str | Path | None) -> Path:
    """Where the benchmarks read VEIL-500: ``given`` (--corpus), else $HYBRID_VEIL500, else
    ../shared/data/veil500 beside the project."""
    from hybrid.intent.corpora import ENVIRONMENT_VARIABLE

    return Path(given or os.environ.get(ENVIRONMENT_VARIABLE) or ROOT.parent / "shared" / "data" / "veil500")
