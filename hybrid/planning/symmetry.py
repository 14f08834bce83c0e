"""Symmetry reduction: objects that the task cannot tell apart are searched as one.

Two objects of the same type are interchangeable when swapping their names maps the task onto
itself: the initial state, the goal and the set of operators (each operator's preconditions and
effects, renamed, are those of the renamed operator). Such swaps generate a group of object
permutations; every permutation in it maps a plan to a plan of the same length, so a state and
its images are equally far from the goal. A* can then store one representative of each state's
orbit (orbit search: Pochter, Zohar and Rosenschein 2011; Domshlak, Katz and Shleyfman 2012), and
map the plan it finds back to the real states at the end.

The swaps are found among objects with the same signature (the schemas and argument positions they
appear at, their atoms in the initial state and the goal), checked one candidate pair at a time;
classes of interchangeable objects are the connected parts of the pairs found (two swaps of a
class generate every permutation of it). A state's representative sorts each class's members by
what the state says about them (their true atoms, other members of the class written alike) and
renames them in that order: not always the orbit's least element (ties between members related to
each other), but always an image of the state, which is all orbit search needs.

In a Tell-Me-Dave kitchen, after the relevance projection, the glass, the mugs, the plates and the
bowl that nothing of the goal singles out are one class: carrying water in any of them is the same
detour, and the search no longer tries each.
"""

from __future__ import annotations

from collections import defaultdict

from hybrid.model.task import Task


def _reads_or_changes(op) -> int:
    mask = op.add | op.delete
    for pos, neg in op.preconditions:
        mask |= pos | neg
    for e in op.conditional:
        mask |= e.condition_true | e.condition_false | e.add | e.delete
    return mask


def _rename(args: tuple[str, ...], mapping: dict[str, str]) -> tuple[str, ...]:
    return tuple(mapping.get(a, a) for a in args)


MAX_OPERATORS = 20_000  # above this the pairwise checks are not worth their time: no classes


class Symmetries:
    """Classes of interchangeable objects of one task, and state representatives."""

    def __init__(self, task: Task):
        self.task = task
        if len(task.operators) > MAX_OPERATORS:
            self.classes: list[list[str]] = []
            self.class_masks: list[int] = []
            self.describes: list[dict[int, list[tuple[int, int]]]] = []
            return
        atoms = task.atoms
        atom_index = {(a.predicate, a.args): i for i, a in enumerate(atoms)}
        self.atom_index = atom_index
        operator_index = {(op.schema, op.args): i for i, op in enumerate(task.operators)}
        self.operator_index = operator_index
        used = task.initial_state
        for pos, neg in task.goal:
            used |= pos | neg
        for op in task.operators:
            used |= op.add | op.delete
            for pos, neg in op.preconditions:
                used |= pos | neg
            for e in op.conditional:
                used |= e.condition_true | e.condition_false | e.add | e.delete
        self.used = used
        mentions: dict[str, int] = defaultdict(int)  # object -> the used atoms that name it
        for i, atom in enumerate(atoms):
            if used >> i & 1:
                for name in atom.args:
                    mentions[name] |= 1 << i
        self.mentions = mentions
        self.touches = [_reads_or_changes(op) for op in task.operators]
        signature: dict[str, list] = defaultdict(list)
        for op in task.operators:
            for position, name in enumerate(op.args):
                signature[name].append(("op", op.schema, position))
        goal_atoms = 0
        for pos, neg in task.goal:
            goal_atoms |= pos | neg
        for i, atom in enumerate(atoms):
            if not used >> i & 1:
                continue
            for position, name in enumerate(atom.args):
                signature[name].append(
                    ("atom", atom.predicate, position, task.initial_state >> i & 1, goal_atoms >> i & 1)
                )
        types = dict(task.objects)
        groups: dict[tuple, list[str]] = defaultdict(list)
        for name in sorted(signature):
            groups[(types.get(name), tuple(sorted(signature[name])))].append(name)
        classes: list[list[str]] = []
        for candidates in groups.values():
            remaining = list(candidates)
            while len(remaining) > 1:
                first = remaining[0]
                members = [first] + [other for other in remaining[1:] if self._swaps(first, other)]
                remaining = [name for name in remaining if name not in members]
                if len(members) > 1:
                    classes.append(members)
        self.classes = classes
        self._prepare()

    def __bool__(self) -> bool:
        return bool(self.classes)

    def _image(self, mask: int, mapping: dict[str, str]) -> int | None:
        """``mask`` with its atoms renamed, or None when an image is not an atom of the task."""
        result = 0
        atoms, atom_index = self.task.atoms, self.atom_index
        while mask:
            low = mask & -mask
            mask ^= low
            atom = atoms[low.bit_length() - 1]
            image = atom_index.get((atom.predicate, _rename(atom.args, mapping)))
            if image is None:
                return None
            result |= 1 << image
        return result

    def _swaps(self, a: str, b: str) -> bool:
        """Whether swapping objects ``a`` and ``b`` maps the task onto itself."""
        mapping = {a: b, b: a}
        task = self.task
        image = self._image
        if image(task.initial_state & self.used, mapping) != task.initial_state & self.used:
            return False

        def renamed(rows) -> list[tuple[int, ...]] | None:
            """Each row of masks renamed, sorted; None when some image is not an atom of the task
            (the swap cannot map the task onto itself)."""
            out = []
            for row in rows:
                images = tuple(image(m, mapping) for m in row)
                if None in images:
                    return None
                out.append(images)
            return sorted(out)

        goal = renamed(task.goal)
        if goal is None or goal != sorted(task.goal):
            return False
        operators = task.operators
        touched = self.mentions[a] | self.mentions[b]
        for op, touches in zip(operators, self.touches, strict=True):
            if a not in op.args and b not in op.args and not touches & touched:
                continue
            other = self.operator_index.get((op.schema, _rename(op.args, mapping)))
            if other is None:
                return False
            target = operators[other]
            if target.cost != op.cost:
                return False
            if image(op.add, mapping) != target.add or image(op.delete, mapping) != target.delete:
                return False
            clauses = renamed(op.preconditions)
            if clauses is None or clauses != sorted(target.preconditions):
                return False
            effects = renamed((e.condition_true, e.condition_false, e.add, e.delete) for e in op.conditional)
            if effects is None or effects != sorted(
                (e.condition_true, e.condition_false, e.add, e.delete) for e in target.conditional
            ):
                return False
        return True

    def _prepare(self) -> None:
        """For each class: the atoms that mention its members, and per atom the (member, template)
        pairs that describe it from each member's side."""
        atoms = self.task.atoms
        self.class_masks = []
        self.describes = []
        templates: dict[tuple, int] = {}
        for members in self.classes:
            position = {name: k for k, name in enumerate(members)}
            mask = 0
            describes: dict[int, list[tuple[int, int]]] = {}
            for i, atom in enumerate(atoms):
                if not self.used >> i & 1 or not any(a in position for a in atom.args):
                    continue
                mask |= 1 << i
                views = []
                # each member once, in argument order: a set's order would follow the hash seed
                # and number the templates differently from one process to the next
                for member in dict.fromkeys(a for a in atom.args if a in position):
                    key = (
                        atom.predicate,
                        tuple("*" if a == member else "#" if a in position else a for a in atom.args),
                    )
                    views.append((position[member], templates.setdefault(key, len(templates))))
                describes[i] = views
            self.class_masks.append(mask)
            self.describes.append(describes)

    def canonical(self, state: int) -> tuple[int, dict[str, str] | None]:
        """The representative of ``state`` and the renaming that maps ``state`` onto it (None:
        the state is its own representative)."""
        mapping: dict[str, str] = {}
        for members, mask, describes in zip(self.classes, self.class_masks, self.describes, strict=True):
            profiles: list[list[int]] = [[] for _ in members]
            bits = state & mask
            while bits:
                low = bits & -bits
                bits ^= low
                for member, template in describes[low.bit_length() - 1]:
                    profiles[member].append(template)
            keys = [sorted(p) for p in profiles]
            order = sorted(range(len(members)), key=keys.__getitem__)
            for target, source in enumerate(order):
                if source != target:
                    mapping[members[source]] = members[target]
        if not mapping:
            return state, None
        renamed = self._image(state, mapping)
        return renamed, mapping

    def operator_image(self, operator: int, mapping: dict[str, str]) -> int:
        """The operator that ``operator`` becomes under the renaming ``mapping``."""
        op = self.task.operators[operator]
        return self.operator_index[(op.schema, _rename(op.args, mapping))]


def inverse(mapping: dict[str, str]) -> dict[str, str]:
    return {image: name for name, image in mapping.items()}


def compose(first: dict[str, str], then: dict[str, str]) -> dict[str, str]:
    """The renaming that applies ``first``, then ``then``."""
    names = set(first) | set(then)
    result = {name: then.get(first.get(name, name), first.get(name, name)) for name in names}
    return {name: image for name, image in result.items() if name != image}
