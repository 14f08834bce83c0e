"""PDDL from elsewhere: hybrid's own reader against unified-planning's, and what other planners
accept (sections out of order, one name in several namespaces, undeclared parent types, nested
forall effects, byte-order marks)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import warnings

import pytest
from hypothesis import HealthCheck, given, settings

from hybrid.errors import HybridError, InputFileError, PDDLSyntaxError, PDDLWarning, UnsupportedFeatureError
from hybrid.model import load_task, load_task_with_report
from hybrid.model.ground import ground
from hybrid.model.parse import parse_files, parse_texts

from .conftest import ROOT, ipc_params, ipc_paths, project_paths, project_problems
from .test_fuzz import mutated


def _both_readers(domain_path, problem_path):
    ours = ground(parse_files(domain_path, problem_path).lifted)
    theirs = ground(parse_files(domain_path, problem_path, reader="unified-planning").lifted)
    return ours, theirs


def _assert_same_task(ours, theirs):
    """The same grounded task, order included: atoms, operators (masks, conditional effects),
    initial state and goal."""
    for field in dataclasses.fields(ours):
        if field.compare:
            assert getattr(ours, field.name) == getattr(theirs, field.name), field.name


@pytest.mark.parametrize(("domain", "problem"), project_problems())
def test_own_reader_gives_unified_plannings_task_on_project_domains(domain, problem):
    _assert_same_task(*_both_readers(*project_paths(domain, problem)))


@pytest.mark.parametrize("case", ipc_params())
def test_own_reader_gives_unified_plannings_task_on_ipc_cases(case):
    _assert_same_task(*_both_readers(*ipc_paths(case)))


def test_importing_the_model_does_not_import_unified_planning():
    code = (
        "import sys, hybrid.model, hybrid.model.parse; "
        "from hybrid.model import load_task; "
        "load_task('domains/kitchen/domain.pddl', 'domains/kitchen/problems/boil-water.pddl', use_cache=False); "
        "print(sorted(m for m in sys.modules if m.startswith('unified_planning')))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True
    )
    assert result.stdout.strip() == "[]"


def test_up_problem_is_read_on_first_use():
    parsed = parse_files(*project_paths("gripper", "balls-2"))
    assert "up_problem" not in parsed.__dict__
    assert {a.name for a in parsed.up_problem.actions} == {"move", "pick", "drop"}


# -- files written the way people write them ---------------------------------------------------


def _write(folder, domain, problem, name="x"):
    d, p = folder / f"{name}-domain.pddl", folder / f"{name}-problem.pddl"
    d.write_text(domain)
    p.write_text(problem)
    return d, p


def _plan_length(task):
    from hybrid.planning.planner import Status, astar

    result = astar(task)
    assert result.status is Status.SOLVED
    return result.length


FERRY = """(define (domain ferry) (:requirements :strips :typing)
  (:types car place)
  (:predicates (at ?c - car ?p - place) (at-ferry ?p - place))
  (:action sail :parameters (?from ?to - place) :precondition (at-ferry ?from)
    :effect (and (at-ferry ?to) (not (at-ferry ?from))))
  (:action carry :parameters (?c - car ?from ?to - place)
    :precondition (and (at ?c ?from) (at-ferry ?from))
    :effect (and (at ?c ?to) (at-ferry ?to) (not (at ?c ?from)) (not (at-ferry ?from)))))"""
GOAL_FIRST = """(define (problem goal-first) (:domain ferry)
  (:goal (and (at c1 b)))
  (:objects a b - place c1 - car)
  (:init (at c1 a) (at-ferry a)))"""


IN_ORDER = """(define (problem in-order) (:domain ferry)
  (:objects a b - place c1 - car)
  (:init (at c1 a) (at-ferry a))
  (:goal (at c1 b)))"""


def test_problem_sections_in_any_order_with_a_warning(tmp_path):
    paths = _write(tmp_path, FERRY, GOAL_FIRST)
    with pytest.warns(PDDLWarning, match=r"section :goal is out of order") as caught:
        task, report = load_task_with_report(*paths, use_cache=False)
    assert caught[0].message.location.line == 2 and caught[0].message.location.path.endswith("problem.pddl")
    assert [w.message for w in report.warnings] == [caught[0].message.message]
    assert _plan_length(task) == 1
    # unified-planning refuses this order: its reader gets the sections in grammar order
    with pytest.warns(PDDLWarning):
        _assert_same_task(*_both_readers(*paths))


def test_domain_sections_in_any_order_with_a_warning(tmp_path):
    domain = FERRY.replace(
        "(:types car place)\n  (:predicates (at ?c - car ?p - place) (at-ferry ?p - place))",
        "(:predicates (at ?c - car ?p - place) (at-ferry ?p - place))\n  (:types car place)",
    )
    paths = _write(tmp_path, domain, IN_ORDER)
    with pytest.warns(PDDLWarning, match=r"section :predicates is out of order"):
        _assert_same_task(*_both_readers(*paths))


def test_a_section_twice_is_still_an_error(tmp_path):
    paths = _write(tmp_path, FERRY, GOAL_FIRST.replace("(:init", "(:goal (at c1 a)) (:init"))
    with pytest.raises(PDDLSyntaxError, match=r"section :goal appears twice"):
        load_task(*paths, use_cache=False)


BOXES = """(define (domain boxes) (:requirements :strips :typing)
  (:types box)
  (:predicates (box ?x - box) (grab ?x - box) (held ?x - box))
  (:action grab :parameters (?x - box) :precondition (and (box ?x) (grab ?x)) :effect (held ?x)))"""
BOXES_PROBLEM = """(define (problem one) (:domain boxes)
  (:objects box grab - box)
  (:init (box box) (grab box) (box grab))
  (:goal (held box)))"""


def test_one_name_as_type_predicate_action_and_object(tmp_path):
    """`box` is a type, a predicate and an object; `grab` an action, a predicate and an object."""
    paths = _write(tmp_path, BOXES, BOXES_PROBLEM)
    task = load_task(*paths, use_cache=False)
    assert [op.name for op in task.operators] == ["(grab box)"]
    assert _plan_length(task) == 1
    parsed = parse_files(*paths)
    assert parsed.checked.aliases == {"box_1": "box", "grab_1": "grab", "box_2": "box", "grab_2": "grab"}
    ours, theirs = _both_readers(*paths)
    _assert_same_task(ours, theirs)
    up = parsed.up_problem
    assert {o.name for o in up.all_objects} == {"box_2", "grab_2"}
    assert {a.name for a in up.actions} == {"grab_1"}
    checked = parsed.checked
    assert (checked.reader_name("action", "grab"), checked.reader_name("object", "grab")) == (
        "grab_1",
        "grab_2",
    )
    assert checked.reader_name("object", "free") == "free"


def test_baseline_maps_every_renamed_name_back(tmp_path):
    pytest.importorskip("up_fast_downward")
    from baselines import BASELINES
    from hybrid.planning.planner import Status

    paths = _write(tmp_path, BOXES, BOXES_PROBLEM)
    task = load_task(*paths, use_cache=False)
    result = BASELINES["fd"](task, parsed=parse_files(*paths))
    assert result.status is Status.SOLVED, result
    assert [task.operators[i].name for i in result.plan] == ["(grab box)"]


def test_undeclared_parent_type_is_a_type_under_object(tmp_path):
    domain = FERRY.replace("(:types car place)", "(:types car - vehicle place)")
    paths = _write(tmp_path, domain, IN_ORDER)
    with pytest.warns(
        PDDLWarning, match=r"parent type 'vehicle' is not declared; read as a type under object"
    ):
        task = load_task(*paths, use_cache=False)
    assert ("vehicle", "object") in task.types and ("car", "vehicle") in task.types
    assert _plan_length(task) == 1
    with pytest.warns(PDDLWarning):
        _assert_same_task(*_both_readers(*paths))


NESTED_FORALL = """(define (domain paint) (:requirements :typing :conditional-effects)
  (:types row col)
  (:predicates (painted ?r - row ?c - col) (ready) (broken ?c - col))
  (:action paint-all :parameters () :precondition (ready)
    :effect (forall (?r - row) (forall (?c - col) (when (not (broken ?c)) (painted ?r ?c))))))"""
NESTED_PROBLEM = """(define (problem grid) (:domain paint)
  (:objects r1 r2 - row c1 c2 - col)
  (:init (ready) (broken c2))
  (:goal (and (painted r1 c1) (painted r2 c1))))"""


def test_nested_forall_in_an_effect_is_supported(tmp_path):
    task = load_task(*_write(tmp_path, NESTED_FORALL, NESTED_PROBLEM), use_cache=False)
    (op,) = task.operators
    after = op.apply(task.initial_state)
    assert sorted(task.describe(after)) == ["(painted r1 c1)", "(painted r2 c1)"]  # (ready) is static
    assert _plan_length(task) == 1


def test_nested_forall_reaches_the_baselines_flattened(tmp_path):
    """unified-planning's reader refuses a forall nested in a forall; it is given the effect
    written out flat, so both readers agree and Fast Downward plans it."""
    paths = _write(tmp_path, NESTED_FORALL, NESTED_PROBLEM)
    parsed = parse_files(*paths)
    assert (
        "(forall (?r - row ?c - col) (when (not (broken ?c)) (painted ?r ?c)))" in parsed.checked.domain_text
    )
    _assert_same_task(*_both_readers(*paths))
    pytest.importorskip("up_fast_downward")
    from baselines import BASELINES
    from hybrid.planning.planner import Status

    task = load_task(*paths, use_cache=False)
    result = BASELINES["fd"](task, parsed=parsed)
    assert result.status is Status.SOLVED and result.length == 1, result


def test_what_unified_planning_cannot_read_is_unsupported_for_the_baselines(tmp_path, monkeypatch):
    """A file hybrid reads and unified-planning's reader (the baselines') refuses: exit 6 naming
    the reader, not exit 5 as if the PDDL were wrong."""
    from unified_planning.io import PDDLReader

    def refuse(self, domain, problem=None):
        raise ValueError("Nested forall on effects are not supported.")

    monkeypatch.setattr(PDDLReader, "parse_problem_string", refuse)
    parsed = parse_files(*_write(tmp_path, FERRY, IN_ORDER))
    with pytest.raises(
        UnsupportedFeatureError, match=r"unified-planning's reader cannot read this file: Nested forall"
    ) as info:
        _ = parsed.up_problem
    assert info.value.exit_code == 6 and "hybrid's own planners" in info.value.hint


def test_nested_forall_reusing_a_bound_name_does_not_capture(tmp_path):
    domain = NESTED_FORALL.replace(
        ":parameters () :precondition (ready)\n    :effect (forall (?r - row) (forall (?c - col)",
        ":parameters (?c - col) :precondition (ready)\n    :effect (forall (?r - row) "
        "(when (broken ?c) (forall (?c - col)",
    ).replace("(painted ?r ?c))))))", "(painted ?r ?c)))))))")
    domain = domain.replace("(when (not (broken ?c)) (painted ?r ?c))", "(painted ?r ?c)")
    task = load_task(*_write(tmp_path, domain, NESTED_PROBLEM), use_cache=False)
    by_name = {op.name: op for op in task.operators}
    # only (paint-all c2) sees (broken ?c) true; it then paints every row and column
    painted = sorted(
        a for a in task.describe(by_name["(paint-all c2)"].apply(task.initial_state)) if "painted" in a
    )
    assert painted == ["(painted r1 c1)", "(painted r1 c2)", "(painted r2 c1)", "(painted r2 c2)"]
    assert by_name["(paint-all c1)"].apply(task.initial_state) == task.initial_state


GRIPPER_LIKE = """(define (domain d) (:requirements :strips :typing) (:types ball)
  (:predicates (free ?b - ball) (done))
  (:action take :parameters (?obj -ball) :precondition (free ?obj) :effect (done)))"""


def test_a_dash_glued_to_a_type_gets_a_hint(tmp_path):
    problem = "(define (problem p) (:domain d) (:objects b - ball) (:init (free b)) (:goal (done)))"
    with pytest.raises(PDDLSyntaxError, match=r"found '-ball'") as info:
        load_task(*_write(tmp_path, GRIPPER_LIKE, problem), use_cache=False)
    assert "put a space after the dash: '- ball'" in info.value.hint
    assert info.value.location.line == 3


def test_probabilistic_effects_are_named(tmp_path):
    domain = """(define (domain coin) (:requirements :strips)
  (:predicates (heads) (tails) (ready))
  (:action toss :parameters () :precondition (ready)
    :effect (probabilistic 0.5 (heads) 0.5 (tails))))"""
    problem = "(define (problem p) (:domain coin) (:init (ready)) (:goal (heads)))"
    with pytest.raises(
        UnsupportedFeatureError, match=r"^.*unsupported PDDL feature: probabilistic effects"
    ) as info:
        load_task(*_write(tmp_path, domain, problem), use_cache=False)
    assert info.value.exit_code == 6 and info.value.location.line == 4
    declared = domain.replace("(:requirements :strips)", "(:requirements :strips :probabilistic-effects)")
    with pytest.raises(
        UnsupportedFeatureError, match=r"probabilistic effects \(requirement :probabilistic-effects\)"
    ):
        load_task(*_write(tmp_path, declared, problem), use_cache=False)


def test_a_byte_order_mark_is_skipped(tmp_path):
    domain, problem = project_paths("gripper", "balls-2")
    d, p = tmp_path / "domain.pddl", tmp_path / "problem.pddl"
    d.write_bytes(b"\xef\xbb\xbf" + domain.read_bytes())
    p.write_bytes(b"\xef\xbb\xbf" + problem.read_bytes())
    assert load_task(d, p, use_cache=False) == load_task(domain, problem, use_cache=False)
    # also when the text is handed over directly, and to unified-planning's reader
    parsed = parse_texts("\ufeff" + domain.read_text(), "\ufeff" + problem.read_text())
    assert ground(parsed.lifted) == ground(parse_files(domain, problem, reader="unified-planning").lifted)
    assert not parsed.checked.domain_text.startswith("\ufeff")


def test_a_file_that_is_not_utf8_gets_its_line(tmp_path):
    domain, problem = project_paths("gripper", "balls-2")
    text = domain.read_bytes().replace(b"(:predicates", b"; caf\xe9\n(:predicates", 1)
    d = tmp_path / "domain.pddl"
    d.write_bytes(text)
    with pytest.raises(InputFileError, match=r"domain file is not UTF-8 text: byte 0xe9") as info:
        load_task(d, problem, use_cache=False)
    assert info.value.location.line == text[: text.index(b"\xe9")].count(b"\n") + 1
    assert (
        info.value.location.column
        == len(text.split(b"\n")[info.value.location.line - 1].split(b"\xe9")[0]) + 1
    )
    assert info.value.exit_code == 3


def test_a_problem_name_that_starts_with_a_digit_is_accepted(tmp_path):
    """pddlgym's spannerlearning problems are called `0`, `1`...; Fast Downward reads them."""
    paths = _write(tmp_path, FERRY, IN_ORDER.replace("(problem in-order)", "(problem 0)"))
    with pytest.warns(PDDLWarning, match=r"problem name '0' does not start with a letter"):
        task = load_task(*paths, use_cache=False)
    assert task.problem_name == "0"
    with pytest.warns(PDDLWarning):
        parsed = parse_files(*paths)
    assert parsed.up_problem.name == "problem-0"
    with pytest.warns(PDDLWarning):
        _assert_same_task(*_both_readers(*paths))


# -- both readers on mutated files --------------------------------------------------------------


@settings(
    max_examples=80,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(mutated())
def test_mutated_files_both_readers_agree_when_both_read_them(pair):
    """Where hybrid's reader and unified-planning's both accept a mutated file, they ground it to
    the same task; hybrid may accept more (it reads what unified-planning refuses), never less
    without saying why."""
    domain, problem = pair
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            ours = ground(parse_texts(domain, problem, "domain.pddl", "problem.pddl").lifted)
        except HybridError:
            return
        try:
            lifted = parse_texts(
                domain, problem, "domain.pddl", "problem.pddl", reader="unified-planning"
            ).lifted
        except UnsupportedFeatureError:
            return  # unified-planning's reader refuses it; hybrid's planners still read it
        _assert_same_task(ours, ground(lifted))


def test_action_fields_in_any_order_with_a_warning(tmp_path):
    domain = FERRY.replace(
        ":parameters (?from ?to - place) :precondition (at-ferry ?from)\n"
        "    :effect (and (at-ferry ?to) (not (at-ferry ?from))))",
        ":effect (and (at-ferry ?to) (not (at-ferry ?from)))\n"
        "    :precondition (at-ferry ?from) :parameters (?from ?to - place))",
    )
    assert domain != FERRY
    paths = _write(tmp_path, domain, IN_ORDER)
    with pytest.warns(PDDLWarning, match=r":effect of action 'sail' is out of order") as caught:
        task = load_task(*paths, use_cache=False)
    assert caught[0].message.location.line == 4
    assert "(sail a b)" in {op.name for op in task.operators}
    with pytest.warns(PDDLWarning):
        _assert_same_task(*_both_readers(*paths))  # unified-planning gets the fields in order


def test_an_action_field_twice_is_an_error(tmp_path):
    domain = FERRY.replace(
        ":precondition (at-ferry ?from)", ":precondition (at-ferry ?from) :precondition (at-ferry ?to)"
    )
    with pytest.raises(PDDLSyntaxError, match=r":precondition appears twice in action 'sail'"):
        load_task(*_write(tmp_path, domain, IN_ORDER), use_cache=False)


def test_sections_and_fields_out_of_order_together(tmp_path):
    """Spans nest: an action out of order inside a domain whose sections are out of order."""
    domain = FERRY.replace(
        "(:types car place)\n  (:predicates (at ?c - car ?p - place) (at-ferry ?p - place))",
        "(:predicates (at ?c - car ?p - place) (at-ferry ?p - place))\n  (:types car place)",
    ).replace(
        ":parameters (?from ?to - place) :precondition (at-ferry ?from)",
        ":precondition (at-ferry ?from) :parameters (?from ?to - place)",
    )
    paths = _write(tmp_path, domain, GOAL_FIRST)
    with pytest.warns(PDDLWarning) as caught:
        ours, theirs = _both_readers(*paths)
    assert len({str(w.message) for w in caught}) == 3
    _assert_same_task(ours, theirs)
