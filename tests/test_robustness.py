"""Edges a user who drops in PDDL from elsewhere lands on: tiny tasks that crashed or answered
wrongly (issue 6, items 7 and 8), each run through the command line as a user would."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

from hybrid.cli import main
from hybrid.model import load_task

from .conftest import ROOT

# One predicate, never changed: it is static, so the task has no fluent atom and one state.
ZERO_DOMAIN = (
    "(define (domain zero) (:predicates (p)) (:action a :parameters () :precondition (p) :effect (and)))"
)
ZERO_PROBLEM = "(define (problem z) (:domain zero) (:init (p)) (:goal (p)))"

# The goal holds at the start: the optimum is 0.
START_DOMAIN = """(define (domain start) (:predicates (p) (q))
  (:action make-q :parameters () :precondition (p) :effect (q)))"""
START_PROBLEM = "(define (problem s) (:domain start) (:init (p)) (:goal (p)))"

DISJUNCTIVE_DOMAIN = """(define (domain disj)
  (:requirements :strips :negative-preconditions :disjunctive-preconditions)
  (:predicates (a) (b) (x))
  (:action get-a :parameters () :precondition (x) :effect (and (a) (not (x))))
  (:action get-b :parameters () :precondition (and) :effect (b)))"""
DISJUNCTIVE_PROBLEM = "(define (problem d) (:domain disj) (:init (x)) (:goal (and (or (a) (b)) (not (x)))))"
CONTRADICTORY_PROBLEM = "(define (problem c) (:domain disj) (:init (x)) (:goal (and (a) (not (a)))))"

TYPED_DOMAIN = """(define (domain typed) (:types item box)
  (:predicates (in ?i - item ?b - box) (free ?i - item))
  (:action pack :parameters (?i - item ?b - box) :precondition (free ?i) :effect (and (in ?i ?b) (not (free ?i)))))"""
TYPED_PROBLEM = """(define (problem t) (:domain typed) (:objects cup - item crate - box)
  (:init (free cup)) (:goal (in cup crate)))"""


def _write(folder: Path, name: str, text: str) -> str:
    path = folder / name
    path.write_text(text)
    return str(path)


def _run(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_zero_atom_task_plans_compares_and_refuses_replay_clearly(capsys, tmp_path):
    domain, problem = _write(tmp_path, "d.pddl", ZERO_DOMAIN), _write(tmp_path, "p.pddl", ZERO_PROBLEM)
    plan = _write(tmp_path, "a.plan", "(a)\n")
    assert len(load_task(domain, problem).atoms) == 0
    code, out, err = _run(capsys, "replay", domain, problem, plan)
    assert code == 6 and "has no fluent atom" in err and "Traceback" not in err
    code, out, _ = _run(capsys, "replay", domain, problem, plan, "--json")
    assert code == 6 and json.loads(out)["error"] == "unsupported"
    code, out, _ = _run(capsys, "plan", domain, problem)
    assert code == 0 and "; 0 steps, optimal" in out
    code, out, _ = _run(capsys, "compare", domain, problem, plan)
    assert code == 0 and "optimal: no (length 1, optimum 0)" in out
    code, out, _ = _run(capsys, "explore", domain, problem)
    assert code == 0 and "1 reachable state, 1 transition, 1 goal state" in out


@pytest.mark.parametrize(
    ("plan_text", "verdict"),
    [("", "optimal: yes (length 0, optimum 0)"), ("(make-q)\n", "optimal: no (length 1, optimum 0)")],
)
def test_compare_when_the_optimum_is_zero(capsys, tmp_path, plan_text, verdict):
    domain, problem = _write(tmp_path, "d.pddl", START_DOMAIN), _write(tmp_path, "p.pddl", START_PROBLEM)
    plan = _write(tmp_path, "x.plan", plan_text)
    code, out, err = _run(capsys, "compare", domain, problem, plan)
    assert code == 0 and verdict in out, err
    code, out, _ = _run(capsys, "compare", domain, problem, plan, "--json")
    data = json.loads(out)
    assert data["optimal_length"] == 0 and data["length_ratio"] is None


def test_contradictory_goal_is_not_blamed_on_a_static_fact(capsys, tmp_path):
    domain = _write(tmp_path, "d.pddl", DISJUNCTIVE_DOMAIN)
    problem = _write(tmp_path, "p.pddl", CONTRADICTORY_PROBLEM)
    code, out, _ = _run(capsys, "compare", domain, problem, _write(tmp_path, "e.plan", ""))
    assert code == 10 and "contradicts itself" in out and "the goal needs a static fact" not in out


def test_invalid_reference_is_an_error_with_its_line(capsys, tmp_path):
    paper = (ROOT / "domains/kitchen/plans/boil-water.paper.plan").read_text()
    bad_text = paper.replace("(move_to kettle)\n", "")
    bad = _write(tmp_path, "bad.plan", bad_text)
    line = bad_text.splitlines().index("(grasp kettle)") + 1
    good = str(ROOT / "domains/kitchen/plans/boil-water.paper.plan")
    code, out, err = _run(capsys, "compare", "kitchen", "boil-water", good, "--reference", bad)
    assert code == 7 and out == ""
    assert (
        f"bad.plan:{line}:1: the reference plan is not valid: step 4 (grasp kettle) cannot be applied" in err
    )
    assert "needs (near robot kettle)" in err
    short = _write(tmp_path, "short.plan", paper.replace("(turn_stove_fire2)\n", ""))
    code, _, err = _run(capsys, "compare", "kitchen", "boil-water", good, "--reference", short)
    assert code == 7 and "the reference plan does not reach the goal: missing (state stove stovefire2)" in err


def test_type_mismatch_in_a_plan_uses_the_right_article(capsys, tmp_path):
    domain, problem = _write(tmp_path, "d.pddl", TYPED_DOMAIN), _write(tmp_path, "p.pddl", TYPED_PROBLEM)
    code, _, err = _run(capsys, "replay", domain, problem, _write(tmp_path, "x.plan", "(pack crate cup)\n"))
    assert code == 7 and "pack needs an item there" in err


def test_pyperplan_on_a_disjunctive_goal(tmp_path):
    """unified-planning's disjunction remover adds a goal action that maps back to nothing."""
    from hybrid.planning.planner import Status, execute
    from hybrid.registry import plan

    task = load_task(
        _write(tmp_path, "d.pddl", DISJUNCTIVE_DOMAIN), _write(tmp_path, "p.pddl", DISJUNCTIVE_PROBLEM)
    )
    for planner in ("pyperplan", "pyperplan-astar", "fd", "astar"):
        result = plan(task, planner)
        assert result.status is Status.SOLVED and result.length == 1, result
        assert task.goal_reached(execute(task, result.plan)[-1])


def _random_blocks_problem(n: int, seed: int) -> str:
    """A blocksworld problem with n blocks in random towers, to a random goal of towers."""
    import random

    rng = random.Random(seed)
    names = [f"b{i}" for i in range(n)]

    def towers() -> tuple[list[list[str]], list[str]]:
        order = rng.sample(names, n)
        stacks: list[list[str]] = []
        for block in order:
            if stacks and rng.random() < 0.6:
                stacks[rng.randrange(len(stacks))].append(block)
            else:
                stacks.append([block])
        facts = [f"(ontable {s[0]})" for s in stacks]
        facts += [f"(on {s[i + 1]} {s[i]})" for s in stacks for i in range(len(s) - 1)]
        return stacks, facts

    stacks, init = towers()
    init += [f"(clear {s[-1]})" for s in stacks] + ["(handempty)"]
    _, goal = towers()
    return (
        f"(define (problem random-{n}) (:domain blocksworld) (:objects {' '.join(names)} - block)"
        f" (:init {' '.join(init)}) (:goal (and {' '.join(goal)})))"
    )


def test_time_limit_holds_within_a_second(tmp_path):
    """A limit of 1.5 s ends every planner by 2.5 s (it ended 5.7 s late with 60 s)."""
    import time

    from baselines import BASELINES
    from hybrid.model.parse import parse_files
    from hybrid.planning.planner import PLANNERS, Limits, Status

    domain = ROOT / "domains/blocksworld/domain.pddl"
    problem = _write(tmp_path, "p.pddl", _random_blocks_problem(40, seed=1))
    task = load_task(domain, problem)
    parsed = parse_files(domain, problem)
    assert parsed.up_problem is not None  # read once, as a caller that plans many times would have it
    limits = Limits(nodes=None, seconds=1.5)
    runs = {name: lambda p=p: p(task, limits) for name, p in PLANNERS.items()}
    runs |= {name: lambda p=p: p(task, limits, parsed=parsed) for name, p in BASELINES.items()}
    for name, run in runs.items():
        began = time.perf_counter()
        result = run()
        elapsed = time.perf_counter() - began
        assert result.status is Status.LIMIT, (name, result)
        assert elapsed < limits.seconds + 1.0, (name, elapsed)


def test_readme_python_examples_run(tmp_path, monkeypatch, capsys):
    """The README's Python blocks, the policy-to-verdict one included, run as written."""
    import re

    (tmp_path / "domains").symlink_to(ROOT / "domains")
    monkeypatch.chdir(tmp_path)
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert len(blocks) >= 2
    exec(compile("\n".join(blocks), "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert out.startswith("valid: yes") and "optimum 8" in out
    assert (tmp_path / "policy.plan").read_text().count("\n") >= 8


def test_time_limit_holds_inside_one_long_step(monkeypatch):
    """One heuristic call longer than the limit (LM-cut on 100,000 operators takes seconds) is cut
    short too: the search's clock checks fall between calls, the alarm inside one."""
    import time

    from hybrid.planning import heuristics
    from hybrid.planning.planner import Limits, Status, astar

    def slow(task):
        def h(state):
            time.sleep(5)
            return 0

        return h

    monkeypatch.setitem(heuristics.HEURISTICS, "slow", slow)
    task = load_task(
        ROOT / "domains/blocksworld/domain.pddl", ROOT / "domains/blocksworld/problems/sussman.pddl"
    )
    began = time.perf_counter()
    result = astar(task, Limits(seconds=0.5), heuristic="slow")
    elapsed = time.perf_counter() - began
    assert result.status is Status.LIMIT and result.planner == "astar(slow)", result
    assert elapsed < 1.5 and "time limit" in result.message
    assert signal.getsignal(signal.SIGALRM) == signal.SIG_DFL  # the caller's handler is back
    assert astar(task, Limits(seconds=0.5)).length == 6  # and the next search is not disturbed


def test_the_time_limit_alarm_rings_again_when_its_first_ring_is_swallowed():
    """A ring raised inside a __del__ that the garbage collector runs is lost (Python only prints
    it); the alarm then rings again, so the search is still stopped."""
    import time

    from hybrid.planning.planner import ALARM_GRACE, _alarm, _TimeUp

    rings = 0
    began = time.perf_counter()
    with pytest.raises(_TimeUp), _alarm(0.0):
        while time.perf_counter() - began < 5:
            try:
                while True:
                    pass
            except _TimeUp:
                rings += 1
                if rings > 1:
                    raise
    assert rings == 2 and time.perf_counter() - began < 3 * ALARM_GRACE + 1
