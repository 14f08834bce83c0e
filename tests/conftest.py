"""Shared fixtures: the project's domains, the ../shared IPC cases (skipped when absent), random
blocksworld problems for the general policy's tests."""

from __future__ import annotations

import csv
import os
import tempfile
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOMAINS = ROOT / "domains"
SHARED = ROOT.parent / "shared"
IPC = SHARED / "data" / "ipc"
VEIL = SHARED / "data" / "veil500"

# Tests never touch the user's cache: one fresh folder per test session.
os.environ["HYBRID_CACHE_DIR"] = tempfile.mkdtemp(prefix="hybrid-test-cache-")

KITCHEN_PROBLEMS = ["boil-water", "make-ramen", "make-affogato", "clean-kitchen", "make-breakfast"]


def project_problems() -> list[tuple[str, str]]:
    """(domain, problem) for every problem under domains/."""
    out = []
    for folder in sorted(DOMAINS.iterdir()):
        if (folder / "domain.pddl").is_file():
            for problem in sorted((folder / "problems").glob("*.pddl")):
                out.append((folder.name, problem.stem))
    return out


def ipc_cases() -> list[dict]:
    table = IPC / "cases.tsv"
    if not table.is_file():
        return []
    with open(table, encoding="utf-8") as handle:
        return list(csv.DictReader(handle, delimiter="\t"))


def ipc_params():
    cases = ipc_cases()
    if not cases:
        return [
            pytest.param(
                None, marks=pytest.mark.skip(reason=f"IPC cases not found at {IPC} (../shared/data/ipc)")
            )
        ]
    return [pytest.param(case, id=case["id"]) for case in cases]


def ipc_paths(case: dict) -> tuple[Path, Path]:
    return IPC / case["domain"], IPC / case["problem"]


def project_paths(domain: str, problem: str) -> tuple[Path, Path]:
    return DOMAINS / domain / "domain.pddl", DOMAINS / domain / "problems" / f"{problem}.pddl"


@pytest.fixture(scope="session")
def kitchen_paths():
    return project_paths("kitchen", "boil-water")


@pytest.fixture(scope="session")
def boil_water():
    from hybrid.model import load_task

    return load_task(*project_paths("kitchen", "boil-water"))


# The room agents' tests (tests/test_rooms*.py): the smallest network that trains, the kitchen's goals.
TINY_ROOM_AGENT = {"steps": 3, "layers": 2, "width": 8, "batch_size": 4}


@pytest.fixture(scope="session")
def kitchen_goals():
    """The kitchen's objectives as room goals (hybrid.general.rooms.objective_goals)."""
    from hybrid.general.rooms import objective_goals

    return objective_goals("kitchen")


def by_name(goals, name: str):
    """The goal of ``goals`` called ``name``."""
    return next(g for g in goals if g.name == name)


LOCK_DOMAIN = """(define (domain lock) (:predicates (p) (q) (r))
  (:action set-p :parameters () :precondition (r) :effect (and (p) (not (q))))
  (:action set-q :parameters () :precondition (r) :effect (and (q) (not (p)))))"""
LOCK_PROBLEM = "(define (problem both) (:domain lock) (:init (r)) (:goal (and (p) (q))))"


def write_lock_task(folder: Path) -> tuple[Path, Path]:
    """A task whose goal has a relaxed plan but no real one (p and q exclude each other)."""
    domain, problem = folder / "lock-domain.pddl", folder / "lock-problem.pddl"
    domain.write_text(LOCK_DOMAIN)
    problem.write_text(LOCK_PROBLEM)
    return domain, problem


def wait_for(predicate, timeout: float, what: str) -> None:
    """Poll ``predicate`` every 0.1 s until it holds; fail the test after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.1)


@pytest.fixture(scope="module")
def blocks(tmp_path_factory) -> Path:
    """Random blocksworld problems: train-3-*, train-4-*, test6/ (six blocks) and valid/ (five)."""
    from hybrid.testing.generators import blocksworld_domain, blocksworld_problem

    folder = tmp_path_factory.mktemp("blocks")
    (folder / "domain.pddl").write_text(blocksworld_domain())
    for n in (3, 4):
        for seed in range(3):
            (folder / f"train-{n}-{seed}.pddl").write_text(blocksworld_problem(n, seed=100 + seed))
    for name, prefix, n, first, count in (("test6", "p", 6, 1000, 5), ("valid", "v", 5, 2000, 3)):
        (folder / name).mkdir()
        for seed in range(count):
            (folder / name / f"{prefix}{seed}.pddl").write_text(blocksworld_problem(n, seed=first + seed))
    return folder
