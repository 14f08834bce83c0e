"""Problem generators: seeded PDDL problems of a chosen size, the training and test sets of the general policies.

A general policy is trained on small problems of a domain and judged on larger ones it never saw
(:mod:`hybrid.general`); this module writes those problems. One generator per domain, each taking the
size (what it counts is the domain's ``size_meaning``) and a :class:`numpy.random.Generator` passed in,
so the same seed gives the same text. The domain files are the folders under ``domains/``
(``blocksworld``, ``gripper``, ``ferry``, ``miconic``, ``visitall``, ``logistics``, ``childsnack``); the
problems are plain STRIPS PDDL that hybrid's reader, unified-planning and Fast Downward all read.

* blocksworld: start and goal are blocks-world states drawn uniformly at random among all states of
  ``size`` blocks (every set of towers equally likely: an exact count, not a random walk); the goal is
  the goal state's ``on`` atoms, as IPC problems state it, and is never true at the start.
* gripper: two rooms, every ball starts in a random room and must end in the other one, the robot in a
  random room; ``all_in_first_room=True`` gives the IPC layout (every ball from rooma to roomb). Its
  optimal plan length is known in closed form (``GeneratedProblem.optimal_length``).
* ferry: ``size`` cars at random locations, each to be carried to another one.
* miconic: ``size`` passengers with random origin and destination floors.
* visitall: a ``size`` x ``size`` grid, the robot on a random cell, every cell to be visited.
* logistics: ``size`` packages, each to another place, over cities of two places (an airport and a
  location) with one truck each and airplanes at the airports.
* childsnack: ``size`` children at random tables, 40 % of them allergic to gluten, as many bread and
  content portions and sandwiches as children and gluten-free portions for the allergic ones.

A size fixes the objects a domain counts by it; a generator's other counts (ferry locations, miconic
floors, logistics cities and airplanes, childsnack trays and tables: ``ProblemGenerator.counts``)
follow the size by default, so small problems have little structure (a 3-package logistics problem
two cities and one airplane). ``counts_like=M`` draws each of them, per problem, uniformly between
its value at the problem's size and its value at size M, for every domain alike: small training
problems with the structure of size-M test problems (several cities and airplanes, several trays).

``write_problems`` is what ``hybrid generate`` runs (:mod:`hybrid.cli.generate`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

from hybrid.errors import InputFileError, Location, UsageError

MAX_OBJECTS = 100_000  # a size whose problem would name more objects than this is refused


@dataclass(frozen=True)
class GeneratedProblem:
    """One generated problem: its PDDL name, its text and, where it is known in closed form, the
    length of an optimal plan (None elsewhere)."""

    name: str
    text: str
    optimal_length: int | None = None


@dataclass(frozen=True)
class _Problem:
    """What a generator decides; :func:`_pddl` writes it out."""

    objects: dict[str, list[str]]  # type -> object names
    init: list[str]
    goal: list[str]
    optimal_length: int | None = None


def _pddl(domain: str, name: str, problem: _Problem, comment: str) -> str:
    lines = [f"; {line}" for line in comment.splitlines()]
    lines.append(f"(define (problem {name})")
    lines.append(f"  (:domain {domain})")
    lines.append("  (:objects")
    for type_name, names in problem.objects.items():
        if names:
            lines.append(f"    {' '.join(names)} - {type_name}")
    lines.append("  )")
    lines.append("  (:init")
    lines.extend(f"    {atom}" for atom in problem.init)
    lines.append("  )")
    lines.append("  (:goal (and")
    lines.extend(f"    {atom}" for atom in problem.goal)
    lines.append("  ))")
    lines.append(")")
    return "\n".join(lines) + "\n"


def _names(prefix: str, count: int) -> list[str]:
    return [f"{prefix}{i}" for i in range(1, count + 1)]


def _pick(rng: np.random.Generator, items: list[str]) -> str:
    return items[int(rng.integers(len(items)))]


def _pick_other(rng: np.random.Generator, items: list[str], avoid: str) -> str:
    """A uniformly random item other than ``avoid`` (``items`` holds at least two)."""
    others = [item for item in items if item != avoid]
    return others[int(rng.integers(len(others)))]


# --- blocksworld: uniform random states --------------------------------------------------------


@cache
def blocksworld_state_count(blocks: int) -> int:
    """How many blocks-world states ``blocks`` labelled blocks have: the sets of towers, a tower being
    an ordered list of blocks (1, 1, 3, 13, 73, 501, ...). Counted by the tower of the first block:
    its height k, which k - 1 others join it, and their order, times the states of the rest."""
    if blocks == 0:
        return 1
    return sum(
        math.comb(blocks - 1, height - 1) * math.factorial(height) * blocksworld_state_count(blocks - height)
        for height in range(1, blocks + 1)
    )


def _uniform_below(rng: np.random.Generator, bound: int) -> int:
    """A uniformly random integer in [0, bound), of any size (rejection sampling on random bits)."""
    bits = max(1, (bound - 1).bit_length())
    words = (bits + 31) // 32
    while True:
        value = 0
        for word in rng.integers(0, 2**32, size=words, dtype=np.uint64):
            value = (value << 32) | int(word)
        value &= (1 << bits) - 1
        if value < bound:
            return value


def random_towers(blocks: list[str], rng: np.random.Generator) -> list[list[str]]:
    """A blocks-world state drawn uniformly among all states of these blocks: towers, bottom first.

    The first block's tower height is drawn with probability proportional to the states that have it
    (see :func:`blocksworld_state_count`), its other blocks and their order uniformly, and the rest
    of the blocks the same way."""
    remaining = list(blocks)
    towers: list[list[str]] = []
    while remaining:
        n = len(remaining)
        draw = _uniform_below(rng, blocksworld_state_count(n))
        height = 1
        while True:
            weight = (
                math.comb(n - 1, height - 1) * math.factorial(height) * blocksworld_state_count(n - height)
            )
            if draw < weight:
                break
            draw -= weight
            height += 1
        others = remaining[1:]
        chosen = [others[i] for i in sorted(rng.choice(len(others), size=height - 1, replace=False))]
        tower = [remaining[0], *chosen]
        tower = [tower[i] for i in rng.permutation(height)]
        towers.append(tower)
        remaining = [block for block in others if block not in chosen]
    return towers


def _on_atoms(towers: list[list[str]]) -> list[str]:
    return [f"(on {upper} {lower})" for tower in towers for lower, upper in itertools.pairwise(tower)]


def _blocksworld(size: int, rng: np.random.Generator) -> _Problem:
    blocks = _names("b", size)
    start = random_towers(blocks, rng)
    start_on = set(_on_atoms(start))
    while True:  # a goal that is not empty and not already true
        goal = _on_atoms(random_towers(blocks, rng))
        if goal and not set(goal) <= start_on:
            break
    init = [f"(ontable {tower[0]})" for tower in start] + _on_atoms(start)
    init += [f"(clear {tower[-1]})" for tower in start] + ["(handempty)"]
    return _Problem({"block": blocks}, init, goal)


# --- gripper -----------------------------------------------------------------------------------


def gripper_optimal_length(robot_room: str, to_second_room: int, to_first_room: int) -> int:
    """The optimal plan length of a two-room gripper problem with two grippers: each moved ball is
    picked and dropped once, and each crossing carries at most two balls, so the crossings from the
    first room number at least ceil(a / 2) and those back at least ceil(b / 2), alternating from the
    robot's room; the robot needs no more."""
    a, b = math.ceil(to_second_room / 2), math.ceil(to_first_room / 2)
    moves = max(2 * a - 1, 2 * b) if robot_room == "rooma" else max(2 * b - 1, 2 * a)
    return 2 * (to_second_room + to_first_room) + max(moves, 0)


def _gripper(size: int, rng: np.random.Generator, all_in_first_room: bool = False) -> _Problem:
    rooms = ["rooma", "roomb"]
    balls = _names("ball", size)
    if all_in_first_room:
        robot, starts = "rooma", ["rooma"] * size
    else:
        robot = _pick(rng, rooms)
        starts = [_pick(rng, rooms) for _ in balls]
    goals = [_pick_other(rng, rooms, start) for start in starts]
    init = [f"(at-robby {robot})", "(free left)", "(free right)"]
    init += [f"(at {ball} {room})" for ball, room in zip(balls, starts, strict=True)]
    goal = [f"(at {ball} {room})" for ball, room in zip(balls, goals, strict=True)]
    optimal = gripper_optimal_length(robot, starts.count("rooma"), starts.count("roomb"))
    return _Problem({"room": rooms, "ball": balls, "gripper": ["left", "right"]}, init, goal, optimal)


# --- ferry, miconic, visitall, logistics, childsnack ---------------------------------------------


def _ferry_locations(size: int) -> int:
    return max(2, (size + 1) // 2 + 1)


def _ferry(size: int, rng: np.random.Generator, locations: int | None = None) -> _Problem:
    places = _names("loc", locations if locations is not None else _ferry_locations(size))
    _at_least("ferry", "locations", len(places), 2)
    cars = _names("car", size)
    starts = [_pick(rng, places) for _ in cars]
    init = [f"(at-ferry {_pick(rng, places)})", "(empty-ferry)"]
    init += [f"(at {car} {place})" for car, place in zip(cars, starts, strict=True)]
    goal = [f"(at {car} {_pick_other(rng, places, place)})" for car, place in zip(cars, starts, strict=True)]
    return _Problem({"car": cars, "location": places}, init, goal)


def _miconic_floors(size: int) -> int:
    return max(2, size)


def _miconic(size: int, rng: np.random.Generator, floors: int | None = None) -> _Problem:
    levels = _names("f", floors if floors is not None else _miconic_floors(size))
    _at_least("miconic", "floors", len(levels), 2)
    passengers = _names("p", size)
    init = [f"(above {lower} {upper})" for i, lower in enumerate(levels) for upper in levels[i + 1 :]]
    init.append(f"(lift-at {_pick(rng, levels)})")
    for passenger in passengers:
        origin = _pick(rng, levels)
        init += [f"(origin {passenger} {origin})", f"(destin {passenger} {_pick_other(rng, levels, origin)})"]
    goal = [f"(served {passenger})" for passenger in passengers]
    return _Problem({"passenger": passengers, "floor": levels}, init, goal)


def _visitall(size: int, rng: np.random.Generator) -> _Problem:
    cells = [[f"cell-{row}-{column}" for column in range(size)] for row in range(size)]
    places = [cell for row in cells for cell in row]
    init = []
    for row in range(size):
        for column in range(size):
            for d_row, d_column in ((0, 1), (1, 0), (0, -1), (-1, 0)):
                r, c = row + d_row, column + d_column
                if 0 <= r < size and 0 <= c < size:
                    init.append(f"(connected {cells[row][column]} {cells[r][c]})")
    start = _pick(rng, places)
    init += [f"(at-robot {start})", f"(visited {start})"]
    goal = [f"(visited {place})" for place in places]
    return _Problem({"place": places}, init, goal)


def _logistics_cities(size: int) -> int:
    return max(2, (size + 2) // 3)


def _logistics_airplanes(size: int) -> int:
    return 1 + size // 6


def _logistics(
    size: int, rng: np.random.Generator, cities: int | None = None, airplanes: int | None = None
) -> _Problem:
    city_names = _names("city", cities if cities is not None else _logistics_cities(size))
    plane_names = _names("plane", airplanes if airplanes is not None else _logistics_airplanes(size))
    _at_least("logistics", "cities", len(city_names), 1)
    _at_least("logistics", "airplanes", len(plane_names), 1)
    airports = [f"airport{i}" for i in range(1, len(city_names) + 1)]
    streets = [f"loc{i}" for i in range(1, len(city_names) + 1)]
    trucks = [f"truck{i}" for i in range(1, len(city_names) + 1)]
    packages = _names("pkg", size)
    places = airports + streets
    init = []
    for city, airport, street, truck in zip(city_names, airports, streets, trucks, strict=True):
        init += [f"(in-city {airport} {city})", f"(in-city {street} {city})"]
        init.append(f"(at {truck} {_pick(rng, [airport, street])})")
    init += [f"(at {plane} {_pick(rng, airports)})" for plane in plane_names]
    starts = [_pick(rng, places) for _ in packages]
    init += [f"(at {package} {place})" for package, place in zip(packages, starts, strict=True)]
    goal = [
        f"(at {package} {_pick_other(rng, places, place)})"
        for package, place in zip(packages, starts, strict=True)
    ]
    objects = {
        "city": city_names,
        "airport": airports,
        "location": streets,
        "truck": trucks,
        "airplane": plane_names,
        "package": packages,
    }
    return _Problem(objects, init, goal)


GLUTEN_ALLERGIC_SHARE = (
    0.4  # childsnack: the share of children allergic to gluten, as in IPC 2014's generator
)


CHILDSNACK_TABLES = 3


def _childsnack_trays(size: int) -> int:
    return max(1, (size + 3) // 4)


def _childsnack(
    size: int, rng: np.random.Generator, trays: int | None = None, tables: int | None = None
) -> _Problem:
    children = _names("child", size)
    breads, contents, sandwiches = _names("bread", size), _names("content", size), _names("sandw", size)
    tray_names = _names("tray", trays if trays is not None else _childsnack_trays(size))
    table_names = _names("table", tables if tables is not None else CHILDSNACK_TABLES)
    _at_least("childsnack", "trays", len(tray_names), 1)
    _at_least("childsnack", "tables", len(table_names), 1)
    allergic_count = round(GLUTEN_ALLERGIC_SHARE * size)
    allergic = {children[i] for i in rng.choice(size, size=allergic_count, replace=False)}
    gluten_free_breads = [breads[i] for i in sorted(rng.choice(size, size=allergic_count, replace=False))]
    gluten_free_contents = [contents[i] for i in sorted(rng.choice(size, size=allergic_count, replace=False))]
    init = [f"(at {tray} kitchen)" for tray in tray_names]
    init += [f"(at-kitchen-bread {bread})" for bread in breads]
    init += [f"(at-kitchen-content {content})" for content in contents]
    init += [f"(no-gluten-bread {bread})" for bread in gluten_free_breads]
    init += [f"(no-gluten-content {content})" for content in gluten_free_contents]
    for child in children:
        init.append(f"(allergic-gluten {child})" if child in allergic else f"(not-allergic-gluten {child})")
        init.append(f"(waiting {child} {_pick(rng, table_names)})")
    init += [f"(notexist {sandwich})" for sandwich in sandwiches]
    goal = [f"(served {child})" for child in children]
    objects = {
        "child": children,
        "bread-portion": breads,
        "content-portion": contents,
        "tray": tray_names,
        "place": table_names,
        "sandwich": sandwiches,
    }
    return _Problem(objects, init, goal)


def _at_least(domain: str, what: str, value: int, least: int) -> None:
    if value < least:
        raise UsageError(
            f"{domain} needs at least {least} {what}, not {value}", hint=f"pass {what}={least} or more"
        )


# --- the table of generators ---------------------------------------------------------------------


@dataclass(frozen=True)
class ProblemGenerator:
    """A domain's generator: what its size counts, the least size it accepts, objects per unit of
    size (to refuse sizes whose problems would be absurdly large), and its other counts: each a
    keyword of ``make`` and that count's default at a size (what ``counts_like`` draws between)."""

    domain: str
    size_meaning: str
    least_size: int
    objects_per_size: Callable[[int], int]
    make: Callable[..., _Problem]
    counts: dict[str, Callable[[int], int]] = field(default_factory=dict)

    def draw_counts(self, size: int, like: int, rng: np.random.Generator) -> dict[str, int]:
        """Each other count drawn uniformly between its value at ``size`` and at ``like`` (in
        keyword order, from ``rng``)."""
        drawn = {}
        for name, at_size in self.counts.items():
            low, high = sorted((at_size(size), at_size(like)))
            drawn[name] = int(rng.integers(low, high + 1))
        return drawn


GENERATORS: dict[str, ProblemGenerator] = {
    "blocksworld": ProblemGenerator("blocksworld", "blocks", 2, lambda n: n, _blocksworld),
    "gripper": ProblemGenerator("gripper", "balls", 1, lambda n: n + 4, _gripper),
    "ferry": ProblemGenerator("ferry", "cars", 1, lambda n: 2 * n, _ferry, {"locations": _ferry_locations}),
    "miconic": ProblemGenerator(
        "miconic", "passengers", 1, lambda n: 2 * n, _miconic, {"floors": _miconic_floors}
    ),
    "visitall": ProblemGenerator("visitall", "cells per side of the grid", 2, lambda n: n * n, _visitall),
    "logistics": ProblemGenerator(
        "logistics",
        "packages",
        1,
        lambda n: 3 * n,
        _logistics,
        {"cities": _logistics_cities, "airplanes": _logistics_airplanes},
    ),
    "childsnack": ProblemGenerator(
        "childsnack",
        "children",
        1,
        lambda n: 4 * n,
        _childsnack,
        {"trays": _childsnack_trays, "tables": lambda n: CHILDSNACK_TABLES},
    ),
}


def generator_for(domain: str) -> ProblemGenerator:
    """The generator of a domain name; a UsageError naming the known ones otherwise."""
    if domain not in GENERATORS:
        raise UsageError(
            f"no problem generator for domain {domain!r}",
            hint=f"generators exist for: {', '.join(GENERATORS)}",
        )
    return GENERATORS[domain]


def check_size(domain: str, size: int) -> None:
    """Refuse a size the domain's generator cannot use (too small, or problems too large)."""
    generator = generator_for(domain)
    if isinstance(size, bool) or not isinstance(size, int):
        raise UsageError(f"the size must be a whole number, not {size!r}", hint="e.g. --size 6")
    if size < generator.least_size:
        raise UsageError(
            f"{domain} problems need a size of at least {generator.least_size} ({generator.size_meaning}), not {size}",
            hint=f"pass --size {generator.least_size} or more",
        )
    if generator.objects_per_size(size) > MAX_OBJECTS:
        raise UsageError(
            f"a {domain} problem of size {size} would have over {MAX_OBJECTS:,} objects",
            hint="pass a smaller --size",
        )


def generate_problem(
    domain: str, size: int, rng: np.random.Generator, name: str | None = None, comment: str = "", **options
) -> GeneratedProblem:
    """One problem of ``domain`` of this size, drawn with ``rng``. ``options`` are the generator's own
    keywords (ferry ``locations``, miconic ``floors``, logistics ``cities`` and ``airplanes``,
    childsnack ``trays`` and ``tables``, gripper ``all_in_first_room``)."""
    check_size(domain, size)
    generator = generator_for(domain)
    try:
        problem = generator.make(size, rng, **options)
    except TypeError as error:
        raise UsageError(f"the {domain} generator does not take these options: {error}") from None
    name = name or f"{domain}-{size}"
    header = f"{domain}: {size} {generator.size_meaning}, generated by hybrid.general.generators"
    text = _pddl(domain, name, problem, header + ("\n" + comment if comment else ""))
    return GeneratedProblem(name, text, problem.optimal_length)


def generate_problems(
    domain: str, size: int, count: int, seed: int, counts_like: int | None = None, **options
) -> list[GeneratedProblem]:
    """``count`` problems of one domain and size from one seeded generator: the same seed, the same
    problems. Named ``DOMAIN-SIZE-INDEX`` (index from 1, three digits). With ``counts_like=M`` each
    problem's other counts (``ProblemGenerator.counts``; those ``options`` fix excepted) are drawn
    between their values at ``size`` and at M (:meth:`ProblemGenerator.draw_counts`); without it the
    problems are those of earlier versions, draw for draw."""
    if count < 1:
        raise UsageError(f"the count must be at least 1, not {count}", hint="e.g. --count 10")
    if seed < 0:
        raise UsageError(f"the seed must be 0 or more, not {seed}", hint="e.g. --seed 0")
    generator = generator_for(domain)
    if counts_like is not None and (
        isinstance(counts_like, bool)
        or not isinstance(counts_like, int)
        or counts_like < generator.least_size
    ):
        raise UsageError(
            f"counts like size {counts_like!r}: {domain} sizes start at {generator.least_size} ({generator.size_meaning})",
            hint=f"pass --counts-like {generator.least_size} or more (the test problems' size)",
        )
    rng = np.random.default_rng(seed)
    width = max(3, len(str(count)))
    problems = []
    for index in range(1, count + 1):
        drawn = {} if counts_like is None else generator.draw_counts(size, counts_like, rng)
        counts = ", ".join(f"{name} {value}" for name, value in drawn.items())
        problems.append(
            generate_problem(
                domain,
                size,
                rng,
                name=f"{domain}-{size}-{index:0{width}d}",
                comment=f"seed {seed}, problem {index} of {count}"
                + (f", counts like size {counts_like}: {counts}" if drawn else ""),
                **{**drawn, **options},
            )
        )
    return problems


def domain_file(domain: str) -> Path:
    """The domain.pddl of a generated domain (its folder under domains/)."""
    from hybrid.domains import find_domain

    generator_for(domain)
    return find_domain(domain).domain_file


def write_problems(
    domain: str, size: int, count: int, seed: int, out: str | Path, counts_like: int | None = None, **options
) -> list[Path]:
    """Write ``count`` generated problems (:func:`generate_problems`) into the folder ``out`` (made if
    missing) as ``NAME.pddl``; the paths written. The domain file stays where it is (see
    :func:`domain_file`)."""
    problems = generate_problems(domain, size, count, seed, counts_like=counts_like, **options)
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputFileError(
            "the output path is a file, not a folder", location=Location(str(folder)), hint="pass a folder"
        )
    try:
        folder.mkdir(parents=True, exist_ok=True)
        paths = []
        for problem in problems:
            path = folder / f"{problem.name}.pddl"
            path.write_text(problem.text)
            paths.append(path)
    except OSError as error:
        raise InputFileError(
            f"cannot write the problems: {error.strerror}", location=Location(str(folder))
        ) from None
    return paths
