"""hybrid plot and hybrid.plot: a real short run's curves, a real policy check's state graph, and
the clear refusals of a folder that is not a run and of a check file that is not a check."""

from __future__ import annotations

import json

import pytest

from hybrid.cli import main
from hybrid.planning.exact import explore
from hybrid.plot import (
    OUTCOMES,
    check_figure,
    check_graph,
    moving_average,
    read_check,
    read_run,
    run_figure,
    state_outcome,
)
from tests.conftest import project_paths

PNG = b"\x89PNG\r\n\x1a\n"


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A short boil-water-paper run with demonstrations: a few hundred iterations, a few dozen test
    episodes, the optimal-policy stop rule's checks after the optimal ones."""
    folder = tmp_path_factory.mktemp("runs") / "bw"
    code = main(
        [
            "train",
            "kitchen",
            "boil-water-paper",
            "--iterations",
            "400",
            "--stop",
            "optimal-policy",
            "--mask",
            "applicable",
            "--demonstrations",
            "10",
            "--demo-batch",
            "8",
            "--margin",
            "1",
            "--seed",
            "0",
            "--out",
            str(folder),
            "--json",
        ]
    )
    assert code in (0, 12)
    return folder


@pytest.fixture(scope="module")
def check_file(run_folder, tmp_path_factory):
    """`hybrid check --policy RUNDIR kitchen boil-water-paper --json`, as a user would write it."""
    import contextlib
    import io

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        main(["check", "--policy", str(run_folder), "kitchen", "boil-water-paper", "--json"])
    path = tmp_path_factory.mktemp("checks") / "check.json"
    path.write_text(buffer.getvalue(), encoding="utf-8")
    return path


def _records(folder) -> list[dict]:
    return [json.loads(line) for line in (folder / "metrics.jsonl").read_text().splitlines() if line.strip()]


def test_read_run_holds_every_logged_episode(run_folder):
    curves = read_run(run_folder)
    records = _records(run_folder)
    assert len(curves.train) == sum(r["kind"] == "train" for r in records) > 0
    assert len(curves.test) == sum(r["kind"] == "test" for r in records) > 0
    assert len(curves.policy) == sum(r["kind"] == "policy" for r in records) > 0
    assert curves.to_dict()["policy_checks"][-1]["optimal"] == curves.policy[-1]["optimal"]
    config = json.loads((run_folder / "config.json").read_text())
    assert curves.optimal_length == config["optimal_length"] == 7
    assert curves.exact_values == config["exact_values"]
    last_logged = [r for r in records if r["kind"] == "test"][-1]["values"]
    assert curves.last_values == last_logged
    assert len(curves.last_values["local"]) == len(curves.exact_values) == 7


def test_plot_run_writes_png_and_says_so(run_folder, capsys, tmp_path):
    code, out, err = _run(capsys, "plot", str(run_folder), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["written"] == str(run_folder / "curves.png") and data["format"] == "png"
    assert (run_folder / "curves.png").read_bytes()[:8] == PNG
    assert data["run"]["test_episodes"] == len(read_run(run_folder).test)
    code, out, _ = _run(capsys, "plot", str(run_folder), "--out", str(tmp_path / "figures" / "run.svg"))
    assert code == 0 and f"wrote {tmp_path / 'figures' / 'run.svg'}" in out
    assert b"<svg" in (tmp_path / "figures" / "run.svg").read_bytes()[:1000]
    code, out, _ = _run(capsys, "plot", str(run_folder), "--format", "svg", "--out", str(tmp_path / "run"))
    assert code == 0 and (tmp_path / "run.svg").is_file()


def test_figures_are_plain_matplotlib_figures(run_folder, check_file):
    from matplotlib.figure import Figure

    from hybrid.domains import resolve
    from hybrid.model import load_task

    assert isinstance(run_figure(read_run(run_folder)), Figure)
    task = load_task(*resolve("kitchen", "boil-water-paper"))
    assert isinstance(check_figure(check_graph(task, read_check(check_file))), Figure)


def test_plot_check_colours_every_state_by_its_outcome(check_file, capsys, tmp_path):
    from hybrid.domains import resolve
    from hybrid.model import load_task

    out_file = tmp_path / "graph.png"
    code, out, err = _run(capsys, "plot", "--check", str(check_file), "--out", str(out_file), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert out_file.read_bytes()[:8] == PNG
    per_state = json.loads(check_file.read_text())["policy_check"]["per_state"]
    # a greedy check: one rollout per start state, so each outcome is exact
    assert data["counts"]["optimal"] == sum(r["cost_optimal"] == 1 for r in per_state)
    assert data["counts"]["fails"] == sum(r["reached"] == 0 for r in per_state)
    assert data["counts"]["longer"] == sum(r["reached"] == 1 and r["cost_optimal"] == 0 for r in per_state)
    space = explore(load_task(*resolve("kitchen", "boil-water-paper")))
    assert data["states"] == len(space.states) == sum(data["counts"].values())
    assert data["counts"]["goal"] == len(space.goal_states)


def test_a_plan_is_optimal_on_its_path_and_fails_off_it():
    """The plan policy of A*'s plan: optimal from each state the plan passes through, no action
    (a failure) anywhere else; the graph says so state by state."""
    from hybrid.model import load_task
    from hybrid.planning.planner import astar
    from hybrid.sim import simulator_of
    from hybrid.validate import PlanPolicy, check_policy

    task = load_task(*project_paths("kitchen", "boil-water"))
    plan = list(astar(task).plan)
    graph = check_graph(task, check_policy(task, PlanPolicy(task, plan)).to_dict())
    states = [task.initial_state]
    for op in plan[:-1]:
        states.append(simulator_of(task).successor(states[-1], op))
    path = {tuple(task.describe(s)) for s in states}
    for node in graph.nodes:
        if node.state in path:
            assert node.outcome == "optimal", node.state
        elif node.outcome != "goal":
            assert node.outcome in ("fails", "unchecked"), node.state
    assert graph.counts["optimal"] == len(plan)
    initial = [n for n in graph.nodes if n.initial]
    assert len(initial) == 1 and initial[0].distance == len(plan) and initial[0].x == -len(plan)


def test_state_outcome_takes_the_most_rollouts_and_the_worse_on_a_tie():
    assert state_outcome({"rollouts": 1, "reached": 1, "cost_optimal": 1}) == "optimal"
    assert state_outcome({"rollouts": 1, "reached": 1, "cost_optimal": 0}) == "longer"
    assert state_outcome({"rollouts": 1, "reached": 0, "cost_optimal": 0}) == "fails"
    assert state_outcome({"rollouts": 10, "reached": 9, "cost_optimal": 6}) == "optimal"
    assert state_outcome({"rollouts": 10, "reached": 8, "cost_optimal": 4}) == "longer"
    assert state_outcome({"rollouts": 4, "reached": 2, "cost_optimal": 2}) == "fails"
    assert set(OUTCOMES) == {"optimal", "longer", "fails"}


def test_moving_average():
    assert moving_average([1.0, 3.0, 5.0, 7.0], window=2) == [1.0, 2.0, 4.0, 6.0]
    assert moving_average([], window=3) == []


def test_a_folder_that_is_not_a_run_is_refused(capsys, tmp_path, run_folder):
    code, _, err = _run(capsys, "plot", str(tmp_path / "nowhere"))
    assert code == 3 and "no such run folder" in err and "Traceback" not in err
    code, _, err = _run(capsys, "plot", str(tmp_path))
    assert code == 3 and "not a run: it has no config.json" in err
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text((run_folder / "config.json").read_text())
    code, _, err = _run(capsys, "plot", str(broken))
    assert code == 3 and "no metrics.jsonl" in err
    lines = (run_folder / "metrics.jsonl").read_text().splitlines()
    (broken / "metrics.jsonl").write_text(
        "\n".join([*lines[:2], '{"kind": "train", "iter', *lines[2:]]) + "\n"
    )
    code, out, err = _run(capsys, "plot", str(broken), "--json")
    assert code == 3 and f"{broken / 'metrics.jsonl'}:3:" in err
    assert json.loads(out)["line"] == 3


def test_a_malformed_check_file_is_refused(capsys, tmp_path, run_folder, check_file):
    bad = tmp_path / "bad.json"
    bad.write_text('{"policy_check": {"per_state": [}')
    code, _, err = _run(capsys, "plot", "--check", str(bad))
    assert code == 3 and "not valid JSON" in err and f"{bad}:1:" in err
    code, _, err = _run(capsys, "plot", "--check", str(run_folder / "check.json"))
    assert code == 3 and "no per-state outcomes" in err and "hybrid check --policy RUNDIR" in err
    bad.write_text(json.dumps({"task": "kitchen/boil-water-paper", "per_state": [{"state": []}]}))
    code, _, err = _run(capsys, "plot", "--check", str(bad))
    assert code == 3 and "per_state entry 1" in err
    code, _, err = _run(capsys, "plot", "--check", str(tmp_path / "missing.json"))
    assert code == 3 and "not found" in err
    code, _, err = _run(capsys, "plot", "--check", str(check_file), "kitchen", "make-ramen-paper")
    assert code == 2 and "the check is of 'kitchen/boil-water-paper'" in err


def test_bad_output_options_are_refused_before_any_work(capsys, tmp_path):
    code, _, err = _run(capsys, "plot", str(tmp_path / "nowhere"), "--out", str(tmp_path / "x.pdf"))
    assert code == 2 and "neither in .png nor .svg" in err
    code, _, err = _run(capsys, "plot", str(tmp_path), "--out", "x.png", "--format", "svg")
    assert code == 2 and "is a .png file but --format is svg" in err
    code, _, err = _run(capsys, "plot")
    assert code == 2 and "RUNDIR, or --check" in err
    code, _, err = _run(capsys, "plot", "--check", "check.json", "--objective", "boil-water")
    assert code == 2 and "--objective needs its DOMAIN" in err


def test_a_run_without_test_episodes_yet_is_drawn(run_folder, capsys, tmp_path):
    """A run stopped before its first test episode: the curve alone, no estimates."""
    early = tmp_path / "early"
    early.mkdir()
    (early / "config.json").write_text((run_folder / "config.json").read_text())
    train = [line for line in (run_folder / "metrics.jsonl").read_text().splitlines() if '"train"' in line]
    (early / "metrics.jsonl").write_text("\n".join(train[:3]) + "\n")
    curves = read_run(early)
    assert len(curves.train) == 3 and curves.test == [] and curves.last_values is None
    code, out, err = _run(capsys, "plot", str(early), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["run"]["test_episodes"] == 0 and data["run"]["last_test"] is None
    assert (early / "curves.png").read_bytes()[:8] == PNG


def test_a_stochastic_check_colours_each_state_by_most_of_its_rollouts():
    import numpy as np

    from hybrid.model import load_task
    from hybrid.validate import check_policy

    task = load_task(*project_paths("kitchen", "boil-water-paper"))

    def random_policy(observation, info, rng):
        return int(rng.choice(np.flatnonzero(info["action_mask"])))

    check = check_policy(task, random_policy, rollouts=3, max_steps=12, rng=np.random.default_rng(0))
    data = check.to_dict()
    graph = check_graph(task, data)
    expected = {name: 0 for name in OUTCOMES}
    for row in data["per_state"]:
        expected[state_outcome(row)] += 1
    assert {name: graph.counts[name] for name in OUTCOMES} == expected
    assert sum(expected.values()) == check.states and expected["fails"] > 0 and expected["longer"] > 0


def test_the_same_figure_writes_the_same_svg(run_folder, tmp_path):
    from hybrid.plot import save

    for name in ("a.svg", "b.svg"):
        save(run_figure(read_run(run_folder)), tmp_path / name, "svg")
    assert (tmp_path / "a.svg").read_bytes() == (tmp_path / "b.svg").read_bytes()


def test_plot_check_of_a_run_folder_checks_it_first(run_folder, check_file, capsys, tmp_path):
    """--check RUNDIR: the run's greedy policy checked as `hybrid check --policy RUNDIR` checks it."""
    code, out, err = _run(capsys, "plot", "--check", str(run_folder), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["written"] == str(run_folder / "check.png") and (run_folder / "check.png").is_file()
    _, out, _ = _run(
        capsys, "plot", "--check", str(check_file), "--out", str(tmp_path / "from-file.png"), "--json"
    )
    assert data["counts"] == json.loads(out)["counts"]
    code, _, err = _run(capsys, "plot", "--check", str(run_folder), "kitchen", "boil-water-paper")
    assert code == 2 and "on its own task" in err
