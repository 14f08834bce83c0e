"""The first hour with a dropped-in domain: the commands name a task as the user typed it.

pddlgym's problem files mostly carry one name in their PDDL, the domain's (every blocks problem is
``(problem blocks)``), so ``hybrid train`` and ``hybrid check`` call the task by the names
``hybrid domains`` lists (the folder and the file), with the PDDL's own names beside them."""

from __future__ import annotations

import argparse
import json
import shutil

import pytest

from hybrid.cli import main
from hybrid.cli.learn import run_name, typed_name
from hybrid.model import load_task

from .conftest import project_paths


@pytest.fixture
def dropped_in(tmp_path, monkeypatch):
    """blocksworld's sussman dropped in as myblocks/first (its PDDL still says sussman)."""
    domain, problem = project_paths("blocksworld", "sussman")
    folder = tmp_path / "domains" / "myblocks"
    (folder / "problems").mkdir(parents=True)
    shutil.copy(domain, folder / "domain.pddl")
    shutil.copy(problem, folder / "problems" / "first.pddl")
    monkeypatch.setenv("HYBRID_DOMAINS", str(tmp_path / "domains"))
    monkeypatch.setenv("HYBRID_CACHE_DIR", str(tmp_path / "cache"))
    return folder


def test_the_typed_names_and_a_run_folders(dropped_in, tmp_path):
    task = load_task(dropped_in / "domain.pddl", dropped_in / "problems" / "first.pddl")
    assert task.name == "blocksworld/sussman"
    typed = argparse.Namespace(domain="myblocks", problem="first", objective=None, goal=None)
    assert typed_name(task, typed) == "myblocks/first"
    assert typed_name(
        task, argparse.Namespace(domain="myblocks", problem=None, objective="x", goal=None)
    ) == (task.name)
    run = tmp_path / "run"
    run.mkdir()
    source = {
        "domain": str(dropped_in / "domain.pddl"),
        "problem": str(dropped_in / "problems" / "first.pddl"),
    }
    (run / "config.json").write_text(json.dumps({"task": task.name, "source": source}))
    assert run_name(run, task.name) == "myblocks/first (in its PDDL: blocksworld/sussman)"


@pytest.mark.slow
def test_train_and_check_name_a_dropped_in_problem_as_typed(dropped_in, tmp_path, capsys):
    run = tmp_path / "run"
    code = main(["train", "myblocks", "first", "--iterations", "200", "--stop", "none", "--out", str(run)])
    out, err = capsys.readouterr()
    assert code in (0, 12)
    assert err.startswith(
        "hybrid train: myblocks/first (in its PDDL: blocksworld/sussman), the hybrid preset"
    )
    assert out.startswith("myblocks/first (in its PDDL: blocksworld/sussman): hybrid preset:")
    assert "(the optimum of myblocks/first is " in out
    main(["check", str(run)])
    out, _ = capsys.readouterr()
    assert out.startswith(f"myblocks/first (in its PDDL: blocksworld/sussman): the learned policy from {run}")
    main(["plot", str(run)])
    out, _ = capsys.readouterr()
    assert out.startswith("myblocks/first (in its PDDL: blocksworld/sussman): ")
