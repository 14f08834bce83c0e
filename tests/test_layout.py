"""The house rules of the layout: lower rooms never import upper ones."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
    return out


@pytest.mark.parametrize(
    ("module", "forbidden"),
    [
        ("hybrid/model/task.py", ("hybrid.sim", "hybrid.model.encode", "hybrid.env", "hybrid.planning")),
        ("hybrid/sim.py", ("hybrid.env", "hybrid.planning", "hybrid.learn")),
        ("hybrid/planning", ("baselines", "hybrid.registry", "hybrid.learn", "hybrid.cli")),
        ("baselines/classical.py", ("hybrid.registry", "hybrid.cli")),
        ("hybrid/learn", ("hybrid.cli",)),
    ],
)
def test_no_import_reaches_upwards(module, forbidden):
    target = ROOT / module
    files = sorted(target.glob("*.py")) if target.is_dir() else [target]
    for path in files:
        bad = sorted(name for name in _imports(path) if name.startswith(forbidden))
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_registry_knows_every_baseline():
    from baselines import BASELINES
    from hybrid.registry import BASELINE_NAMES

    assert tuple(BASELINES) == BASELINE_NAMES
