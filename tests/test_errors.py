"""Bad input: each message is pinned, with its file, line and exit code."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hybrid.errors import (
    InputFileError,
    PDDLSemanticError,
    PDDLSyntaxError,
    UnsupportedFeatureError,
    UsageError,
)
from hybrid.model import load_task

from .conftest import ROOT, project_paths

DOMAIN, PROBLEM = project_paths("gripper", "balls-2")


def _load(tmp_path, domain_edit=None, problem_edit=None):
    d = DOMAIN.read_text()
    p = PROBLEM.read_text()
    if domain_edit is not None:
        d = d.replace(*domain_edit) if isinstance(domain_edit, tuple) else domain_edit
    if problem_edit is not None:
        p = p.replace(*problem_edit) if isinstance(problem_edit, tuple) else problem_edit
    (tmp_path / "domain.pddl").write_text(d)
    (tmp_path / "problem.pddl").write_text(p)
    return load_task(tmp_path / "domain.pddl", tmp_path / "problem.pddl", use_cache=False)


CASES = [
    # (id, error class, domain edit, problem edit, message pattern, file, line)
    (
        "unclosed-paren",
        PDDLSyntaxError,
        ("(free ?g - gripper)", "(free ?g - gripper"),
        None,
        r"'\(' opened here is never closed",
        "domain",
        7,
    ),
    (
        "stray-paren",
        PDDLSyntaxError,
        None,
        ("(:goal", ")(:goal"),
        r"text after the closing '\)'|unexpected '\)'",
        "problem",
        6,
    ),
    (
        "undefined-predicate",
        PDDLSemanticError,
        ("(at-robby ?to)", "(at-robot ?to)"),
        None,
        r"undefined predicate 'at-robot'",
        "domain",
        13,
    ),
    (
        "undefined-predicate-in-init",
        PDDLSemanticError,
        None,
        ("(free left)", "(fre left)"),
        r"undefined predicate 'fre'",
        "problem",
        5,
    ),
    (
        "undefined-type",
        PDDLSemanticError,
        ("(?from - room ?to - room)", "(?from - place ?to - room)"),
        None,
        r"undefined type 'place'",
        "domain",
        11,
    ),
    (
        "undefined-object",
        PDDLSemanticError,
        None,
        ("(free left)", "(free lefty)"),
        r"undefined object 'lefty'",
        "problem",
        5,
    ),
    (
        "wrong-arity",
        PDDLSemanticError,
        None,
        ("(free left)", "(free left right)"),
        r"predicate 'free' takes 1 argument\(s\), found 2",
        "problem",
        5,
    ),
    (
        "wrong-arity-in-domain",
        PDDLSemanticError,
        ("(not (free ?g))", "(not (free ?g ?r))"),
        None,
        r"predicate 'free' takes 1 argument\(s\), found 2",
        "domain",
        18,
    ),
    (
        "type-mismatch",
        PDDLSemanticError,
        None,
        ("(free left)", "(free rooma)"),
        r"argument 1 of 'free' must be of type gripper, but 'rooma' is of type room",
        "problem",
        5,
    ),
    (
        "unbound-variable",
        PDDLSemanticError,
        ("(at-robby ?to)", "(at-robby ?too)"),
        None,
        r"variable \?too is not bound here",
        "domain",
        13,
    ),
    (
        "domain-mismatch",
        PDDLSemanticError,
        None,
        ("(:domain gripper)", "(:domain grippers)"),
        r"this problem is for domain 'grippers', but the domain file defines 'gripper'",
        "problem",
        3,
    ),
    (
        "unknown-requirement",
        PDDLSyntaxError,
        (":equality", ":equalities"),
        None,
        r"unknown requirement ':equalities'",
        "domain",
        3,
    ),
    (
        "numeric-requirement",
        UnsupportedFeatureError,
        (":equality", ":numeric-fluents"),
        None,
        r"unsupported PDDL feature: numeric fluents \(requirement :numeric-fluents\)",
        "domain",
        3,
    ),
    (
        "durative-action",
        UnsupportedFeatureError,
        ("(:action move", "(:durative-action move"),
        None,
        r"unsupported PDDL feature: durative actions",
        "domain",
        10,
    ),
    (
        "functions",
        UnsupportedFeatureError,
        (
            "(carry ?b - ball ?g - gripper))",
            "(carry ?b - ball ?g - gripper)) (:functions (held-by ?b - ball) - gripper)",
        ),
        None,
        r"object fluents \(a function of type gripper\)",
        "domain",
        8,
    ),
    (
        "numeric-effect",
        UnsupportedFeatureError,
        ("(not (at-robby ?from))", "(decrease (total-cost) 1)"),
        None,
        r"numeric fluents \(a numeric effect 'decrease' other than \(increase \(total-cost\) \.\.\.\)\)",
        "domain",
        13,
    ),
    (
        "nested-when",
        PDDLSyntaxError,
        ("(at-robby ?to)", "(when (at-robby ?from) (when (at-robby ?from) (at-robby ?to)))"),
        None,
        r"'when' nested inside 'when' is not PDDL",
        "domain",
        13,
    ),
    (
        "domain-for-problem",
        PDDLSyntaxError,
        None,
        DOMAIN.read_text(),
        r"this is a domain file, but a problem file was expected",
        "problem",
        2,
    ),
    ("empty-file", PDDLSyntaxError, "", None, r"the file is empty", "domain", 1),
    (
        "missing-goal",
        PDDLSyntaxError,
        None,
        ("(:goal (and (at ball1 roomb) (at ball2 roomb)))", ""),
        r"the problem has no \(:goal \.\.\.\) section",
        "problem",
        2,
    ),
    (
        "probabilistic-effect",
        UnsupportedFeatureError,
        ("(at-robby ?to)", "(probabilistic 0.9 (at-robby ?to))"),
        None,
        r"unsupported PDDL feature: probabilistic effects",
        "domain",
        13,
    ),
    (
        "probabilistic-requirement",
        UnsupportedFeatureError,
        (":equality", ":equality :probabilistic-effects"),
        None,
        r"unsupported PDDL feature: probabilistic effects \(requirement :probabilistic-effects\)",
        "domain",
        3,
    ),
    (
        "oneof-effect",
        UnsupportedFeatureError,
        ("(at-robby ?to)", "(oneof (at-robby ?to) (at-robby ?from))"),
        None,
        r"unsupported PDDL feature: non-deterministic effects \(oneof\)",
        "domain",
        13,
    ),
    (
        "probabilistic-init",
        UnsupportedFeatureError,
        None,
        ("(free left)", "(probabilistic 0.5 (free left))"),
        r"unsupported PDDL feature: probabilistic effects in :init",
        "problem",
        5,
    ),
    (
        "dash-glued-to-type",
        PDDLSyntaxError,
        ("(?from - room ?to - room)", "(?from -room ?to - room)"),
        None,
        r"expected a variable such as \?x, found '-room'",
        "domain",
        11,
    ),
    (
        "dash-glued-to-object",
        PDDLSyntaxError,
        None,
        ("rooma roomb - room", "rooma roomb -room"),
        r"'-room' is not a valid object",
        "problem",
        4,
    ),
    (
        "either-type",
        UnsupportedFeatureError,
        (
            "(?b - ball ?r - room ?g - gripper)\n    :precondition (and (at",
            "(?b - (either ball room) ?r - room ?g - gripper)\n    :precondition (and (at",
        ),
        None,
        r"\(either \.\.\.\) types",
        "domain",
        16,
    ),
]


@pytest.mark.parametrize(
    ("case", "cls", "domain_edit", "problem_edit", "pattern", "file", "line"),
    CASES,
    ids=[c[0] for c in CASES],
)
def test_bad_input_message(tmp_path, case, cls, domain_edit, problem_edit, pattern, file, line):
    with pytest.raises(cls, match=pattern) as info:
        _load(tmp_path, domain_edit, problem_edit)
    error = info.value
    assert error.location is not None
    assert error.location.path.endswith(f"{file}.pddl"), error.location
    assert error.location.line == line, str(error)
    assert type(error).exit_code == cls.exit_code


def test_glued_dash_hints_the_space():
    for case in ("dash-glued-to-type", "dash-glued-to-object"):
        entry = next(c for c in CASES if c[0] == case)
        with pytest.raises(PDDLSyntaxError) as info:
            _load_case(entry)
        assert info.value.hint.startswith("put a space after the dash: '- room'"), info.value.hint


def _load_case(entry):
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as folder:
        return _load(Path(folder), entry[2], entry[3])


def test_missing_file(tmp_path):
    with pytest.raises(InputFileError, match="domain file not found") as info:
        load_task(tmp_path / "nope.pddl", PROBLEM)
    assert info.value.exit_code == 3


def test_object_named_like_a_predicate_is_read(boil_water):
    """unified-planning alone rejects the preposition 'on' beside the predicate 'on'."""
    assert ("on", "preposition") in boil_water.objects
    assert "(keep kettle sink on)" in {op.name for op in boil_water.operators}


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "hybrid.cli", *args], capture_output=True, text=True, cwd=ROOT
    )


@pytest.mark.parametrize(
    ("args", "code", "pattern"),
    [
        (
            ["inspect", "kitchen", "boil-waterr"],
            UsageError.exit_code,
            "domain 'kitchen' has no problem named 'boil-waterr'",
        ),
        (["inspect", "kitchn", "boil-water"], UsageError.exit_code, "no domain named 'kitchn'"),
        (
            ["inspect", "missing/domain.pddl", "p.pddl"],
            InputFileError.exit_code,
            "missing/domain.pddl: domain file not found",
        ),
        (["inspect", "/", "p.pddl"], InputFileError.exit_code, "this folder has no domain.pddl"),
        (
            ["plan", "kitchen", "boil-water", "--node-limit", "0"],
            UsageError.exit_code,
            "--node-limit must be at least 1",
        ),
        (
            ["plan", "kitchen", "boil-water", "--planner", "bfs", "--heuristic", "hmax"],
            UsageError.exit_code,
            "--heuristic applies to --planner astar, astar-python or wastar, not bfs",
        ),
        (
            ["explore", "kitchen", "boil-water", "--gamma", "2"],
            UsageError.exit_code,
            "--gamma must be in [0, 1)",
        ),
        (
            ["plan", "kitchen", "boil-water", "--out", "/nonexistent-dir/x.plan"],
            InputFileError.exit_code,
            "cannot write the plan",
        ),
        (
            ["plan", "kitchen", "boil-water", "--planner", "nope"],
            UsageError.exit_code,
            "invalid choice: 'nope'",
        ),
    ],
)
def test_cli_usage_errors(args, code, pattern):
    result = _cli(*args)
    assert result.returncode == code, result.stderr
    assert pattern in result.stderr
    assert "Traceback" not in result.stderr
    as_json = _cli(*args, "--json")
    assert json.loads(as_json.stdout)["exit_code"] == code


def test_cli_pddl_error_has_location_and_no_traceback(tmp_path):
    (tmp_path / "d.pddl").write_text(DOMAIN.read_text().replace("(at-robby ?to)", "(at-robot ?to)"))
    result = _cli("inspect", str(tmp_path / "d.pddl"), str(PROBLEM))
    assert result.returncode == PDDLSemanticError.exit_code == 5
    assert "d.pddl:13:" in result.stderr and "undefined predicate 'at-robot'" in result.stderr
    assert "did you mean 'at-robby'?" in result.stderr
    assert "Traceback" not in result.stderr
    as_json = _cli("inspect", str(tmp_path / "d.pddl"), str(PROBLEM), "--json")
    data = json.loads(as_json.stdout)
    assert data["error"] == "pddl-semantic" and data["line"] == 13 and data["exit_code"] == 5


def test_unclosed_define_with_hanging_indentation(tmp_path):
    """Continuation lines indented less than the '(' they continue (pddlgym's navigation
    domains) do not hide which list is unclosed: here the (define ...) itself."""
    domain = DOMAIN.read_text().replace(
        "    :precondition (and (at-robby ?from) (not (= ?from ?to)))",
        "    :precondition (and (at-robby ?from)\n        (not (= ?from ?to)))",
    )
    assert domain.rstrip().endswith(")")
    domain = domain.rstrip()[:-1]
    with pytest.raises(PDDLSyntaxError, match=r"'\(' opened here is never closed") as info:
        _load(tmp_path, domain)
    assert (info.value.location.line, info.value.location.column) == (2, 1)


def test_a_malformed_file_that_declares_an_unsupported_feature_is_refused_for_the_feature(tmp_path):
    """pddlgym's navigation domains declare :probabilistic-effects and lack a ')': fixing the
    parenthesis would not make them load, so the feature is named (exit 6), the syntax error too."""
    domain = DOMAIN.read_text().replace(":equality", ":equality :probabilistic-effects").rstrip()[:-1]
    with pytest.raises(
        UnsupportedFeatureError, match=r"probabilistic effects \(requirement :probabilistic-effects\)"
    ) as info:
        _load(tmp_path, domain)
    assert info.value.location.line == 3 and info.value.exit_code == 6
    assert "also malformed" in info.value.hint and "never closed" in info.value.hint
    with pytest.raises(PDDLSyntaxError, match=r"never closed"):  # without the requirement: syntax
        _load(tmp_path, DOMAIN.read_text().rstrip()[:-1])
