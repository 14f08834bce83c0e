"""`hybrid train --policy relational`'s training options on the command line (hybrid/cli/general.py):
the named flags and ``--option NAME=VALUE`` for any field of GeneralOptions reach the run folder's
config; an unknown name, a value of the wrong type and an option given twice are refused with exit 2
and no traceback, before any problem is loaded."""

from __future__ import annotations

import json

import pytest

from hybrid.cli import main
from hybrid.cli.general import RECIPE_NAMES, named_options
from hybrid.errors import UsageError
from hybrid.general.generators import domain_file, write_problems
from hybrid.general.train import RECIPES, GeneralOptions

DOMAIN = str(domain_file("blocksworld"))


def test_named_flags_and_option_pairs_reach_the_runs_config(capsys, tmp_path):
    write_problems("blocksworld", 3, 2, seed=1, out=tmp_path / "train")
    run = tmp_path / "run"
    argv = ["train", DOMAIN, "--problems", str(tmp_path / "train"), "--policy", "relational"]
    argv += ["--steps", "3", "--readout", "additive", "--q-weight", "0", "--edge-weight", "0.5"]
    argv += ["--option", "loss=l1", "--option", "curriculum=true", "--out", str(run), "--json"]
    assert main(argv) == 0
    options = json.loads(capsys.readouterr().out)["options"]
    assert options["readout"] == "additive" and options["q_weight"] == 0.0 and options["edge_weight"] == 0.5
    assert options["loss"] == "l1" and options["curriculum"] is True and options["steps"] == 3
    assert json.loads((run / "config.json").read_text())["options"] == options


def test_a_diverging_training_is_reported_and_its_json_stays_json(capsys, tmp_path):
    """A learning rate of 5 drives the loss to NaN: the run is kept, stderr warns with a way out,
    and --json says "diverged": true with the losses as null (JSON has no NaN)."""
    write_problems("blocksworld", 3, 3, seed=1, out=tmp_path / "train")
    argv = ["train", DOMAIN, "--problems", str(tmp_path / "train"), "--policy", "relational"]
    argv += ["--steps", "120", "--layers", "2", "--option", "learning_rate=5", "--seed", "0"]
    assert main([*argv, "--out", str(tmp_path / "run"), "--json"]) == 0
    captured = capsys.readouterr()

    def no_constants(name):
        raise AssertionError(f"{name} in the JSON")

    training = json.loads(captured.out, parse_constant=no_constants)["training"]
    assert training["diverged"] is True and training["final_loss"] is None
    assert "training diverged" in captured.err and "learning_rate" in captured.err
    assert (tmp_path / "run" / "config.json").is_file()
    sane = ["--steps", "3", "--seed", "0", "--json"]
    assert (
        main(["train", DOMAIN, "--problems", str(tmp_path / "train"), "--policy", "relational", *sane]) == 0
    )
    captured = capsys.readouterr()
    assert json.loads(captured.out)["training"]["diverged"] is False and "diverged" not in captured.err


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--option", "nosuch=1"], "--option nosuch: no such training option"),
        (["--option", "steps=many"], "--option steps=many: steps takes an integer"),
        (["--option", "curriculum=maybe"], "curriculum takes true or false"),
        (["--option", "loss"], "is not NAME=VALUE"),
        (["--q-weight", "0", "--option", "q_weight=1"], "q_weight is given twice"),
        (["--readout", "sum"], "unknown readout 'sum'"),
    ],
)
def test_bad_training_options_exit_2_without_traceback(capsys, tmp_path, extra, message):
    argv = ["train", DOMAIN, "--problems", str(tmp_path / "missing"), "--policy", "relational", *extra]
    assert main(argv) == UsageError.exit_code
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


@pytest.mark.parametrize(
    "extra",
    [
        ["--unlabelled", "somewhere"],
        ["--unlabelled-sizes", "8"],
        ["--recipe", "bellman"],
        ["--option", "loss=l1"],
    ],
)
def test_a_general_option_on_a_one_problem_run_is_refused(capsys, extra):
    assert (
        main(["train", "kitchen", "boil-water-paper", "--iterations", "10", *extra]) == UsageError.exit_code
    )
    err = capsys.readouterr().err
    assert "general policy's training" in err and "--policy relational" in err and "Traceback" not in err


def test_every_field_of_the_options_can_be_named():
    given = {"width": "8", "learning_rate": "0.01", "readout": "additive", "curriculum": "no"}
    assert named_options([f"{k}={v}" for k, v in given.items()], GeneralOptions) == {
        "width": 8,
        "learning_rate": 0.01,
        "readout": "additive",
        "curriculum": False,
    }
    assert named_options(["learning-rate=0.5"], GeneralOptions) == {"learning_rate": 0.5}


def test_unlabelled_problems_reach_the_bellman_term_and_a_lone_weight_is_refused(capsys, tmp_path):
    write_problems("blocksworld", 3, 2, seed=1, out=tmp_path / "train")
    write_problems("blocksworld", 6, 1, seed=2, out=tmp_path / "big")
    argv = ["train", DOMAIN, "--problems", str(tmp_path / "train"), "--policy", "relational"]
    argv += ["--steps", "3", "--layers", "2", "--width", "8", "--json"]
    bellman = [
        "--option",
        "bellman_weight=1",
        "--option",
        "bellman_refresh=1",
        "--option",
        "bellman_keep=all",
    ]
    assert main([*argv, *bellman, "--unlabelled", str(tmp_path / "big")]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["options"]["bellman_weight"] == 1.0
    assert len(data["training"]["unlabelled"]) == 1 and data["training"]["unlabelled_states"] >= 1
    assert main([*argv, *bellman]) == UsageError.exit_code
    err = capsys.readouterr().err
    assert "needs both bellman_weight > 0 and unlabelled problems" in err and "Traceback" not in err


def test_unlabelled_sizes_generate_the_bellman_terms_problems_seeded(capsys, tmp_path):
    """--unlabelled-sizes alone: the domain's generator draws --unlabelled-count problems of each size
    (kept in the run folder's unlabelled/), the Bellman term reads them with weight 1, and the same
    seed draws the same problems and trains the same weights."""
    write_problems("blocksworld", 3, 2, seed=1, out=tmp_path / "train")
    argv = ["train", DOMAIN, "--problems", str(tmp_path / "train"), "--policy", "relational"]
    argv += ["--steps", "3", "--layers", "2", "--width", "8", "--json", "--unlabelled-sizes", "5,6"]
    argv += ["--unlabelled-count", "2", "--option", "bellman_refresh=1", "--option", "bellman_keep=all"]
    runs = [tmp_path / "a", tmp_path / "b"]
    for run in runs:
        assert main([*argv, "--seed", "3", "--out", str(run)]) == 0
        data = json.loads(capsys.readouterr().out)
    assert data["options"]["bellman_weight"] == 1.0 and data["training"]["unlabelled_states"] >= 1
    assert data["training"]["unlabelled_sizes"] == [5, 6] and data["training"]["unlabelled_count"] == 2
    files = sorted(p.relative_to(runs[0]) for p in (runs[0] / "unlabelled").rglob("*.pddl"))
    assert [str(p.parent) for p in files] == ["unlabelled/size-5"] * 2 + ["unlabelled/size-6"] * 2
    for name in files:
        assert (runs[0] / name).read_text() == (runs[1] / name).read_text()
    assert (runs[0] / "weights.pt").read_bytes() == (runs[1] / "weights.pt").read_bytes()
    other = tmp_path / "c"
    assert main([*argv, "--seed", "4", "--out", str(other)]) == 0
    assert (other / files[0]).read_text() != (runs[0] / files[0]).read_text()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--unlabelled-sizes", "8,x"], "not sizes separated by commas"),
        (["--unlabelled-sizes", "1"], "blocksworld problems need a size of at least 2"),
        (["--unlabelled-sizes", "8", "--option", "bellman_weight=0"], "needs both bellman_weight > 0"),
    ],
)
def test_bad_unlabelled_sizes_exit_2_without_traceback(capsys, tmp_path, extra, message):
    write_problems("blocksworld", 3, 1, seed=1, out=tmp_path / "train")
    argv = ["train", DOMAIN, "--problems", str(tmp_path / "train"), "--policy", "relational", *extra]
    assert main([*argv, "--steps", "1", "--layers", "1", "--width", "4"]) == UsageError.exit_code
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_the_bellman_recipe_is_one_flag_its_values_overridable_and_needs_unlabelled_problems(
    capsys, tmp_path
):
    """--recipe bellman sets the recipe's options (a flag beside it wins); without unlabelled
    problems it is refused with exit 2 and the hint to give them."""
    assert tuple(RECIPES) == RECIPE_NAMES
    write_problems("blocksworld", 3, 2, seed=1, out=tmp_path / "train")
    argv = ["train", DOMAIN, "--problems", str(tmp_path / "train"), "--policy", "relational"]
    argv += ["--recipe", "bellman", "--steps", "2", "--width", "8", "--layers", "2", "--json"]
    small = ["--unlabelled-sizes", "4", "--unlabelled-count", "1", "--option", "bellman_refresh=1"]
    assert main([*argv, *small]) == 0
    options = json.loads(capsys.readouterr().out)["options"]
    assert {k: options[k] for k in RECIPES["bellman"] if k != "layers"} == {
        k: v for k, v in RECIPES["bellman"].items() if k != "layers"
    }
    assert options["layers"] == 2  # --layers beside the recipe wins
    assert main(argv) == UsageError.exit_code
    err = capsys.readouterr().err
    assert "needs both bellman_weight > 0 and unlabelled problems" in err and "Traceback" not in err


def test_training_and_checking_into_a_pipe_print_progress_lines(tmp_path):
    """stderr not a terminal: `hybrid train --policy relational` and `hybrid check --problems` show
    their bars as plain lines (no carriage returns), as the factored `hybrid train` does."""
    import subprocess
    import sys

    train = write_problems("blocksworld", 3, 2, seed=1, out=tmp_path / "train")
    test = write_problems("blocksworld", 4, 1, seed=2, out=tmp_path / "test")
    hybrid = [sys.executable, "-m", "hybrid.cli"]
    run = tmp_path / "run"
    flags = ["--policy", "relational", "--steps", "20", "--out", str(run)]
    done = subprocess.run(
        [*hybrid, "train", str(domain_file("blocksworld")), "--problems", *map(str, train), *flags],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stderr.splitlines()
    assert any(line.startswith("labelling: 100% 2/2") for line in lines), lines
    assert any(line.startswith("training: 100% 20/20") for line in lines), lines
    assert "\r" not in done.stderr
    done = subprocess.run(
        [*hybrid, "check", str(run), "--problems", *map(str, test), "--optimal-limit", "5"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode in (0, 15), done.stderr
    assert "\r" not in done.stderr and "coverage" in done.stdout
