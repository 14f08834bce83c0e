"""The command line as a user calls it: text and --json output."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hybrid.cli import main

from .conftest import ROOT, project_paths, write_lock_task


def _run(capsys, *args) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_inspect_json_has_the_documented_keys(capsys):
    code, out, _ = _run(capsys, "inspect", "kitchen", "boil-water", "--json")
    assert code == 0
    data = json.loads(out)
    for key in ("atoms", "operators", "groups", "requirements", "seconds", "group_names", "goal"):
        assert key in data
    assert data["atoms"] == 16 and data["operators"] == 14
    assert data["groups"] == [13, 8, 8, 2]
    assert data["group_names"] == ["action", "object1", "object2", "preposition"]
    assert ":conditional-effects" in data["requirements"]


def test_inspect_by_path_and_uncached(capsys):
    domain, problem = project_paths("courier", "two-parcels")
    code, out, _ = _run(capsys, "inspect", str(domain), str(problem), "--json", "--no-cache", "--operators")
    data = json.loads(out)
    assert code == 0 and not data["cached"] and "parse" in data["seconds"] and "ground" in data["seconds"]
    assert "(carry depot shop1)" in data["operator_list"]


def test_inspect_text(capsys):
    code, out, _ = _run(capsys, "inspect", "kitchen", "boil-water", "--atoms")
    assert code == 0
    assert "groups       action 13 | object1 8 | object2 8 | preposition 2" in out
    assert "(state kettle water)" in out


def test_inspect_names_a_problem_as_hybrid_domains_lists_it(capsys, tmp_path):
    """Two problem files with one PDDL name (as pddlgym's doors problems): inspect names each by its
    domain folder and file, as `hybrid domains` lists them, and gives the PDDL's names beside."""
    import shutil

    domain, problem = project_paths("courier", "two-parcels")
    folder = tmp_path / "parcels"
    (folder / "problems").mkdir(parents=True)
    shutil.copy(domain, folder / "domain.pddl")
    for name in ("first", "second"):
        shutil.copy(problem, folder / "problems" / f"{name}.pddl")
    code, out, _ = _run(capsys, "inspect", str(folder), "second")
    assert code == 0 and out.splitlines()[0].startswith("parcels/second  (in its PDDL: domain ")
    code, out, _ = _run(capsys, "inspect", str(folder), "second", "--json")
    assert json.loads(out)["name"] == "parcels/second"


def test_demo_replays_table_1(capsys):
    code, out, err = _run(capsys, "demo", "--iterations", "300")
    assert code == 0
    # stderr is not a terminal here: the training shows as plain progress lines, no redrawn bar
    assert any(line.startswith("training: ") for line in err.splitlines()) and "\r" not in err
    assert (
        "learning: `hybrid train kitchen boil-water-paper`'s default" in out
        and "the policy: optimal from" in out
    )
    assert "'please boil some water': that is boil-water" in out
    assert "(keep kettle stovefire2 on)    r=0.1" in out
    assert "(turn_stove_fire2)             r=1" in out
    assert "reaches the goal: yes" in out
    code, out, _ = _run(capsys, "demo", "--json", "--iterations", "300")
    assert json.loads(out)["learning"]["iterations"] <= 300
    rewards = [s["reward_before_penalty"] for s in json.loads(out)["replay"]["steps"]]
    assert rewards == pytest.approx([0, 0.1, 0, 0, 0, 0.1, 0.1, 1])


def test_replay_stops_at_an_inapplicable_step(capsys, tmp_path):
    plan = tmp_path / "bad.plan"
    plan.write_text("(move_to sink)\n(grasp kettle)\n")
    code, out, _ = _run(capsys, "replay", "kitchen", "boil-water", str(plan), "--json")
    data = json.loads(out)
    assert code == 12 and not data["valid"] and data["steps"][-1]["action"] == "(grasp kettle)"


def test_replay_plan_file_errors_name_the_line(capsys, tmp_path):
    plan = tmp_path / "bad.plan"
    plan.write_text("; comment\n(move_to sink)\n(move_to fridge)\n")
    code, _, err = _run(capsys, "replay", "kitchen", "boil-water", str(plan))
    assert code == 7
    assert "bad.plan:3:1: unknown object 'fridge' in (move_to fridge)" in err
    plan.write_text("(move_to sink kettle)\n")
    code, _, err = _run(capsys, "replay", "kitchen", "boil-water", str(plan))
    assert "action 'move_to' takes 1 argument, found 2" in err and code == 7
    plan.write_text("(boil kettle)\n")
    code, _, err = _run(capsys, "replay", "kitchen", "boil-water", str(plan))
    assert "bad.plan:1:1: unknown action 'boil'" in err


def test_domains_lists_every_folder(capsys):
    code, out, _ = _run(capsys, "domains", "--json")
    rows = {row["domain"]: row for row in json.loads(out)}
    assert code == 0
    assert {"kitchen", "blocksworld", "gripper", "courier"} <= set(rows)
    assert {"problem": "boil-water"} in rows["kitchen"]["problems"]  # names only: nothing grounded
    code, out, _ = _run(capsys, "domains")
    assert code == 0 and "problems: invert-4, sussman, tower-3" in out and "atoms" not in out
    code, out, _ = _run(capsys, "domains", "--json", "--sizes")
    rows = {row["domain"]: row for row in json.loads(out)}
    problems = {p["problem"]: p for p in rows["kitchen"]["problems"]}
    assert problems["boil-water"] == {
        "problem": "boil-water",
        "supported": True,
        "atoms": 16,
        "operators": 14,
    }
    assert "boil-water" in rows["kitchen"]["objectives"]


def test_console_script_and_exit_codes():
    result = subprocess.run(
        [sys.executable, "-m", "hybrid.cli", "exit-codes", "--json"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    )
    codes = json.loads(result.stdout)
    assert codes["5"].startswith("Well-formed PDDL that does not make sense")
    assert set(codes) >= {"0", "1", "2", "3", "4", "5", "6", "7", "14", "130"}
    assert list(codes) == sorted(codes, key=int)


def test_lint_is_clean():
    ruff = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "hybrid", "tests", "bench", "baselines", "docs"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert ruff.returncode == 0, ruff.stdout + ruff.stderr


def test_plan_prints_ipc_format_and_json(capsys, tmp_path):
    out_file = tmp_path / "plan.txt"
    code, out, _ = _run(capsys, "plan", "kitchen", "--objective", "boil-water", "--out", str(out_file))
    assert code == 0
    lines = out.splitlines()
    assert (
        lines[0] == "(move_to sink)" and lines[7] == "(turn_stove_fire2)" and lines[8].startswith("; 8 steps")
    )
    assert out_file.read_text().splitlines() == lines[:8]
    code, out, _ = _run(capsys, "plan", "blocksworld", "sussman", "--planner", "bfs", "--json")
    data = json.loads(out)
    for key in ("status", "plan", "length", "optimal", "planner", "seconds"):
        assert key in data
    assert data["status"] == "solved" and data["length"] == 6 and data["optimal"] and data["planner"] == "bfs"


def test_plan_unsolvable_exit_code(capsys, tmp_path):
    domain, problem = write_lock_task(tmp_path)
    code, out, err = _run(capsys, "plan", str(domain), str(problem), "--json")
    assert code == 10 and json.loads(out)["status"] == "unsolvable"
    assert "unsolvable" in err
    code, _, _ = _run(capsys, "plan", "kitchen", "make-ramen", "--node-limit", "3")
    assert code == 11


def test_compare_json(capsys, tmp_path):
    plan = tmp_path / "learned.plan"
    plan.write_text(
        "(move_to sink)\n(turn_sink_knob)\n(turn_sink_knob)\n(move_to kettle)\n(grasp kettle)\n"
        "(move_to stove)\n(turn_stove_fire2)\n(keep kettle stovefire2 on)\n"
    )
    code, out, _ = _run(capsys, "compare", "kitchen", "boil-water", str(plan), "--json")
    data = json.loads(out)
    assert code == 0
    for key in (
        "valid",
        "reaches_goal",
        "length",
        "optimal_length",
        "optimal",
        "first_failure",
        "divergence",
        "redundant_steps",
    ):
        assert key in data
    assert data["optimal"] and data["reordered_optimal"] and data["divergence"]["step"] == 7
    reference = tmp_path / "reference.plan"
    reference.write_text((ROOT / "domains/kitchen/plans/boil-water.paper.plan").read_text())
    code, out, _ = _run(capsys, "compare", "kitchen", "boil-water", str(plan), "--reference", str(reference))
    assert code == 0 and "an optimal plan in another order" in out
    plan.write_text("(move_to sink)\n(grasp kettle)\n")
    code, out, _ = _run(capsys, "compare", "kitchen", "boil-water", str(plan))
    assert (
        code == 12
        and "valid: NO, step 2 (grasp kettle) (line 2)" in out
        and "needs (near robot kettle)" in out
    )


def test_counts_are_grammatical(capsys, tmp_path):
    code, out, _ = _run(capsys, "explore", "blocksworld", "sussman")
    assert code == 0 and "22 reachable states, 42 transitions, 1 goal state\n" in out
    plan = tmp_path / "one.plan"
    plan.write_text("(unstack c a)\n")
    code, out, _ = _run(capsys, "compare", "blocksworld", "sussman", str(plan))
    assert "valid: yes (1 step)" in out
    plan.write_text("(pick-up a b)\n")
    code, _, err = _run(capsys, "compare", "blocksworld", "sussman", str(plan))
    assert code == 7 and "takes 1 argument, found 2" in err


@pytest.mark.parametrize(
    "command",
    [
        ["inspect", "kitchen", "boil-water", "--operators"],
        ["compare", "kitchen", "boil-water", "domains/kitchen/plans/boil-water.paper.plan", "--json"],
        ["domains"],
    ],
)
def test_output_into_a_closed_pipe_ends_quietly(command):
    """`hybrid ... | head`: the reader goes away; no BrokenPipeError traceback, exit 141 like Unix tools."""
    process = subprocess.Popen(
        [sys.executable, "-m", "hybrid.cli", *command],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=ROOT,
    )
    process.stdout.close()  # before hybrid writes anything: its first write meets a closed pipe
    err = process.stderr.read().decode()
    assert process.wait(timeout=120) == 141, err
    assert err == ""


def test_explore_writes_graphml(capsys, tmp_path):
    path = tmp_path / "g.graphml"
    code, out, _ = _run(capsys, "explore", "blocksworld", "sussman", "--graphml", str(path), "--json")
    data = json.loads(out)
    assert code == 0 and data["initial_distance"] == 6 and path.is_file()
    assert data["initial_value_terminal"] == pytest.approx(-0.01 * (1 - 0.9**6) / 0.1 + 0.9**5)


def test_domains_reports_unsupported_problems(capsys, tmp_path, monkeypatch):
    folder = tmp_path / "numbers"
    (folder / "problems").mkdir(parents=True)
    (folder / "domain.pddl").write_text(
        "(define (domain numbers) (:requirements :numeric-fluents) (:predicates (p)))"
    )
    (folder / "problems" / "one.pddl").write_text(
        "(define (problem one) (:domain numbers) (:init) (:goal (p)))"
    )
    (folder / "problems" / "two.pddl").write_text("(define (problem two) (:domain numbers) (:init)")
    monkeypatch.setenv("HYBRID_DOMAINS", str(tmp_path))
    code, out, _ = _run(capsys, "domains", "--sizes")
    assert code == 0
    assert "one                unsupported:" in out and "numeric fluents" in out
    assert "two                syntax error:" in out  # named as what it is, not "unsupported"
    code, out, _ = _run(capsys, "domains", "--sizes", "--json")
    problems = {p["problem"]: p for p in json.loads(out)[0]["problems"]}
    assert problems["one"]["error"] == "unsupported" and problems["two"]["error"] == "pddl-syntax"


def test_unsolvable_task_in_explore_and_compare(capsys, tmp_path):
    domain, problem = write_lock_task(tmp_path)
    code, out, _ = _run(capsys, "explore", str(domain), str(problem), "--json")
    data = json.loads(out)
    assert code == 0 and data["goal_states"] == 0 and data["initial_distance"] is None
    code, out, _ = _run(capsys, "explore", str(domain), str(problem))
    assert "distance from the initial state to the goal: unreachable" in out and "None" not in out
    assert ", 0 goal states" in out
    (tmp_path / "x.plan").write_text("(set-p)\n")
    code, out, _ = _run(capsys, "compare", str(domain), str(problem), str(tmp_path / "x.plan"))
    assert code == 10 and "the task has no plan" in out and "reaches the goal: NO, missing (q)" in out


def test_inspect_reports_the_task_memory(capsys):
    code, out, _ = _run(capsys, "inspect", "kitchen", "boil-water", "--json")
    assert code == 0 and json.loads(out)["memory_bytes"] > 1000


def test_goal_option_replaces_the_problems_goal(capsys, tmp_path):
    code, out, _ = _run(capsys, "plan", "kitchen", "boil-water", "--goal", "(state kettle water)", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["plan"][-1] == "(turn_sink_knob)" and data["length"] < 8  # the water only
    code, out, _ = _run(
        capsys,
        "plan",
        "kitchen",
        "boil-water",
        "--goal",
        "(state kettle water)",
        "(not (state sink_knob tap_on))",
        "--json",
    )
    assert code == 0 and json.loads(out)["length"] > data["length"]  # and the tap shut again
    for args, message in (
        (("--goal", "(state kettel water)"), "kettel is not an object"),
        (("--goal", "()"), "is not an atom"),
        (("--goal", "(state kettle water)", "--objective", "boil-water"), "not both"),
    ):
        code, _, err = _run(capsys, "plan", "kitchen", "boil-water", *args)
        assert code != 0 and message in err and "Traceback" not in err


def test_the_heuristic_choices_are_the_planners_heuristics():
    from hybrid.cli.tasks import HEURISTIC_NAMES
    from hybrid.planning.heuristics import HEURISTICS

    assert set(HEURISTIC_NAMES) == set(HEURISTICS)


def test_the_planner_choices_are_the_registrys_and_the_parser_leaves_it_unimported():
    """The parser lists the registry's planners in its order without importing it (or the model)."""
    import subprocess
    import sys

    from hybrid.cli.tasks import PLANNER_NAMES
    from hybrid.registry import PLANNER_NAMES as REGISTERED

    assert PLANNER_NAMES == REGISTERED
    probe = (
        "import sys; from hybrid.cli import build_parser; build_parser(); "
        "print(sorted(m for m in ('hybrid.registry', 'hybrid.model.task', 'numpy') if m in sys.modules))"
    )
    loaded = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert loaded.stdout.strip() == "[]"


def test_check_sample_sets_the_policy_checks_sample_and_is_checked(tmp_path, capsys):
    """--check-sample on train and check: a bad value is a usage error (exit 2, no traceback); on
    a task too large to enumerate (forced here with a low state limit) it is the sample's size."""
    from hybrid.learn import TrainConfig
    from hybrid.learn.check import check_policy
    from hybrid.learn.dqn import train
    from hybrid.model import load_task

    assert main(["train", "kitchen", "boil-water-paper", "--iterations", "100", "--check-sample", "0"]) == 2
    assert "check_sample must be at least 1" in capsys.readouterr().err
    task = load_task(*project_paths("kitchen", "boil-water-paper"))
    result = train(task, TrainConfig(iterations=300, stop="none"))
    policy = check_policy(task, result.agent, max_states=10, sample=7)
    assert policy.sampled and policy.states == 7
