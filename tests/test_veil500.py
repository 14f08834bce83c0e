"""VEIL-500 at full scale: the tellmedave domain, the import, the replay and the goals.

Tests that need the corpus read it from ../shared/data/veil500 and skip when it is absent; nothing
derived from it is written outside pytest's temporary folders.
"""

from __future__ import annotations

import pytest

from hybrid.domains import find_domain, resolve
from hybrid.model import load_task
from hybrid.objectives import find_objective, load_objectives, task_for_objective
from hybrid.planning.exact import explore
from hybrid.registry import plan

from .conftest import VEIL

needs_veil = pytest.mark.skipif(
    not (VEIL / "data.xml").is_file(), reason=f"VEIL-500 not found at {VEIL} (../shared/data/veil500)"
)

CORPUS_OBJECTIVES = {
    "Boiling Water",
    "Making Affogato",
    "Clean the Kitchen",
    "Prepare Room for Game Night",
    "Making Ramen",
    "Make Breakfast",
    "Prepare Room for Study Night",
    "Clean the Room",
    "Prepare Room for Movie Night",
    "Prepare Room for Party",
}


@pytest.mark.parametrize(
    ("problem", "atoms", "operators", "states"),
    [("boil-water-paper", 10, 8, 120), ("make-ramen-paper", 21, 19, 6417)],
)
def test_the_learners_paper_size_kitchen_problems_keep_their_size(problem, atoms, operators, states):
    """The tellmedave action set lives in its own domain so that these stay as the paper has them."""
    task = load_task(*resolve("kitchen", problem), use_cache=False)
    assert (len(task.atoms), len(task.operators), len(explore(task).states)) == (atoms, operators, states)


def test_tellmedave_objectives_cover_the_corpus():
    objectives = load_objectives(find_domain("tellmedave"))
    assert {o.veil500 for o in objectives.values()} == CORPUS_OBJECTIVES


def _solved_optimally(name: str) -> None:
    task = task_for_objective(find_objective("tellmedave", name))
    result = plan(task)
    assert result.optimal and result.length, name
    state = task.initial_state
    for op in result.plan:
        assert task.operators[op].applicable(state)
        state = task.operators[op].apply(state)
    assert task.goal_reached(state), name


@pytest.mark.parametrize("name", sorted(load_objectives(find_domain("tellmedave"))))
def test_tellmedave_objectives_are_solved_optimally(name):
    _solved_optimally(name)


def test_tellmedave_semantics_on_the_small_kitchen():
    """The tap fills what stands on the sink; a lit burner heats; an open door cannot be opened again."""
    task = task_for_objective(find_objective("tellmedave", "boiling-water"))

    def run(names):
        state = task.initial_state
        for name in names:
            op = task.operators[task.operator(name)]
            if not op.applicable(state):
                return None
            state = op.apply(state)
        return set(task.describe(state))

    filled = run(
        ["(move_to kettle)", "(grasp kettle)", "(move_to sink)", "(keep kettle sink on)", "(turn sinkknob)"]
    )
    assert "(state kettle water)" in filled and "(state sinkknob switched_on)" in filled
    heated = run(
        [
            "(move_to kettle)",
            "(grasp kettle)",
            "(move_to stovefire_1)",
            "(keep kettle stovefire_1 on)",
            "(turn stoveknob_1)",
        ]
    )
    assert "(state kettle hot)" in heated and "(near robot stove)" in heated
    assert run(["(move_to fridge)", "(open fridgeleftdoor)", "(open fridgeleftdoor)"]) is None  # already open
    assert run(["(move_to fridge)", "(open fridgeleftdoor)", "(move_to icecream_1)", "(grasp icecream_1)"])


# -- the corpus's action words in our names (no corpus needed) ---------------------------------


def _room():
    from hybrid.veil500.rooms import Room, RoomObject

    names = "kettle stovefire_2 stove sink spoon_1 mug_1 tv_1 tv_1remote_1 tv_1remote_1channelupbutton tv_1powerbutton"
    room = Room(
        "kitchen1", "kitchen", 1, "kitchen/kitchen1.xml", [RoomObject(n, n, None, {}) for n in names.split()]
    )
    room.items = {"kettle", "spoon_1", "mug_1", "tv_1remote_1"}
    return room


@pytest.mark.parametrize(
    ("words", "action"),
    [
        ("keep Kettle On StoveFire_2", "(keep kettle stovefire_2 on)"),
        ("keep Mug_1 Inside Sink", "(keep mug_1 sink in)"),
        ("moveto Stove", "(move_to stove)"),
        ("press Tv_1PowerButton", "(press_button tv_1powerbutton)"),
        ("press Tv_1Remote_1ChannelUpButton", "(press_channel_up tv_1remote_1channelupbutton)"),
        ("add IceCreamScoop Mug_1", "(add_scoop spoon_1 mug_1)"),
        ("pour Mug_1", "(pour_out mug_1)"),
        ("pour Kettle Mug_1", "(pour kettle mug_1)"),
    ],
)
def test_corpus_actions_in_our_names(words, action):
    from hybrid.veil500.importer import translate

    assert translate(tuple(words.split()), _room()).action == action


@pytest.mark.parametrize(
    ("words", "note"),
    [
        ("wait", "wait: no action of ours"),
        ("press PowerButton", "no object powerbutton in kitchen1"),
        ("keep Kettle Near Sink", "keep relation 'Near'"),
        ("juggle Kettle", "unknown action 'juggle'"),
    ],
)
def test_corpus_actions_without_ours_say_why(words, note):
    from hybrid.veil500.importer import translate

    step = translate(tuple(words.split()), _room())
    assert step.action is None and step.note.startswith(note)


# -- the corpus at full scale ------------------------------------------------------------------


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    if not (VEIL / "data.xml").is_file():
        pytest.skip(f"VEIL-500 not found at {VEIL} (../shared/data/veil500)")
    from hybrid.veil500.importer import import_corpus

    return import_corpus(VEIL, tmp_path_factory.mktemp("veil500"))


@needs_veil
def test_import_writes_20_rooms_and_448_plans(imported):
    from hybrid.plans import read_plan

    out = imported.folder
    assert len(list((out / "problems").glob("*.pddl"))) == 20
    assert len(list((out / "plans").glob("*.plan"))) == len(imported.samples) == 448
    summary = imported.summary()
    assert summary["actions"] == 8776 and summary["waits"] == 101 and summary["untranslated"] == 1
    kitchen = load_task(out / "domain.pddl", out / "problems" / "kitchen1.pddl")
    assert all(36 <= room["objects"] <= 41 for room in imported.rooms.values())
    names = {name for name, _ in kitchen.objects}
    assert {"kettle", "stovefire_2", "sinkknob", "fridgeleftdoor"} <= names
    steps = read_plan(
        out / imported.samples[0].plan_file,
        load_task(out / "domain.pddl", out / "problems" / f"{imported.samples[0].room}.pddl"),
    )
    assert len(steps) == sum(1 for s in imported.samples[0].steps if s.action)


@needs_veil
def test_every_imported_plan_file_reads_back(imported):
    """A multi-line instruction is written as one comment per line: every plan file parses, with
    one step per translated corpus action (27 files failed at line 3 when it was one comment)."""
    from hybrid.plans import read_plan

    out = imported.folder
    tasks = {
        room: load_task(out / "domain.pddl", out / "problems" / f"{room}.pddl") for room in imported.rooms
    }
    multi_line = 0
    for sample in imported.samples:
        multi_line += "\n" in sample.text
        steps = read_plan(out / sample.plan_file, tasks[sample.room])
        assert len(steps) == sum(1 for step in sample.steps if step.action), sample.plan_file
    assert multi_line >= 27


def test_plan_text_comments_every_line_of_the_instruction(tmp_path):
    from hybrid.plans import read_plan
    from hybrid.veil500.importer import ImportedSample, Step, _plan_text

    sample = ImportedSample(
        7,
        12,
        " Boiling Water",
        "kitchen",
        "fill the kettle\n(move it) to the stove\n\nturn it on",
        (Step("moveto sink", "(move_to sink)"),),
    )
    text = _plan_text(sample, "data.xml")
    assert "; fill the kettle\n; (move it) to the stove\n;\n; turn it on\n" in text
    task = load_task(*resolve("tellmedave", "kitchen"))
    plan = tmp_path / "7.plan"
    plan.write_text(text, encoding="utf-8")
    assert [step.schema for step in read_plan(plan, task)] == ["move_to"]


@needs_veil
def test_initial_relations_follow_the_nearest_holder_rule(imported):
    relations = set(imported.rooms["kitchen1"]["relations"])
    assert "(in icecream_1 fridge)" in relations  # the ice cream stands in the fridge
    assert not any(r.endswith(" sink)") or r.endswith(" microwave)") for r in relations)  # excluded
    assert "(on pillow_1 shelf_1)" in set(imported.rooms["livingroom1"]["relations"])


@needs_veil
def test_partial_corpus_folder_is_a_clear_error(tmp_path, capsys):
    import shutil

    from hybrid.cli import main
    from hybrid.errors import InputFileError
    from hybrid.veil500.importer import import_corpus

    partial = tmp_path / "veil"
    shutil.copytree(VEIL, partial)
    (partial / "Environments" / "kitchen" / "kitchen4.xml").unlink()
    with pytest.raises(InputFileError, match=r"lacks 1 kitchen environment file\(s\): kitchen4.xml"):
        import_corpus(partial, tmp_path / "out")
    assert main(["veil500", "import", str(tmp_path / "nowhere"), str(tmp_path / "out")]) == 3
    assert "Traceback" not in capsys.readouterr().err
    assert main(["veil500", "replay", str(tmp_path)]) == 3
    assert "not a VEIL-500 import" in capsys.readouterr().err


@needs_veil
def test_replay_accounts_for_every_sequence(imported):
    from hybrid.veil500.sequence_replay import replay_import

    strict = replay_import(imported.folder)
    lenient = replay_import(imported.folder, implied_moves=True)
    assert strict.clean >= 200 and lenient.clean >= 370  # 223 and 380 when written
    for report in (strict, lenient):
        assert report.clean + len(report.failures) == 448
        assert sum(n for _, n, _ in report.causes()) == len(report.failures)
    for sample in lenient.samples[:60]:  # a clean replay is a valid run of the room's task
        task = lenient.tasks[sample.sample.room]
        state = task.initial_state
        for op in sample.operators:
            assert task.operators[op].applicable(state)
            state = task.operators[op].apply(state)
        assert state == sample.final_state
        if sample.failure:
            assert sample.failure.missing and 1 <= sample.failure.step <= len(sample.sample.steps)


@needs_veil
def test_goals_from_annotations_and_the_optimum_beside_them(imported):
    from hybrid.veil500.goals import goals_report

    report = goals_report(imported.folder, time_limit=2.0, rooms={"livingroom1"})
    solved = [v for v in report.verdicts if v.optimal_length is not None]
    assert solved and report.verdicts
    for verdict in solved:
        assert verdict.goal and verdict.optimal_length <= verdict.human_length
        assert verdict.optimal == (verdict.optimal_length == verdict.human_length)
    assert {row["room"] for row in report.table()} == {"livingroom1"}


@needs_veil
def test_the_distinct_goals_are_the_sequences_goals_once_each(imported):
    from hybrid.veil500.goals import distinct_goals, sequence_goals
    from hybrid.veil500.sequence_replay import replay_import

    replay = replay_import(imported.folder, implied_moves=True)
    chosen, skipped = sequence_goals(replay)
    assert len(chosen) + sum(skipped.values()) == len(replay.samples)
    distinct = distinct_goals(replay)
    assert set(distinct) == {(sr.sample.room, goal) for sr, goal in chosen}
    assert all(goal != (0, 0) for _, goal in distinct)


@needs_veil
def test_cli_import_and_replay_print_json(imported, tmp_path, capsys):
    import json

    from hybrid.cli import main

    assert main(["veil500", "import", str(VEIL), str(tmp_path / "out"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["samples"] == 448
    assert main(["veil500", "replay", str(imported.folder), "--implied-moves", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["sequences"] == 448 and data["clean"] + data["failed"] == 448
    assert data["implied_moves"] and data["moves_added"] > 0
    assert all(f["missing"] and f["cause"] for f in data["failures"])
