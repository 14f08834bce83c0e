"""`hybrid train`, `hybrid check`, `hybrid act` as a user calls them."""

from __future__ import annotations

import json

import pytest

from hybrid.cli import main

from .conftest import write_lock_task


def _run(capsys, *args) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One short boil-water-paper run, shared by the tests below."""
    folder = tmp_path_factory.mktemp("runs") / "bw"
    code = main(
        [
            "train",
            "kitchen",
            "boil-water-paper",
            "--groups",
            "grounded",
            "--iterations",
            "3000",
            "--seed",
            "0",
            "--out",
            str(folder),
            "--json",
        ]
    )
    return code, folder


def test_train_json_has_the_documented_keys(trained, capsys):
    code, folder = trained
    capsys.readouterr()
    data = json.loads((folder / "result.json").read_text())
    for key in ("success", "first_success_iteration", "optimal", "plan", "iterations", "seconds"):
        assert key in data
    assert code in (0, 12)
    for name in ("config.json", "metrics.jsonl", "checkpoint.pt", "plan.txt", "verdict.json", "check.json"):
        assert (folder / name).is_file(), name
    config = json.loads((folder / "config.json").read_text())["config"]
    assert config["net"] == "drl2" and config["estimate"] == "local" and config["groups"] == "grounded"


def test_check_and_act_read_the_run(trained, capsys):
    _, folder = trained
    capsys.readouterr()
    code, out, _ = _run(capsys, "check", str(folder), "--json")
    data = json.loads(out)
    assert set(data) >= {"plan", "verdict", "policy_check"}
    assert data["policy_check"]["states"] > 0
    check = data["policy_check"]
    expected = 12 if not data["verdict"]["reaches_goal"] else 0 if check["reaches_goal"] == 1.0 else 15
    assert code == expected  # the exit code judges the policy from every checked state, not one plan
    code, out, _ = _run(capsys, "check", str(folder), "--require", "optimal", "--json")
    expected = 12 if not data["verdict"]["reaches_goal"] else 0 if check["optimal"] == 1.0 else 15
    assert code == expected
    code, out, _ = _run(capsys, "act", str(folder), "--json")
    steps = json.loads(out)["steps"]
    assert steps and {"state", "action", "q", "reward"} <= set(steps[0])


def test_act_labels_each_q_by_its_group_and_value(trained, capsys):
    _, folder = trained
    capsys.readouterr()
    _, out, _ = _run(capsys, "act", str(folder), "--json")
    steps = json.loads(out)["steps"]
    groups = json.loads((folder / "config.json").read_text())["group_names"]
    for row in steps:
        labelled = row["q_by_group"]
        assert [g["q"] for g in labelled] == row["q"]
        assert [g["group"] for g in labelled] == groups[: len(labelled)]
        assert [g["value"] for g in labelled] == row["action"].strip("()").split()  # schema, then its objects
    _, out, _ = _run(capsys, "act", str(folder))
    first = steps[0]["q_by_group"]
    assert "  ".join(f"{g['group']}={g['value']} {g['q']:.4f}" for g in first) in out


@pytest.mark.parametrize(
    ("args", "message", "exit_code"),
    [
        (["--net", "drl9"], "invalid choice: 'drl9'", 2),
        (["--objective", "no-such-objective"], "no-such-objective", None),
        (["--iterations", "0"], "iterations must be at least 1", 2),
    ],
)
def test_train_bad_options_are_clear_errors(capsys, args, message, exit_code):
    code, _, err = _run(capsys, "train", "kitchen", "boil-water-paper", *args)
    assert message in err
    assert "Traceback" not in err
    assert code != 0 and (exit_code is None or code == exit_code)


def test_train_plans_its_reference_first_and_says_so(capsys):
    code, _, err = _run(
        capsys, "train", "kitchen", "boil-water-paper", "--iterations", "50", "--stop", "none"
    )
    assert code in (0, 12)
    lines = err.splitlines()
    assert lines[1] == "planning the reference: hybrid's A* (LM-cut), at most 300 s ..."
    assert lines[2].startswith("reference: an optimal plan of 7 steps (")


def test_train_refuses_a_task_beyond_the_planner_before_training(capsys, tmp_path):
    """No optimal plan within --reference-limit: exit 11 at once, with what to do, and no run
    folder; a goal no plan reaches: exit 10."""
    code, _, _ = _run(
        capsys, "generate", "blocksworld", "--size", "20", "--count", "1", "--out", str(tmp_path / "p")
    )
    assert code == 0
    (problem,) = sorted((tmp_path / "p").glob("*.pddl"))
    out_dir = tmp_path / "run"
    code, out, err = _run(
        capsys,
        "train",
        "blocksworld",
        str(problem),
        "--reference-limit",
        "0.2",
        "--out",
        str(out_dir),
        "--json",
    )
    assert code == 11 and "Traceback" not in err
    data = json.loads(out)
    assert data["exit_code"] == 11 and "no optimal plan within 0.2 s" in data["message"]
    assert "--reference-limit" in data["hint"] and "--policy relational" in data["hint"]
    assert not out_dir.exists()
    domain, locked = write_lock_task(tmp_path)
    code, _, err = _run(capsys, "train", str(domain), str(locked))
    assert code == 10 and "no plan reaches the goal" in err and "training:" not in err
    code, _, err = _run(capsys, "train", "kitchen", "boil-water-paper", "--reference-limit", "0")
    assert code == 2 and "--reference-limit must be a positive number" in err


def test_check_names_a_missing_run(capsys, tmp_path):
    code, _, err = _run(capsys, "check", str(tmp_path / "nothing"))
    assert code == 3 and "not a complete run folder" in err


def test_ctrl_c_keeps_a_run_that_resumes(tmp_path):
    """SIGINT mid-run: exit 130, a checkpoint, and --resume finishes the run."""
    import signal
    import subprocess
    import sys
    import time

    folder = tmp_path / "run"
    command = [
        sys.executable,
        "-m",
        "hybrid.cli",
        "train",
        "kitchen",
        "boil-water-paper",
        "--stop",
        "none",
        "--iterations",
        "200000",
        "--out",
        str(folder),
    ]
    process = subprocess.Popen(  # SIGINT as a terminal's Ctrl-C finds it (a background job ignores it)
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 120
    while not (folder / "metrics.jsonl").exists() and time.time() < deadline:
        time.sleep(0.2)
    time.sleep(1.0)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert "--resume" in err and (folder / "checkpoint.pt").is_file()
    saved = json.loads((folder / "config.json").read_text())
    saved["config"]["iterations"] = json.loads((folder / "trainer.json").read_text())["iteration"] + 300
    (folder / "config.json").write_text(json.dumps(saved))
    code = main(["train", "kitchen", "boil-water-paper", "--out", str(folder), "--resume", "--json"])
    assert code in (0, 12) and (folder / "result.json").is_file()


@pytest.mark.parametrize(
    "command",
    [
        ["train", "kitchen", "boil-water-paper", "--iterations", "-5"],
        ["demo", "--iterations", "-5"],
    ],
)
def test_a_bad_option_is_refused_before_torch_is_imported(command):
    """Argument checks come before the heavy imports: a bad --iterations is refused at once."""
    import subprocess
    import sys

    probe = f"import sys; from hybrid.cli import main; code = main({command!r}); print(code, 'torch' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert done.stdout.split() == ["2", "False"], done.stderr
    assert "iterations must be at least 1, got -5" in done.stderr


def test_the_presets_hybrid_by_default_and_the_papers_exactly():
    from hybrid.errors import UsageError
    from hybrid.learn.config import DEFAULT_PRESET, PRESETS, TrainConfig

    assert DEFAULT_PRESET == "hybrid" and set(PRESETS) == {"hybrid", "paper"}
    assert TrainConfig.preset("paper") == TrainConfig()  # the study trains TrainConfig's defaults
    ours = TrainConfig.preset()
    assert ours.stop == "optimal-policy" and ours.starts == "reachable" and ours.mask == "applicable"
    assert ours.demonstrations and ours.demo_batch and ours.margin
    assert ours.iterations < TrainConfig().iterations == 150_000
    assert TrainConfig.preset("hybrid", seed=3, demonstrations=7).demonstrations == 7
    with pytest.raises(UsageError, match="unknown preset 'fast'"):
        TrainConfig.preset("fast")


def test_train_preset_paper_trains_the_papers_configuration(capsys):
    from hybrid.learn.config import TrainConfig

    args = ["kitchen", "boil-water-paper", "--preset", "paper", "--iterations", "200", "--stop", "none"]
    code, out, _ = _run(capsys, "train", *args, "--json")
    data = json.loads(out)
    assert data["preset"] == "paper" and code in (0, 12)
    assert data["config"] == TrainConfig(iterations=200, stop="none").to_dict()
    assert data["policy_check"]["states"] == 118


def test_progress_lines_show_the_bars_state_as_lines_and_pass_other_text():
    import io

    from hybrid.cli.progress import ProgressLines

    out = io.StringIO()
    lines = ProgressLines(out, every=3600.0)
    lines.write("\rtraining:  10%|#         | 10/100 [00:01<00:09, 10.0it/s]")  # the first: shown
    lines.write("\rtraining:  20%|##        | 20/100 [00:02<00:08, 10.0it/s]")  # within the interval: held
    lines.write("a warning")
    lines.write("\n")  # print's newline is not the bar's
    lines.write("\rtraining: 100%|##########| 100/100 [00:10<00:00, 10.0it/s]   ")
    lines.write("\n")  # the bar closes: its last state
    assert out.getvalue().splitlines() == [
        "training:  10% 10/100 [00:01<00:09, 10.0it/s]",
        "a warning",
        "training: 100% 100/100 [00:10<00:00, 10.0it/s]",
    ]


def test_train_into_a_pipe_says_its_stop_rule_then_prints_progress_lines():
    """stderr not a terminal: the stop rule and cap first, then plain progress lines (no bar)."""
    import subprocess
    import sys

    command = [sys.executable, "-m", "hybrid.cli", "train", "kitchen", "boil-water-paper"]
    done = subprocess.run(
        [*command, "--iterations", "300", "--stop", "none"], capture_output=True, text=True, timeout=300
    )
    assert done.returncode in (0, 12), done.stderr
    err = done.stderr.splitlines()
    assert err[0].startswith("hybrid train: kitchen/boil-water-paper, the hybrid preset; stop rule: none")
    assert err[0].endswith("cap 300 iterations")
    assert any(line.startswith("training: 100% 300/300") for line in err), err
    assert "\r" not in done.stderr
    assert "the policy: optimal from" in done.stdout and "reachable states" in done.stdout


def test_train_on_a_task_too_large_to_enumerate_shows_its_sampled_start_states(tmp_path):
    """A task of more than 20,000 states: the policy check's sampled start states are each an A*
    search before the first iteration, and a pipe gets a progress line for them (it was silent)."""
    import subprocess
    import sys

    from hybrid.general.generators import domain_file, write_problems

    # 7 blocks: 37,633 arrangements of the table, more with a block held
    (problem,) = write_problems("blocksworld", 7, 1, 1, tmp_path)
    command = [sys.executable, "-m", "hybrid.cli", "train", str(domain_file("blocksworld")), str(problem)]
    done = subprocess.run(
        [*command, "--iterations", "30", "--check-sample", "20", "--demonstrations", "5"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode in (0, 12), done.stderr
    err = done.stderr.splitlines()
    assert "a sample of 20 on a task of more than 20,000" in err[0]
    sampled = [line for line in err if line.startswith("policy check: optimal plans from sampled states")]
    assert sampled and "20/20" in sampled[-1], err
    assert err.index(sampled[-1]) < next(i for i, line in enumerate(err) if line.startswith("training:"))


@pytest.mark.parametrize(
    ("command", "message"),
    [
        (["check", "no-such-run", "--check-sample", "0"], "--check-sample must be at least 1, got 0"),
        (["act", "no-such-run", "--steps", "-1"], "--steps must be at least 1, got -1"),
        (["train", "kitchen", "boil-water-paper", "--check-sample", "0"], "check_sample must be at least 1"),
    ],
)
def test_counts_are_refused_before_torch_is_imported(command, message):
    import subprocess
    import sys

    probe = f"import sys; from hybrid.cli import main; code = main({command!r}); print(code, 'torch' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert done.stdout.split() == ["2", "False"], done.stderr
    assert message in done.stderr


@pytest.mark.parametrize("command", ["train", "check", "act"])
def test_help_names_the_presets_and_prints(command, capsys):
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    if command == "train":
        assert "--preset {hybrid,paper}" in out and "--preset paper: first-optimal" in out
