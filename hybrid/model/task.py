"""The grounded task: atoms and operators as bitmasks, shared by every later stage.

A state is a Python ``int`` whose bit ``i`` says whether ``task.atoms[i]`` holds. An operator has
one or more precondition clauses (a disjunction; each clause a pair of masks: atoms that must hold,
atoms that must not), add and delete masks, and conditional effects. Applying an operator evaluates
every condition in the state before the step, then deletes and adds (an atom both deleted and added
ends up true, as PDDL says). Derived atoms (``task.derived_atoms``) are not changed by operators:
after every step they are computed again from the other atoms by the task's axioms
(:meth:`Task.derive`, see :mod:`hybrid.model.axioms`); a task without axioms has none. The planner (:mod:`hybrid.planning.planner`), the simulator (:mod:`hybrid.sim`),
the environment (:mod:`hybrid.env`) and the comparator all take this same object.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field, fields, is_dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True, slots=True)
class Atom:
    """A ground atom such as ``(on kettle sink)``."""

    predicate: str
    args: tuple[str, ...]

    def __str__(self) -> str:
        return f"({' '.join((self.predicate, *self.args))})"


def set_bits(mask: int) -> list[int]:
    """The indices of the bits set in ``mask``, lowest first (the atoms of a state, say)."""
    out = []
    while mask:
        low = mask & -mask
        out.append(low.bit_length() - 1)
        mask ^= low
    return out


def parse_atom(text: str) -> Atom:
    """``"(on kettle sink)"`` -> ``Atom("on", ("kettle", "sink"))``."""
    parts = text.strip().strip("()").lower().split()
    if not parts:
        raise ValueError(f"not an atom: {text!r}")
    return Atom(parts[0], tuple(parts[1:]))


@dataclass(frozen=True, slots=True)
class ConditionalEffect:
    """When every atom of ``condition_true`` holds and none of ``condition_false``: add and delete."""

    condition_true: int
    condition_false: int
    add: int
    delete: int


@dataclass(frozen=True, slots=True)
class Operator:
    """A ground action. ``preconditions`` is a disjunction of (must-hold, must-not-hold) mask pairs;
    ``cost`` its action cost (1 unless the files give action costs)."""

    schema: str
    args: tuple[str, ...]
    preconditions: tuple[tuple[int, int], ...]
    add: int
    delete: int
    conditional: tuple[ConditionalEffect, ...] = ()
    cost: int = 1

    def __post_init__(self) -> None:
        if not self.preconditions:
            raise ValueError(f"operator {self.name} has no precondition clause (it could never apply)")

    @property
    def name(self) -> str:
        return f"({' '.join((self.schema, *self.args))})"

    def applicable(self, state: int) -> bool:
        return any(state & pos == pos and not state & neg for pos, neg in self.preconditions)

    def apply(self, state: int) -> int:
        """The successor state; assumes the operator is applicable."""
        add, delete = self.add, self.delete
        for effect in self.conditional:
            if state & effect.condition_true == effect.condition_true and not state & effect.condition_false:
                add |= effect.add
                delete |= effect.delete
        return (state & ~delete) | add


@dataclass(frozen=True, slots=True)
class Axiom:
    """A ground axiom: derived atom ``atom`` (an index) holds when every atom of ``condition_true``
    holds and none of ``condition_false``; strata are evaluated in increasing ``stratum``."""

    atom: int
    condition_true: int
    condition_false: int
    stratum: int = 0


@dataclass(frozen=True, slots=True)
class Parameter:
    name: str
    type: str


@dataclass(frozen=True, slots=True)
class SchemaInfo:
    """An action schema's signature: what the factored action groups are built from."""

    name: str
    parameters: tuple[Parameter, ...]


@dataclass(frozen=True)
class Task:
    """A grounded planning task. Frozen; passes return new objects.

    ``goal`` is a disjunction of (must-hold, must-not-hold) mask pairs, like a precondition; an
    empty tuple means the goal can never hold (it needs a statically false fact).
    """

    domain_name: str
    problem_name: str
    requirements: tuple[str, ...]
    features: tuple[str, ...]
    types: tuple[tuple[str, str | None], ...]
    objects: tuple[tuple[str, str], ...]
    predicates: tuple[tuple[str, tuple[str, ...]], ...]
    static_predicates: tuple[str, ...]
    schemas: tuple[SchemaInfo, ...]
    atoms: tuple[Atom, ...]
    operators: tuple[Operator, ...]
    initial_state: int
    goal: tuple[tuple[int, int], ...]
    source: dict = field(default_factory=dict, compare=False)
    # derived predicates: the ground axioms and the mask of derived atoms (empty: none)
    axioms: tuple[Axiom, ...] = ()
    derived_atoms: int = 0

    def __post_init__(self) -> None:
        limit = 1 << len(self.atoms)
        if self.initial_state >= limit:
            raise ValueError("initial state names atoms beyond the atom list")
        for op in self.operators:
            for pos, neg in op.preconditions:
                if pos & neg:
                    raise ValueError(f"operator {op.name} has a contradictory precondition clause")
        if self.derived_atoms:
            for op in self.operators:
                if (op.add | op.delete) & self.derived_atoms:
                    raise ValueError(f"operator {op.name} changes a derived atom")
        for axiom in self.axioms:
            if not self.derived_atoms >> axiom.atom & 1:
                raise ValueError(f"an axiom derives {self.atoms[axiom.atom]}, which is not a derived atom")

    # -- lookups ------------------------------------------------------------------------------
    @cached_property
    def atom_index(self) -> dict[Atom, int]:
        return {atom: i for i, atom in enumerate(self.atoms)}

    @cached_property
    def atom_names(self) -> tuple[str, ...]:
        return tuple(str(a) for a in self.atoms)

    @cached_property
    def operator_index(self) -> dict[tuple[str, tuple[str, ...]], int]:
        return {(op.schema, op.args): i for i, op in enumerate(self.operators)}

    @cached_property
    def objects_of_type(self) -> dict[str, tuple[str, ...]]:
        """Every type mapped to its objects, subtypes included, in object order."""
        from hybrid.model.lifted import objects_by_type

        return objects_by_type(self.types, self.objects)

    def is_subtype(self, sub: str, sup: str) -> bool:
        from hybrid.model.lifted import is_subtype

        return is_subtype(self.types, sub, sup)

    # -- derived predicates -----------------------------------------------------------------------
    @cached_property
    def axiom_evaluator(self):
        """The evaluator :meth:`derive` uses (it holds no reference to the task, so a cache may keep
        it without keeping the task alive)."""
        from hybrid.model.axioms import AxiomEvaluator

        return AxiomEvaluator(self.axioms, self.derived_atoms)

    def derive(self, state: int) -> int:
        """``state`` with its derived atoms computed again from its other atoms (the axioms' least
        fixpoint, stratum by stratum); ``state`` itself on a task without axioms."""
        if not self.axioms and not self.derived_atoms:
            return state
        return self.axiom_evaluator(state)

    # -- action costs ---------------------------------------------------------------------------
    @cached_property
    def operator_costs(self) -> np.ndarray:
        """Every operator's cost, as a read-only ``int64`` array in operator order (all 1 unless
        the files give action costs under ``(:metric minimize (total-cost))``)."""
        costs = np.fromiter((op.cost for op in self.operators), dtype=np.int64, count=len(self.operators))
        costs.flags.writeable = False
        return costs

    @cached_property
    def unit_costs(self) -> bool:
        """Whether every operator costs 1: a plan's cost is its length (breadth-first search is
        optimal, and the searches take their unit-cost paths)."""
        return all(op.cost == 1 for op in self.operators)

    @cached_property
    def uniform_costs(self) -> bool:
        """Whether every operator costs the same positive amount: shortest plans are cheapest."""
        costs = {op.cost for op in self.operators}
        return len(costs) <= 1 and 0 not in costs

    def plan_cost(self, plan) -> int:
        """The cost of a sequence of operator indices: the sum of their costs."""
        operators = self.operators
        return sum(operators[op].cost for op in plan)

    @cached_property
    def goal_atoms(self) -> int:
        """Mask of the atoms the goal asks to hold (all clauses together)."""
        mask = 0
        for pos, _ in self.goal:
            mask |= pos
        return mask

    @property
    def name(self) -> str:
        return f"{self.domain_name}/{self.problem_name}"

    # -- states -------------------------------------------------------------------------------
    def goal_reached(self, state: int) -> bool:
        return any(state & pos == pos and not state & neg for pos, neg in self.goal)

    def state_atoms(self, state: int) -> list[Atom]:
        out, index = [], 0
        while state:
            if state & 1:
                out.append(self.atoms[index])
            state >>= 1
            index += 1
        return out

    def describe(self, state: int) -> list[str]:
        """A state as readable atoms: ``['(near robot sink)', '(on kettle sink)']``."""
        return [str(a) for a in self.state_atoms(state)]

    def state_from_atoms(self, atoms) -> int:
        """A state from atoms given as :class:`Atom`, ``"(on a b)"`` strings or (predicate, args) pairs."""
        state = 0
        for atom in atoms:
            if not isinstance(atom, Atom):
                atom = parse_atom(atom) if isinstance(atom, str) else Atom(atom[0], tuple(atom[1]))
            if atom not in self.atom_index:
                raise KeyError(
                    f"{atom} is not an atom of {self.name} (static facts and unreachable atoms "
                    f"are not part of the state)"
                )
            state |= 1 << self.atom_index[atom]
        return state

    def operator(self, name: str) -> int:
        """The index of an operator given as ``"(keep kettle stovefire2 on)"`` or ``"keep kettle stovefire2 on"``."""
        parts = name.strip().strip("()").split()
        key = (parts[0].lower(), tuple(p.lower() for p in parts[1:])) if parts else ("", ())
        if key not in self.operator_index:
            raise KeyError(f"no ground operator {name!r} in {self.name}")
        return self.operator_index[key]

    def summary(self) -> dict:
        return {
            "domain": self.domain_name,
            "problem": self.problem_name,
            "atoms": len(self.atoms),
            "operators": len(self.operators),
            "objects": len(self.objects),
            "schemas": len(self.schemas),
            "requirements": list(self.requirements),
            "features": list(self.features),
            **(
                {"derived_atoms": self.derived_atoms.bit_count(), "axioms": len(self.axioms)}
                if self.axioms
                else {}
            ),
            **(
                {}
                if self.unit_costs
                else {"cost_range": [int(self.operator_costs.min()), int(self.operator_costs.max())]}
            ),
        }


def memory_footprint(value, seen: set[int] | None = None) -> int:
    """Bytes held by ``value`` and everything it refers to, each object counted once.

    For a :class:`Task`: its fields (atoms, operators and their masks, names, axioms), not its
    cached lookups nor its simulator (``simulator_of(task).memory_footprint()`` gives those tables).
    numpy arrays count their data. ``seen`` (object ids) lets several calls share objects.
    """
    seen = set() if seen is None else seen
    total = 0
    stack = [value]
    while stack:
        item = stack.pop()
        if id(item) in seen:
            continue
        seen.add(id(item))
        total += sys.getsizeof(item)  # a numpy array that owns its data counts the data too
        if isinstance(item, (str, int, float, bool, bytes)) or item is None:
            continue
        if isinstance(item, (tuple, list, set, frozenset)):
            stack.extend(item)
        elif isinstance(item, dict):
            stack.extend(item.keys())
            stack.extend(item.values())
        elif isinstance(item, Task) or is_dataclass(item):
            stack.extend(getattr(item, f.name) for f in fields(item))
    return total
