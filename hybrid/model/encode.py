"""Encodings of a task for learners: states as bit vectors and tensors, actions as groups.

* A state (an ``int`` bitmask) becomes a numpy vector with one 0/1 entry per atom
  (:func:`state_to_vector`), or the paper's tensor (Fig. 9): predicate x argument 1 x argument 2,
  each argument axis running over the objects of the predicate's parameter type
  (:class:`TensorView`).
* An action is factored into groups (:class:`ActionGroups`): one for the schema, then one per
  parameter position. For the kitchen these are the paper's four groups: action, object1, object2,
  preposition. A schema uses the first ``1 + arity`` groups; a combination of group values that
  names no ground operator is reported as such.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from hybrid.model.task import Task

# -- bit vectors ------------------------------------------------------------------------------


def words_for(task: Task) -> int:
    """Number of 64-bit words a packed state of this task takes."""
    return max(1, (len(task.atoms) + 63) // 64)


def state_to_vector(state: int, n_atoms: int, dtype=np.int8) -> np.ndarray:
    """A state as a 0/1 vector of length ``n_atoms`` (bit i -> entry i)."""
    n_bytes = max(1, (n_atoms + 7) // 8)
    raw = np.frombuffer(state.to_bytes(n_bytes, "little"), dtype=np.uint8)
    bits = np.unpackbits(raw, bitorder="little", count=n_atoms)
    return bits.view(np.int8) if dtype is np.int8 else bits.astype(dtype)


def vector_to_state(vector: np.ndarray) -> int:
    """The inverse of :func:`state_to_vector`; any nonzero entry is a true atom."""
    bits = np.packbits(np.asarray(vector).astype(bool), bitorder="little")
    return int.from_bytes(bits.tobytes(), "little")


def pack_states(states, n_words: int) -> np.ndarray:
    """Python-int states -> a (batch, n_words) uint64 array."""
    buffer = b"".join(s.to_bytes(8 * n_words, "little") for s in states)
    return np.frombuffer(buffer, dtype=np.uint64).reshape(-1, n_words).copy()


def unpack_states(packed: np.ndarray) -> list[int]:
    """A (batch, n_words) uint64 array -> Python-int states."""
    packed = np.ascontiguousarray(packed, dtype=np.uint64)
    width = packed.shape[1] * 8
    raw = packed.tobytes()
    return [int.from_bytes(raw[i : i + width], "little") for i in range(0, len(raw), width)]


def packed_to_vectors(packed: np.ndarray, n_atoms: int, dtype=np.int8) -> np.ndarray:
    """A (batch, n_words) uint64 array -> a (batch, n_atoms) 0/1 array."""
    as_bytes = np.ascontiguousarray(packed, dtype="<u8").view(np.uint8).reshape(packed.shape[0], -1)
    return np.unpackbits(as_bytes, axis=1, bitorder="little")[:, :n_atoms].astype(dtype, copy=False)


# -- the paper's tensor -----------------------------------------------------------------------


@dataclass(frozen=True)
class TensorView:
    """Predicate x argument 1 x argument 2, as in the paper's Fig. 9.

    ``predicates`` are the task's fluent predicates; ``axes[k]`` the objects along predicate k's
    first and second argument (those of its parameter types). Needs every fluent predicate to
    have at most two parameters.
    """

    predicates: tuple[str, ...]
    axes: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...]
    shape: tuple[int, int, int]
    flat_index: np.ndarray  # atom i -> index into the flattened tensor

    @classmethod
    def of(cls, task: Task) -> TensorView:
        fluent = [(name, types) for name, types in task.predicates if name not in task.static_predicates]
        too_wide = [name for name, types in fluent if len(types) > 2]
        if too_wide:
            raise ValueError(
                f"the tensor view needs predicates of at most two arguments; "
                f"{', '.join(too_wide)} take more (use the flat bit vector instead)"
            )
        objects_of = task.objects_of_type
        axes = []
        for _, types in fluent:
            first = objects_of.get(types[0], ()) if len(types) > 0 else ("-",)
            second = objects_of.get(types[1], ()) if len(types) > 1 else ("-",)
            axes.append((first or ("-",), second or ("-",)))
        d1 = max((len(a) for a, _ in axes), default=1)
        d2 = max((len(b) for _, b in axes), default=1)
        shape = (len(fluent), d1, d2)
        position = {name: k for k, (name, _) in enumerate(fluent)}
        lookup = [({o: i for i, o in enumerate(a)}, {o: j for j, o in enumerate(b)}) for a, b in axes]
        flat = np.empty(len(task.atoms), dtype=np.int64)
        for index, atom in enumerate(task.atoms):
            k = position[atom.predicate]
            i = lookup[k][0][atom.args[0]] if len(atom.args) > 0 else 0
            j = lookup[k][1][atom.args[1]] if len(atom.args) > 1 else 0
            flat[index] = (k * d1 + i) * d2 + j
        return cls(tuple(name for name, _ in fluent), tuple(axes), shape, flat)

    def tensor(self, state: int) -> np.ndarray:
        out = np.zeros(self.shape[0] * self.shape[1] * self.shape[2], dtype=np.int8)
        vector = state_to_vector(state, len(self.flat_index))
        out[self.flat_index[vector.astype(bool)]] = 1
        return out.reshape(self.shape)

    def state(self, tensor: np.ndarray) -> int:
        flat = np.asarray(tensor).reshape(-1)
        return vector_to_state(flat[self.flat_index])


# -- factored actions -------------------------------------------------------------------------

GROUP_VALUES = ("typed", "grounded")


@dataclass(frozen=True)
class ActionGroups:
    """The factored action space: group 0 picks the schema, group i the object at position i.

    ``vocabulary[g]`` lists what each index of group g means; ``operator_codes[op]`` is the group
    vector of ground operator ``op`` (-1 in the groups its schema does not use).
    """

    names: tuple[str, ...]
    vocabulary: tuple[tuple[str, ...], ...]
    schema_arity: tuple[int, ...]
    operator_codes: np.ndarray
    _lookup: dict

    @property
    def sizes(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.vocabulary)

    @classmethod
    def of(cls, task: Task, values: str = "typed") -> ActionGroups:
        """The groups of a task. ``values="typed"`` (the paper's): group i lists every object of the
        types its position takes, and group 0 every schema; ``"grounded"``: only the schemas and
        objects that some ground operator uses (a smaller output where statics rule much out)."""
        if values not in GROUP_VALUES:
            raise ValueError(f"values must be one of {', '.join(GROUP_VALUES)}, not {values!r}")
        objects_of = task.objects_of_type
        arity = max((len(s.parameters) for s in task.schemas), default=0)
        object_order = {name: i for i, (name, _) in enumerate(task.objects)}
        grounded = values == "grounded"
        used_schemas = {op.schema for op in task.operators}
        used_at = [{op.args[k] for op in task.operators if k < len(op.args)} for k in range(arity)]
        vocab: list[tuple[str, ...]] = [
            tuple(s.name for s in task.schemas if not grounded or s.name in used_schemas)
        ]
        position_types: list[set[str]] = []
        for position in range(arity):
            members: set[str] = set()
            types: set[str] = set()
            for schema in task.schemas:
                if position < len(schema.parameters):
                    t = schema.parameters[position].type
                    types.add(t)
                    members.update(objects_of.get(t, ()))
            if grounded:
                members &= used_at[position]
            vocab.append(tuple(sorted(members, key=object_order.__getitem__)))
            position_types.append(types)
        names = ["action"]
        for position in range(arity):
            others = set().union(*(set(v) for k, v in enumerate(vocab[1:]) if k != position))
            types = position_types[position]
            if len(types) == 1 and not (set(vocab[position + 1]) & others) and next(iter(types)) != "object":
                names.append(next(iter(types)))
            else:
                names.append(f"object{position + 1}")
        schema_index = {name: i for i, name in enumerate(vocab[0])}
        index_in = [{name: i for i, name in enumerate(v)} for v in vocab]
        codes = np.full((len(task.operators), 1 + arity), -1, dtype=np.int64)
        lookup = {}
        for op_index, op in enumerate(task.operators):
            code = [schema_index[op.schema]] + [index_in[k + 1][a] for k, a in enumerate(op.args)]
            codes[op_index, : len(code)] = code
            lookup[tuple(code)] = op_index
        arity_of = {s.name: len(s.parameters) for s in task.schemas}
        return cls(tuple(names), tuple(vocab), tuple(arity_of[name] for name in vocab[0]), codes, lookup)

    def encode(self, op_index: int) -> np.ndarray:
        """The group vector of a ground operator, 0 in unused groups (a valid MultiDiscrete sample)."""
        return np.maximum(self.operator_codes[op_index], 0)

    def decode(self, vector) -> int | None:
        """The ground operator a group vector names, or None when the combination names none.

        Only the groups the chosen schema uses are read.
        """
        schema = int(vector[0])
        if not 0 <= schema < len(self.schema_arity):
            return None
        key = tuple(int(v) for v in vector[: 1 + self.schema_arity[schema]])
        return self._lookup.get(key)

    def describe(self, vector) -> str:
        """A group vector in words, e.g. ``(keep kettle stovefire2 on)``, whether or not it is grounded."""
        schema = int(vector[0])
        if not 0 <= schema < len(self.schema_arity):
            return f"<schema index {schema} out of range>"
        parts = [self.vocabulary[0][schema]]
        for k in range(self.schema_arity[schema]):
            value = int(vector[k + 1])
            vocab = self.vocabulary[k + 1]
            parts.append(vocab[value] if 0 <= value < len(vocab) else f"<{value}?>")
        return f"({' '.join(parts)})"

    def groups_used(self, op_index: int) -> int:
        """How many groups the operator's schema uses (the paper's M: 1 + arity)."""
        return int((self.operator_codes[op_index] >= 0).sum())

    @cached_property
    def group_masks_of_operators(self) -> list[np.ndarray]:
        """For each group g, a (n_operators, size_g) 0/1 matrix: which value each operator takes."""
        out = []
        for g, vocab in enumerate(self.vocabulary):
            matrix = np.zeros((len(self.operator_codes), max(1, len(vocab))), dtype=bool)
            rows = np.nonzero(self.operator_codes[:, g] >= 0)[0]
            matrix[rows, self.operator_codes[rows, g]] = True
            out.append(matrix)
        return out
