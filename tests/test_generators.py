"""The problem generators (hybrid.general.generators) and `hybrid generate`: valid PDDL that hybrid's
reader and unified-planning's read, seeded, sizes honoured, small problems solved by hybrid's A* and
by Fast Downward with the same optimal length, blocks-world states drawn uniformly."""

from __future__ import annotations

import importlib.util
import json
from collections import Counter

import numpy as np
import pytest

from hybrid.cli import main
from hybrid.errors import UsageError
from hybrid.general.generators import (
    GENERATORS,
    blocksworld_state_count,
    domain_file,
    generate_problem,
    generate_problems,
    gripper_optimal_length,
    random_towers,
    write_problems,
)
from hybrid.model import load_task
from hybrid.model.parse import parse_files
from hybrid.planning.planner import Limits, Status, astar, execute

DOMAINS = list(GENERATORS)
SIZE_TYPE = {  # the type whose objects the size counts
    "blocksworld": "block",
    "gripper": "ball",
    "ferry": "car",
    "miconic": "passenger",
    "logistics": "package",
    "childsnack": "child",
}
HAS_FAST_DOWNWARD = importlib.util.find_spec("up_fast_downward") is not None


def _write(tmp_path, problem):
    path = tmp_path / f"{problem.name}.pddl"
    path.write_text(problem.text)
    return path


@pytest.mark.parametrize("domain", DOMAINS)
@pytest.mark.parametrize("size", [2, 4])
def test_valid_pddl_read_by_hybrid_and_unified_planning(tmp_path, domain, size):
    problem = generate_problem(domain, size, np.random.default_rng(size), name=f"{domain}-x")
    path = _write(tmp_path, problem)
    task = load_task(domain_file(domain), path, use_cache=False)
    assert task.problem_name == f"{domain}-x" and not task.goal_reached(task.initial_state)
    parsed = parse_files(domain_file(domain), path, reader="unified-planning")
    up_objects = {o.name for o in parsed.up_problem.all_objects}
    assert {name for name, _ in task.objects} == up_objects
    if domain in SIZE_TYPE:
        typed = [o for o in parsed.up_problem.all_objects if o.type.name == SIZE_TYPE[domain]]
        assert len(typed) == size
    else:  # visitall: a size x size grid
        assert len(parsed.up_problem.all_objects) == size * size


@pytest.mark.parametrize("domain", DOMAINS)
def test_same_seed_same_text_other_seed_other_text(domain):
    first = [p.text for p in generate_problems(domain, 4, 3, seed=7)]
    again = [p.text for p in generate_problems(domain, 4, 3, seed=7)]
    other = [p.text for p in generate_problems(domain, 4, 3, seed=8)]
    assert first == again
    assert first != other
    assert len(set(first)) > 1  # the problems of one call differ from one another too


@pytest.mark.parametrize("domain", DOMAINS)
def test_small_problems_solved_optimally_by_hybrid_and_fast_downward(tmp_path, domain):
    if not HAS_FAST_DOWNWARD:
        pytest.skip("up-fast-downward is not installed (pip install -e .[planners])")
    from baselines.classical import fast_downward

    problem = generate_problems(domain, 3 if domain != "visitall" else 2, 1, seed=3)[0]
    task = load_task(domain_file(domain), _write(tmp_path, problem), use_cache=False)
    ours = astar(task, Limits(seconds=30))
    theirs = fast_downward(task, Limits(seconds=60))
    assert ours.status is Status.SOLVED and ours.optimal and theirs.status is Status.SOLVED
    assert task.goal_reached(execute(task, theirs.plan)[-1])
    assert ours.length == theirs.length > 0


def test_gripper_closed_form_is_the_optimum(tmp_path):
    rng = np.random.default_rng(0)
    for size in range(1, 6):
        for layout in ({}, {"all_in_first_room": True}):
            problem = generate_problem("gripper", size, rng, name=f"g{size}", **layout)
            task = load_task(domain_file("gripper"), _write(tmp_path, problem), use_cache=False)
            assert astar(task, Limits(seconds=30)).length == problem.optimal_length
    assert gripper_optimal_length("rooma", 4, 0) == 11  # the IPC problem of 4 balls
    assert gripper_optimal_length("roomb", 0, 0) == 0


def test_blocksworld_states_uniform():
    assert [blocksworld_state_count(n) for n in range(7)] == [1, 1, 3, 13, 73, 501, 4051]
    rng = np.random.default_rng(0)
    draws = 13 * 400
    counts = Counter(
        tuple(sorted(tuple(tower) for tower in random_towers(["a", "b", "c"], rng))) for _ in range(draws)
    )
    assert len(counts) == 13  # every state of three blocks appears
    assert all(300 <= count <= 500 for count in counts.values()), counts  # 400 expected, sd about 19
    big = random_towers([f"b{i}" for i in range(300)], rng)
    assert sorted(block for tower in big for block in tower) == sorted(f"b{i}" for i in range(300))


def test_sizes_and_options_honoured():
    rng = np.random.default_rng(1)
    text = generate_problem("miconic", 3, rng, floors=7).text
    assert text.count(" - floor") == 1 and "f7" in text and "f8" not in text
    text = generate_problem("logistics", 5, rng, cities=4, airplanes=2).text
    assert "city4 - city" in text and "plane2 - airplane" in text
    text = generate_problem("visitall", 3, rng).text
    assert "cell-2-2" in text and "cell-3-0" not in text


def test_bad_domain_size_count_seed_refused():
    rng = np.random.default_rng(0)
    with pytest.raises(UsageError, match="no problem generator for domain 'sokoban'"):
        generate_problem("sokoban", 3, rng)
    with pytest.raises(UsageError, match=r"blocksworld problems need a size of at least 2 \(blocks\), not 1"):
        generate_problem("blocksworld", 1, rng)
    with pytest.raises(UsageError, match="would have over 100,000 objects"):
        generate_problem("visitall", 1000, rng)
    with pytest.raises(UsageError, match="ferry needs at least 2 locations, not 1"):
        generate_problem("ferry", 2, rng, locations=1)
    with pytest.raises(UsageError, match="does not take these options"):
        generate_problem("visitall", 2, rng, floors=3)
    with pytest.raises(UsageError, match="the count must be at least 1, not 0"):
        generate_problems("gripper", 2, 0, seed=0)
    with pytest.raises(UsageError, match="the seed must be 0 or more, not -1"):
        generate_problems("gripper", 2, 1, seed=-1)


def test_write_problems_refuses_a_file_as_folder(tmp_path):
    target = tmp_path / "file"
    target.write_text("x")
    with pytest.raises(Exception, match="the output path is a file, not a folder"):
        write_problems("ferry", 2, 1, 0, target)


def test_cli_generate_writes_the_same_files_for_the_same_seed(capsys, tmp_path):
    code = main(
        [
            "generate",
            "gripper",
            "--size",
            "3",
            "--count",
            "2",
            "--seed",
            "5",
            "--out",
            str(tmp_path / "a"),
            "--json",
        ]
    )
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["size_meaning"] == "balls" and len(data["problems"]) == 2
    assert data["problems"][0]["name"] == "gripper-3-001" and data["problems"][0]["optimal_length"] > 0
    main(["generate", "gripper", "--size", "3", "--count", "2", "--seed", "5", "--out", str(tmp_path / "b")])
    out = capsys.readouterr().out
    assert "wrote 2 gripper problems of 3 balls (seed 5)" in out
    for name in ("gripper-3-001.pddl", "gripper-3-002.pddl"):
        assert (tmp_path / "a" / name).read_text() == (tmp_path / "b" / name).read_text()


def test_cli_generate_bad_input_exits_2_without_traceback(capsys, tmp_path):
    code = main(["generate", "sokoban", "--size", "3", "--out", str(tmp_path), "--json"])
    captured = capsys.readouterr()
    assert code == 2 and json.loads(captured.out)["error"] == "usage"
    assert "generators exist for: blocksworld, gripper" in captured.err and "Traceback" not in captured.err
    code = main(["generate", "visitall", "--size", "1", "--out", str(tmp_path)])
    assert code == 2 and "at least 2 (cells per side of the grid)" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing written


@pytest.mark.parametrize("domain", ["ferry", "miconic", "visitall", "logistics", "childsnack"])
def test_example_problems_are_the_generators_output(domain):
    folder = domain_file(domain).parent / "problems"
    examples = sorted(folder.glob("*.pddl"))
    assert len(examples) == 2
    for path in examples:
        size = int(path.stem.rsplit("-", 1)[1])
        comment = f"an example: the problem `hybrid generate {domain} --size {size} --seed 0` draws first"
        problem = generate_problem(domain, size, np.random.default_rng(0), name=path.stem, comment=comment)
        assert path.read_text() == problem.text


def test_hybrid_generate_starts_without_torch(tmp_path):
    """The generators are pure PDDL writing: `hybrid generate` never imports torch (the general
    policy's package imports it only when a policy is trained, loaded or run)."""
    import subprocess
    import sys

    code = (
        "import sys; from hybrid.cli import main; "
        f"code = main(['generate', 'gripper', '--size', '3', '--out', {str(tmp_path)!r}, '--json']); "
        "sys.exit(code if 'torch' not in sys.modules else 99)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert len(list(tmp_path.glob("*.pddl"))) == 1


def _count_of(text: str, type_name: str) -> int:
    line = next(line for line in text.splitlines() if line.endswith(f" - {type_name}"))
    return len(line.split()) - 2


@pytest.mark.parametrize(
    "domain, counted, type_name",
    [
        ("logistics", "cities", "city"),
        ("logistics", "airplanes", "airplane"),
        ("childsnack", "trays", "tray"),
    ],
)
def test_counts_like_draws_the_structure_of_a_larger_size(domain, counted, type_name):
    generator = GENERATORS[domain]
    at_size, at_like = generator.counts[counted](2), generator.counts[counted](15)
    problems = generate_problems(domain, 2, 40, seed=5, counts_like=15)
    drawn = [_count_of(p.text, type_name) for p in problems]
    assert min(drawn) == at_size and max(drawn) == at_like > at_size  # every count of the range is drawn
    assert all(_count_of(p.text, SIZE_TYPE[domain]) == 2 for p in problems)  # the size stays the size
    again = generate_problems(domain, 2, 40, seed=5, counts_like=15)
    assert [p.text for p in again] == [p.text for p in problems]
    fixed = generate_problems(domain, 2, 5, seed=5, counts_like=15, **{counted: 1})
    assert all(_count_of(p.text, type_name) == 1 for p in fixed)  # an option given wins


def test_counts_like_leaves_the_default_problems_and_domains_without_counts_alone(tmp_path):
    assert generate_problems("logistics", 3, 2, seed=9, counts_like=None) == generate_problems(
        "logistics", 3, 2, 9
    )
    plain = generate_problems("gripper", 3, 2, seed=9)
    assert [p.text for p in generate_problems("gripper", 3, 2, seed=9, counts_like=30)] == [
        p.text for p in plain
    ]
    problem = generate_problems("logistics", 2, 1, seed=4, counts_like=15)[0]
    load_task(domain_file("logistics"), _write(tmp_path, problem), use_cache=False)  # valid PDDL
    with pytest.raises(UsageError, match=r"counts like size 0: logistics sizes start at 1"):
        generate_problems("logistics", 2, 1, seed=4, counts_like=0)


def test_generate_cli_counts_like(tmp_path, capsys):
    out = tmp_path / "train"
    code = main(
        [
            "generate",
            "childsnack",
            "--size",
            "2",
            "--count",
            "6",
            "--seed",
            "3",
            "--counts-like",
            "15",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert code == 0 and json.loads(capsys.readouterr().out)["counts_like"] == 15
    texts = [path.read_text() for path in sorted(out.glob("*.pddl"))]
    assert texts == [p.text for p in generate_problems("childsnack", 2, 6, seed=3, counts_like=15)]
    assert len({_count_of(text, "tray") for text in texts}) > 1
    assert main(["generate", "childsnack", "--size", "2", "--counts-like", "0", "--out", str(out)]) == 2
