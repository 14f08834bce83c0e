"""The shared model: PDDL parsed once, grounded into a frozen :class:`Task` of bitmasks.

``load_task(domain, problem)`` is the entry point: read -> check and build the lifted model
(hybrid's own reader) -> ground, or one read of the on-disk cache when the same files were loaded
before. Importing this package does not import unified-planning; only the baselines and the
cross-checks that need its problem object do (``Parsed.up_problem``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from hybrid.errors import PDDLWarning, read_text
from hybrid.model import cache
from hybrid.model.ground import ground
from hybrid.model.parse import Parsed, parse_texts
from hybrid.model.task import Atom, ConditionalEffect, Operator, Task

__all__ = [
    "Atom",
    "ConditionalEffect",
    "LoadReport",
    "Operator",
    "Task",
    "load_task",
    "load_task_with_report",
]


@dataclass
class LoadReport:
    """How a task was obtained: stage timings in seconds and whether the cache answered."""

    cached: bool
    seconds: dict[str, float] = field(default_factory=dict)
    cache_path: str | None = None  # where the task was written, None when not written
    cache_off: bool = False
    # accepted non-standard PDDL (sections out of order...); empty on a cache hit
    warnings: tuple[PDDLWarning, ...] = ()


def load_task_with_report(
    domain: str | Path, problem: str | Path, use_cache: bool = True
) -> tuple[Task, LoadReport]:
    """Load a grounded task and say how: stage timings, cache use, warnings about the files."""
    start = time.perf_counter()
    domain_text = read_text(domain, "domain")
    problem_text = read_text(problem, "problem")
    source = {"domain": str(domain), "problem": str(problem)}
    report = LoadReport(cached=False)
    key = cache.cache_key(domain_text, problem_text)
    read_done = time.perf_counter()
    report.seconds["read"] = read_done - start
    if use_cache:
        task = cache.load_cached(key, source)
        if task is not None:
            report.cached = True
            report.seconds["cache"] = time.perf_counter() - read_done
            report.seconds["total"] = time.perf_counter() - start
            return task, report
    parsed: Parsed = parse_texts(domain_text, problem_text, str(domain), str(problem))
    report.warnings = parsed.warnings
    parse_done = time.perf_counter()
    report.seconds["parse"] = parse_done - read_done
    task = ground(parsed.lifted)
    object.__setattr__(task, "source", source)
    ground_done = time.perf_counter()
    report.seconds["ground"] = ground_done - parse_done
    if use_cache and cache.cache_dir() is not None:
        stored = cache.store(key, task)
        report.cache_path = str(stored) if stored else None
    else:
        report.cache_off = True
    report.seconds["total"] = time.perf_counter() - start
    return task, report


def load_task(domain: str | Path, problem: str | Path, use_cache: bool = True) -> Task:
    """Load a grounded task from a domain file and a problem file."""
    return load_task_with_report(domain, problem, use_cache)[0]
