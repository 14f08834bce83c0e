"""The house rules of the layout: every room stands on a floor, and a room imports only rooms on
lower floors (imports inside functions count too). A new circle, or an arrow that runs back up,
fails here; a new room must be given its floor in FLOORS."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# room -> floor; a room is a module of hybrid/, a subpackage of hybrid/, or baselines/
FLOORS = {
    "hybrid": 0,  # the package's face: the version
    "hybrid/errors": 0,
    "hybrid/text": 0,
    "hybrid/model": 1,  # parse -> ground -> Task
    "hybrid/domains": 1,
    "hybrid/rewards": 1,
    "hybrid/sim": 2,
    "hybrid/plans": 2,
    "hybrid/intent": 2,
    "hybrid/objectives": 3,
    "hybrid/planning": 3,
    "hybrid/env": 4,
    "hybrid/compare": 4,
    "hybrid/vector": 5,
    "hybrid/vector_step": 4,  # the vector environment's compiled step (numba, imported on first use)
    "hybrid/plan_replay": 5,
    "baselines": 5,
    "hybrid/general": 4,  # one relational policy for a whole domain (issue 25); below baselines, registry and learn
    "hybrid/registry": 6,  # the names users type; imports what it names lazily
    "hybrid/validate": 6,  # any policy against the optimum; learn's check may delegate to it
    "hybrid/learn": 7,
    "hybrid/veil500": 7,
    "hybrid/plot": 7,  # pictures of a run folder and a policy check (matplotlib, lazily)
    "hybrid/study": 8,
    "hybrid/pipeline": 8,
    "hybrid/testing": 9,
    "hybrid/view": 9,  # the web page for a class (hybrid view): reads learn, validate, compare, planning
    "hybrid/cli": 10,  # the top floor: nothing imports it
}


def room_of_module(name: str) -> str | None:
    parts = name.split(".")
    if parts[0] == "baselines":
        return "baselines"
    if parts[0] != "hybrid":
        return None
    return "hybrid" if len(parts) == 1 else f"hybrid/{parts[1]}"


def room_of_file(path: Path) -> str:
    parts = path.relative_to(ROOT).parts
    if parts[0] == "baselines":
        return "baselines"
    if len(parts) == 2:
        return "hybrid" if path.stem == "__init__" else f"hybrid/{path.stem}"
    return f"hybrid/{parts[1]}"


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
    return out


SOURCES = sorted([*(ROOT / "hybrid").rglob("*.py"), *(ROOT / "baselines").rglob("*.py")])


def test_every_room_has_a_floor():
    rooms = {room_of_file(path) for path in SOURCES}
    assert rooms - set(FLOORS) == set(), "give the new room its floor in FLOORS"
    assert set(FLOORS) - rooms == set(), "a room in FLOORS is gone: take it out"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_down(path):
    room = room_of_file(path)
    upward = sorted(
        f"{name} ({target}, floor {FLOORS[target]})"
        for name in imported_modules(path)
        if (target := room_of_module(name)) is not None
        and target != room
        and FLOORS.get(target, 99) >= FLOORS[room]
    )
    assert not upward, (
        f"{path.relative_to(ROOT)} (floor {FLOORS[room]}) imports upwards or sideways: {upward}"
    )


def test_the_rule_catches_an_arrow_back_up(tmp_path):
    """The check itself: an import from a lower floor to a higher one is seen."""
    module = tmp_path / "probe.py"
    module.write_text("def f():\n    from hybrid.cli import main\n")
    assert room_of_module(next(iter(imported_modules(module)))) == "hybrid/cli"


def test_registry_knows_every_baseline():
    from baselines import BASELINES
    from hybrid.registry import BASELINE_NAMES

    assert tuple(BASELINES) == BASELINE_NAMES
