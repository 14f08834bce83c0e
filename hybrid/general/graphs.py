"""States of any problem of a domain as relational graphs: the input of the general network.

A domain fixes a :class:`Vocabulary`: its relations and its action schemas. Every predicate ``p``
gives three relations: ``p`` (the atom holds in the state; static facts of the problem included),
``p@goal`` (the goal asks for the atom and it does not hold yet) and ``p@done`` (the goal asks for it
and it holds), so the goal is an input of the network, not a constant of its weights. Every type
``t`` of an object is a unary relation ``type:t``. Nothing in the vocabulary depends on a problem's
objects, so one network reads every problem of the domain, whatever its size.

:class:`ProblemGraphs` holds what one grounded :class:`~hybrid.model.task.Task` needs to turn a
state (a Python int of atom bits, as everywhere in hybrid) into facts over object indices, and its
ground operators into (schema, argument indices). :func:`batch_graphs` concatenates any number of
(problem, state) pairs into one :class:`GraphBatch`, objects numbered across the batch, facts grouped
by relation, as the network's message passing (``index_add``/``scatter_reduce``) takes them. The
batch also holds, once, what the network's fast path indexes with: per arity, the facts of all
relations of that arity in one block (``arity_args``) and where each relation's facts lie in it
(``arity_segments``), so a round gathers and scatters once per arity, not once per relation.
Negative goal literals are not encoded (none of the benchmark domains has them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hybrid.errors import UsageError, read_text
from hybrid.model.task import Task, set_bits

if TYPE_CHECKING:  # torch is imported where a batch is made, so a frozen network runs without it
    import torch

ROOT_TYPE = "object"


@dataclass(frozen=True)
class Vocabulary:
    """The relations (name, arity) and action schemas (name, arity) of one domain, in a fixed order."""

    domain: str
    relations: tuple[tuple[str, int], ...]
    schemas: tuple[tuple[str, int], ...]

    @classmethod
    def of(cls, task: Task) -> Vocabulary:
        relations: list[tuple[str, int]] = []
        for name, parameter_types in task.predicates:
            arity = len(parameter_types)
            relations += [(name, arity), (f"{name}@goal", arity), (f"{name}@done", arity)]
        relations += [(f"type:{name}", 1) for name, _ in task.types if name != ROOT_TYPE]
        schemas = tuple((schema.name, len(schema.parameters)) for schema in task.schemas)
        return cls(task.domain_name, tuple(relations), schemas)

    @property
    def relation_index(self) -> dict[str, int]:
        return {name: i for i, (name, _) in enumerate(self.relations)}

    @property
    def schema_index(self) -> dict[str, int]:
        return {name: i for i, (name, _) in enumerate(self.schemas)}

    @property
    def max_arity(self) -> int:
        return max([1, *(a for _, a in self.relations), *(a for _, a in self.schemas)])

    def to_dict(self) -> dict:
        return {
            "domain": self.domain,
            "relations": [list(r) for r in self.relations],
            "schemas": [list(s) for s in self.schemas],
        }

    @classmethod
    def from_dict(cls, data: dict) -> Vocabulary:
        return cls(
            data["domain"],
            tuple((name, int(arity)) for name, arity in data["relations"]),
            tuple((name, int(arity)) for name, arity in data["schemas"]),
        )

    def check(self, task: Task, where: str) -> None:
        """Refuse a task of another domain (its predicates or schemas are not this vocabulary's)."""
        other = Vocabulary.of(task)
        if other.relations != self.relations or other.schemas != self.schemas:
            raise UsageError(
                f"{where}: problem {task.problem_name} is not of the domain the policy was trained on "
                f"({task.domain_name} against {self.domain}: predicates, types or action schemas differ)",
                hint="check a policy on problems of its own domain (the run folder keeps domain.pddl)",
            )


def static_facts(task: Task) -> list[tuple[str, tuple[str, ...]]]:
    """The problem's facts of static predicates (folded away by the grounder, so not in the task's
    atoms): read again from the problem file with hybrid's own reader."""
    if not task.static_predicates:
        return []
    from hybrid.model.parse import parse_texts

    domain, problem = task.source.get("domain"), task.source.get("problem")
    if not domain or not problem:
        raise UsageError(f"{task.name} has static predicates but no source files to read their facts from")
    parsed = parse_texts(read_text(domain, "domain"), read_text(problem, "problem"), domain, problem)
    static = set(task.static_predicates)
    return sorted((pred, args) for pred, args in parsed.lifted.init if pred in static)


class ProblemGraphs:
    """One task's tables: object indices, each atom's relation and arguments, the goal's atoms, each
    operator's schema and arguments, and the facts that hold in every state (static facts, types)."""

    def __init__(self, task: Task, vocabulary: Vocabulary):
        self.task = task
        self.vocabulary = vocabulary
        width = vocabulary.max_arity
        self.object_names = tuple(name for name, _ in task.objects)
        self.n_objects = len(self.object_names)
        index = {name: i for i, name in enumerate(self.object_names)}
        relation = vocabulary.relation_index
        n_atoms = len(task.atoms)
        self.n_atoms = n_atoms
        self.atom_relation = np.array([relation[a.predicate] for a in task.atoms], dtype=np.int64)
        self.atom_args = np.full((n_atoms, width), -1, dtype=np.int64)
        for i, atom in enumerate(task.atoms):
            self.atom_args[i, : len(atom.args)] = [index[o] for o in atom.args]
        goal = set_bits(task.goal_atoms)
        self.goal_atoms = np.array(goal, dtype=np.int64)
        self.goal_pending = np.array(
            [relation[f"{task.atoms[g].predicate}@goal"] for g in goal], dtype=np.int64
        )
        self.goal_done = np.array([relation[f"{task.atoms[g].predicate}@done"] for g in goal], dtype=np.int64)
        # facts of every state: static facts and object types
        fixed_relations, fixed_args = [], []
        for pred, args in static_facts(task):
            row = np.full(width, -1, dtype=np.int64)
            row[: len(args)] = [index[o] for o in args]
            fixed_relations.append(relation[pred])
            fixed_args.append(row)
        types = dict(task.types)
        for name, own_type in task.objects:
            current: str | None = own_type
            while current is not None and current != ROOT_TYPE:
                row = np.full(width, -1, dtype=np.int64)
                row[0] = index[name]
                fixed_relations.append(relation[f"type:{current}"])
                fixed_args.append(row)
                current = types.get(current)
        self.fixed_relation = np.array(fixed_relations, dtype=np.int64)
        self.fixed_args = np.array(fixed_args, dtype=np.int64).reshape(-1, width)
        schema = vocabulary.schema_index
        self.operator_schema = np.array([schema[op.schema] for op in task.operators], dtype=np.int64)
        self.operator_args = np.full((len(task.operators), width), -1, dtype=np.int64)
        for i, op in enumerate(task.operators):
            self.operator_args[i, : len(op.args)] = [index[o] for o in op.args]
        self._bytes = (n_atoms + 7) // 8

    def true_atoms(self, state: int) -> np.ndarray:
        """The indices of the atoms that hold in ``state``."""
        raw = np.frombuffer(state.to_bytes(max(1, self._bytes), "little"), dtype=np.uint8)
        return np.flatnonzero(np.unpackbits(raw, bitorder="little")[: self.n_atoms])

    def facts(self, state: int) -> tuple[np.ndarray, np.ndarray]:
        """The state's facts, goal facts and fixed facts: (relation ids, argument rows)."""
        true = self.true_atoms(state)
        holds = np.zeros(self.n_atoms, dtype=bool)
        holds[true] = True
        goal_relation = np.where(holds[self.goal_atoms], self.goal_done, self.goal_pending)
        relations = np.concatenate([self.atom_relation[true], goal_relation, self.fixed_relation])
        args = np.concatenate([self.atom_args[true], self.atom_args[self.goal_atoms], self.fixed_args])
        return relations, args


@dataclass
class GraphBatch:
    """Several (problem, state) graphs as one: objects numbered across the batch.

    ``relation_args[r]``: the (facts, arity) object indices of relation r's facts (None: none);
    ``nullary_relation``/``nullary_graph``: the facts of arity 0 and the graph each belongs to;
    ``graph_of_object``: each object's graph; ``object_offset``: each graph's first object.
    ``arity_args[k]``: the (facts, k) object indices of all relations of arity k, relation by
    relation; ``arity_segments[k]``: (relation id, first row, end row) of each relation there."""

    n_graphs: int
    n_objects: int
    graph_of_object: torch.Tensor
    object_offset: np.ndarray
    relation_args: list[torch.Tensor | None]
    nullary_relation: torch.Tensor
    nullary_graph: torch.Tensor
    arity_args: dict[int, torch.Tensor] = field(default_factory=dict)
    arity_segments: dict[int, list[tuple[int, int, int]]] = field(default_factory=dict)


def by_arity(relation_args: list[torch.Tensor | None], vocabulary: Vocabulary):
    """Per arity: the facts of its relations in one block, and each relation's rows in it."""
    import torch

    blocks: dict[int, list[torch.Tensor]] = {}
    segments: dict[int, list[tuple[int, int, int]]] = {}
    for r, (_, arity) in enumerate(vocabulary.relations):
        args = relation_args[r]
        if args is None:
            continue
        start = sum(len(block) for block in blocks.get(arity, []))
        blocks.setdefault(arity, []).append(args)
        segments.setdefault(arity, []).append((r, start, start + len(args)))
    return {arity: torch.cat(parts) for arity, parts in blocks.items()}, segments


def gathered_facts(items: list) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The facts of the states ``items`` gives ((ProblemGraphs, state) pairs), objects numbered
    across the batch: each graph's object count, and every fact's relation, arguments (-1 past its
    arity) and graph, sorted by relation (stable). Plain numpy: the torch batch and the frozen
    network's forward pass both start from it."""
    sizes = np.array([graphs.n_objects for graphs, _ in items], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    relations, args, owners = [], [], []
    for g, (graphs, state) in enumerate(items):
        rel, arg = graphs.facts(state)
        relations.append(rel)
        args.append(np.where(arg >= 0, arg + offsets[g], -1))
        owners.append(np.full(len(rel), g, dtype=np.int64))
    relation, arg, owner = np.concatenate(relations), np.concatenate(args), np.concatenate(owners)
    order = np.argsort(relation, kind="stable")
    return sizes, relation[order], arg[order], owner[order]


def batch_graphs(items: list[tuple[ProblemGraphs, int]]) -> GraphBatch:
    """One batch of the states ``items`` gives, each with its problem's tables."""
    import torch

    vocabulary = items[0][0].vocabulary
    sizes, relation, arg, owner = gathered_facts(items)
    bounds = np.searchsorted(relation, np.arange(len(vocabulary.relations) + 1))
    relation_args: list[torch.Tensor | None] = []
    nullary_relation, nullary_graph = [], []
    for r, (_, arity) in enumerate(vocabulary.relations):
        lo, hi = bounds[r], bounds[r + 1]
        if hi == lo:
            relation_args.append(None)
        elif arity == 0:
            relation_args.append(None)
            nullary_relation.append(np.full(hi - lo, r, dtype=np.int64))
            nullary_graph.append(owner[lo:hi])
        else:
            relation_args.append(torch.from_numpy(np.ascontiguousarray(arg[lo:hi, :arity])))
    n_objects = int(sizes.sum())
    arity_args, arity_segments = by_arity(relation_args, vocabulary)
    return GraphBatch(
        n_graphs=len(items),
        n_objects=n_objects,
        graph_of_object=torch.from_numpy(np.repeat(np.arange(len(items)), sizes)),
        object_offset=np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64),
        relation_args=relation_args,
        nullary_relation=torch.from_numpy(np.concatenate(nullary_relation or [np.zeros(0, dtype=np.int64)])),
        nullary_graph=torch.from_numpy(np.concatenate(nullary_graph or [np.zeros(0, dtype=np.int64)])),
        arity_args=arity_args,
        arity_segments=arity_segments,
    )


def operator_inputs(
    items: list[tuple[ProblemGraphs, list[int]]], offsets: np.ndarray
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """For each graph's listed operators: (graph, schema, argument object indices across the batch)."""
    import torch

    graphs_of, schemas, args = [], [], []
    for g, (graphs, operators) in enumerate(items):
        ops = np.asarray(operators, dtype=np.int64)
        graphs_of.append(np.full(len(ops), g, dtype=np.int64))
        schemas.append(graphs.operator_schema[ops])
        arg = graphs.operator_args[ops]
        args.append(np.where(arg >= 0, arg + offsets[g], -1))
    width = items[0][0].vocabulary.max_arity
    return (
        torch.from_numpy(np.concatenate(graphs_of) if graphs_of else np.zeros(0, dtype=np.int64)),
        torch.from_numpy(np.concatenate(schemas) if schemas else np.zeros(0, dtype=np.int64)),
        torch.from_numpy(np.concatenate(args) if args else np.zeros((0, width), dtype=np.int64)),
    )


def problem_paths(items: list[str | Path]) -> list[Path]:
    """Problem files given as files or folders (a folder: its ``*.pddl`` files but ``domain.pddl``,
    sorted by name), refused when a path is missing or names no problem."""
    out: list[Path] = []
    for item in items:
        path = Path(item)
        if path.is_dir():
            found = sorted(p for p in path.glob("*.pddl") if "domain" not in p.stem.lower())
            if not found:
                raise UsageError(f"{path}: no problem files (*.pddl) in this folder")
            out += found
        elif path.is_file():
            out.append(path)
        else:
            raise UsageError(
                f"{path}: no such problem file or folder", hint="give PDDL problem files or a folder of them"
            )
    if not out:
        raise UsageError("no problems given", hint="--problems P.pddl ... or --problems DIR")
    return out
