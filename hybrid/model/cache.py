"""An on-disk cache of grounded tasks, keyed by the files' content.

A second load of the same domain and problem skips checking, parsing and grounding: the task is
read back from a JSON file (a safe format: nothing is executed on load). The key is a SHA-256 of
``FORMAT`` and both files' texts, each hashed as its length and then its bytes (so no two different
pairs of files share a key), and an edit to either file, or a new hybrid that grounds differently,
misses the cache. An entry that does not read back as a task (damaged, truncated, not a JSON object,
nested too deeply) is a miss, and the next store rewrites it. The folder is ``$HYBRID_CACHE_DIR`` or ``~/.cache/hybrid/tasks``;
set ``HYBRID_CACHE_DIR=off`` to disable it.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

from hybrid.model.task import Atom, Axiom, ConditionalEffect, Operator, Parameter, SchemaInfo, Task

# 2: operators carry their action cost (a 7th entry when not 1); 3: axioms and derived atoms
FORMAT = "hybrid-task-3"


def cache_dir() -> Path | None:
    value = os.environ.get("HYBRID_CACHE_DIR")
    if value and value.lower() in ("off", "0", "none", "false"):
        return None
    if value:
        return Path(value)
    return Path.home() / ".cache" / "hybrid" / "tasks"


def cache_key(domain_text: str, problem_text: str) -> str:
    """SHA-256 of the format and both texts, each as its length (8 bytes) then its bytes: a
    separator could occur inside a text, a length prefix cannot be confused."""
    digest = hashlib.sha256()
    for part in (FORMAT, domain_text, problem_text):
        data = part.encode("utf-8", "surrogatepass")
        digest.update(len(data).to_bytes(8, "big"))
        digest.update(data)
    return digest.hexdigest()


def task_to_json(task: Task) -> dict:
    return {
        "format": FORMAT,
        "domain_name": task.domain_name,
        "problem_name": task.problem_name,
        "requirements": list(task.requirements),
        "features": list(task.features),
        "types": [list(t) for t in task.types],
        "objects": [list(o) for o in task.objects],
        "predicates": [[name, list(types)] for name, types in task.predicates],
        "static_predicates": list(task.static_predicates),
        "schemas": [[s.name, [[p.name, p.type] for p in s.parameters]] for s in task.schemas],
        "atoms": [[a.predicate, list(a.args)] for a in task.atoms],
        "operators": [
            [
                op.schema,
                list(op.args),
                [list(c) for c in op.preconditions],
                op.add,
                op.delete,
                [[e.condition_true, e.condition_false, e.add, e.delete] for e in op.conditional],
                *(() if op.cost == 1 else (op.cost,)),
            ]
            for op in task.operators
        ],
        "initial_state": task.initial_state,
        "goal": [list(c) for c in task.goal],
        "axioms": [[a.atom, a.condition_true, a.condition_false, a.stratum] for a in task.axioms],
        "derived_atoms": task.derived_atoms,
    }


def task_from_json(data: dict, source: dict | None = None) -> Task:
    """The task stored by :func:`task_to_json`; ValueError (or KeyError, TypeError) when ``data`` is
    not one."""
    if not isinstance(data, dict):
        raise ValueError(f"a cache entry is a JSON object, not {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise ValueError(f"cache format {data.get('format')!r} is not {FORMAT!r}")
    return Task(
        domain_name=data["domain_name"],
        problem_name=data["problem_name"],
        requirements=tuple(data["requirements"]),
        features=tuple(data["features"]),
        types=tuple((t, p) for t, p in data["types"]),
        objects=tuple((o, t) for o, t in data["objects"]),
        predicates=tuple((name, tuple(types)) for name, types in data["predicates"]),
        static_predicates=tuple(data["static_predicates"]),
        schemas=tuple(SchemaInfo(n, tuple(Parameter(a, b) for a, b in ps)) for n, ps in data["schemas"]),
        atoms=tuple(Atom(p, tuple(a)) for p, a in data["atoms"]),
        operators=tuple(
            Operator(
                schema,
                tuple(args),
                tuple((p, n) for p, n in pre),
                add,
                delete,
                tuple(ConditionalEffect(*e) for e in cond),
                *cost,
            )
            for schema, args, pre, add, delete, cond, *cost in data["operators"]
        ),
        initial_state=data["initial_state"],
        goal=tuple((p, n) for p, n in data["goal"]),
        source=source or {},
        axioms=tuple(Axiom(*a) for a in data["axioms"]),
        derived_atoms=data["derived_atoms"],
    )


def load_cached(key: str, source: dict | None = None) -> Task | None:
    """The cached task for ``key``, or None when absent or when the entry does not read back as a
    task (it is then a miss, and the caller's :func:`store` replaces it)."""
    folder = cache_dir()
    if folder is None:
        return None
    path = folder / f"{key}.json"
    try:
        with open(path, encoding="utf-8") as handle:
            return task_from_json(json.load(handle), source)
    except (OSError, ValueError, KeyError, TypeError, AttributeError, IndexError, RecursionError):
        return None  # json.load raises RecursionError on deeply nested input


def store(key: str, task: Task) -> Path | None:
    """Write the task atomically; returns the path, or None when caching is off or impossible."""
    folder = cache_dir()
    if folder is None:
        return None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            json.dump(task_to_json(task), handle, separators=(",", ":"))
        final = folder / f"{key}.json"
        os.replace(tmp, final)
        return final
    except OSError:
        return None  # the cache is an optimisation; a read-only home must not break loading
