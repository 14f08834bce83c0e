"""Generated tasks for tests and benchmarks: blocksworld and gripper problems of any size (PDDL text),
and random grounded tasks (:func:`random_task`) for checking the heuristics and searches.

Deterministic: the same size (and seed) always gives the same text or task. Blocksworld is the domain
shipped in ``domains/blocksworld``; gripper is the IPC 1998 domain with types (the one in
``domains/gripper`` also forbids moving to the same room with an equality, which pyperplan cannot
read; moving in place changes nothing, so optimal plans are the same).
"""

from __future__ import annotations

import itertools
import random
from pathlib import Path

from hybrid.model.task import Atom, ConditionalEffect, Operator, SchemaInfo, Task

DOMAINS = Path(__file__).resolve().parent.parent.parent / "domains"


def blocksworld_domain() -> str:
    return (DOMAINS / "blocksworld" / "domain.pddl").read_text(encoding="utf-8")


GRIPPER_DOMAIN = """; Gripper (IPC 1998) with types: a robot with two grippers carries balls between rooms.
(define (domain gripper)
  (:requirements :strips :typing)
  (:types room ball gripper)
  (:predicates (at-robby ?r - room) (at ?b - ball ?r - room) (free ?g - gripper) (carry ?b - ball ?g - gripper))
  (:action move
    :parameters (?from - room ?to - room)
    :precondition (at-robby ?from)
    :effect (and (at-robby ?to) (not (at-robby ?from))))
  (:action pick
    :parameters (?b - ball ?r - room ?g - gripper)
    :precondition (and (at ?b ?r) (at-robby ?r) (free ?g))
    :effect (and (carry ?b ?g) (not (at ?b ?r)) (not (free ?g))))
  (:action drop
    :parameters (?b - ball ?r - room ?g - gripper)
    :precondition (and (carry ?b ?g) (at-robby ?r))
    :effect (and (at ?b ?r) (free ?g) (not (carry ?b ?g)))))
"""


def gripper_domain() -> str:
    return GRIPPER_DOMAIN


def _towers(blocks: list[str], rng: random.Random) -> list[list[str]]:
    order = list(blocks)
    rng.shuffle(order)
    towers: list[list[str]] = []
    for block in order:
        if towers and rng.random() < 0.6:
            towers[rng.randrange(len(towers))].append(block)
        else:
            towers.append([block])
    return towers


def _tower_facts(towers: list[list[str]]) -> list[str]:
    facts = []
    for tower in towers:
        facts.append(f"(ontable {tower[0]})")
        facts.extend(f"(on {upper} {lower})" for lower, upper in itertools.pairwise(tower))
        facts.append(f"(clear {tower[-1]})")
    return facts


def blocksworld_problem(n: int, seed: int = 0) -> str:
    """``n`` blocks in random towers, to be rearranged into other random towers."""
    rng = random.Random(seed)
    blocks = [f"b{i}" for i in range(1, n + 1)]
    init = [*_tower_facts(_towers(blocks, rng)), "(handempty)"]
    goal = [f for f in _tower_facts(_towers(blocks, rng)) if f.startswith("(on ")]
    if not goal:
        goal = [f"(on {blocks[0]} {blocks[-1]})"] if n > 1 else [f"(clear {blocks[0]})"]
    return (
        f"(define (problem blocks-{n}) (:domain blocksworld)\n"
        f"  (:objects {' '.join(blocks)} - block)\n"
        f"  (:init {' '.join(init)})\n"
        f"  (:goal (and {' '.join(goal)})))\n"
    )


def gripper_problem(n: int) -> str:
    """``n`` balls in room a, to be carried to room b with two grippers."""
    balls = [f"ball{i}" for i in range(1, n + 1)]
    init = ["(at-robby rooma)", "(free left)", "(free right)", *(f"(at {b} rooma)" for b in balls)]
    goal = [f"(at {b} roomb)" for b in balls]
    return (
        f"(define (problem gripper-{n}) (:domain gripper)\n"
        f"  (:objects rooma roomb - room {' '.join(balls)} - ball left right - gripper)\n"
        f"  (:init {' '.join(init)})\n"
        f"  (:goal (and {' '.join(goal)})))\n"
    )


def write_problem(folder: Path, family: str, n: int) -> tuple[Path, Path]:
    """Write ``family`` ("blocksworld" or "gripper") of size ``n`` into ``folder``; (domain, problem)."""
    if family == "blocksworld":
        domain_text, problem_text = blocksworld_domain(), blocksworld_problem(n)
    elif family == "gripper":
        domain_text, problem_text = gripper_domain(), gripper_problem(n)
    else:
        raise ValueError(f"unknown family {family!r}: blocksworld or gripper")
    folder.mkdir(parents=True, exist_ok=True)
    domain, problem = folder / f"{family}-domain.pddl", folder / f"{family}-{n}.pddl"
    domain.write_text(domain_text, encoding="utf-8")
    problem.write_text(problem_text, encoding="utf-8")
    return domain, problem


def _random_mask(rng: random.Random, atoms: int, count: int) -> int:
    return sum(1 << a for a in rng.sample(range(atoms), min(count, atoms)))


def _random_clause(rng: random.Random, atoms: int, negative: float) -> tuple[int, int]:
    """A consistent (must-hold, must-not-hold) pair of up to 3 literals."""
    pos = neg = 0
    for a in rng.sample(range(atoms), rng.randint(0, min(3, atoms))):
        if rng.random() < negative:
            neg |= 1 << a
        else:
            pos |= 1 << a
    return pos, neg


def random_task(
    rng: random.Random,
    atoms: int = 8,
    operators: int = 10,
    negative: float = 0.2,
    conditional: float = 0.2,
    disjunctive: float = 0.1,
) -> Task:
    """A random grounded task of ``atoms`` atoms and ``operators`` operators, drawn from ``rng``.

    Operators have 0-3 precondition literals (a ``negative`` share of them negated), a second
    precondition clause with probability ``disjunctive``, 1-2 added and 0-2 deleted atoms and, with
    probability ``conditional``, a conditional effect; the goal is 1-3 atoms and sometimes a negated
    one (sometimes true at the start, sometimes unreachable). Small enough to enumerate every state, varied enough to reach
    the corners of the heuristics: negative conditions, conditional effects, disjunctions.
    """
    ops = []
    for index in range(operators):
        clauses = [_random_clause(rng, atoms, negative)]
        if rng.random() < disjunctive:
            clauses.append(_random_clause(rng, atoms, negative))
        add = _random_mask(rng, atoms, rng.randint(1, 2))
        delete = _random_mask(rng, atoms, rng.randint(0, 2)) & ~add
        effects = ()
        if rng.random() < conditional:
            condition_true, condition_false = _random_clause(rng, atoms, negative)
            effect_add = _random_mask(rng, atoms, 1)
            effect_delete = _random_mask(rng, atoms, rng.randint(0, 1)) & ~effect_add
            effects = (ConditionalEffect(condition_true, condition_false, effect_add, effect_delete),)
        ops.append(Operator(f"op{index}", (), tuple(clauses), add, delete, effects))
    goal = (_random_mask(rng, atoms, rng.randint(1, 3)), 0)
    if rng.random() < negative:
        goal = (goal[0], (1 << rng.randrange(atoms)) & ~goal[0])
    return Task(
        domain_name="random",
        problem_name=f"random-{atoms}-{operators}",
        requirements=(),
        features=(),
        types=(("object", None),),
        objects=(),
        predicates=tuple((f"p{a}", ()) for a in range(atoms)),
        static_predicates=(),
        schemas=tuple(SchemaInfo(f"op{index}", ()) for index in range(operators)),
        atoms=tuple(Atom(f"p{a}", ()) for a in range(atoms)),
        operators=tuple(ops),
        initial_state=_random_mask(rng, atoms, rng.randint(0, atoms // 3)),
        goal=(goal,),
    )
