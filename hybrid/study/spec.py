"""What a study is: factors, trials, tasks, a cap and a stop rule; the runs they make.

A :class:`StudySpec` crosses the levels of its factors (fields of :class:`TrainConfig`, such as
reward or memory) into configurations, and each configuration with every task and trial into one
:class:`Run`. A run's ``key`` is a hash of its task and its whole configuration (seed included),
so the result store (:mod:`hybrid.study.store`) knows which runs are done whatever order they ran
in. :func:`paper_study` is the paper's study (Zamani et al. 2018, Sec. 4.2: 64 configurations x 10
trials x 2 tasks, 150K iterations); :func:`load_study` reads a user's study file (TOML).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path

from hybrid.errors import HybridError, Location, UsageError, read_text
from hybrid.learn.config import STOP_RULES, TrainConfig

# The paper's five factors, in the order its tables name them.
PAPER_FACTORS: dict[str, tuple] = {
    "reward": ("ir", "otr"),
    "estimate": ("global", "local"),
    "source": ("target", "trainable"),
    "net": ("drl1", "drl2", "drl3", "drl4"),
    "memory": ("uer", "per"),
}
PAPER_TASKS = ("kitchen/boil-water-paper", "kitchen/make-ramen-paper")
LARGER_TASKS = ("kitchen/boil-water", "kitchen/make-ramen")
PAPER_TRIALS = 10
PAPER_CAP = 150_000
# --quick: one trial and a 3,000-iteration cap (128 runs; about 5 minutes on 2 cores)
QUICK_TRIALS = 1
QUICK_CAP = 3_000

STUDY_KEYS = {"name", "trials", "tasks", "iterations", "stop", "first_seed", "factors", "config"}
# fields a study may not set: they are the study's own (seed, cap, stop) or the runner's
RESERVED = {"seed", "iterations", "stop", "threads", "checkpoint_every"}


class StudyFileError(UsageError):
    """A study file (TOML) that cannot be used: bad syntax, an unknown key, a value out of range."""

    kind = "study-file"


@dataclass(frozen=True)
class Run:
    """One training run of a study: a configuration on a task with one seed."""

    key: str
    task: str  # "domain/problem", as the study names it
    seed: int
    factors: dict  # the factor levels of this run's configuration
    config: dict  # every TrainConfig field

    @property
    def label(self) -> str:
        return "+".join(str(v).upper() for v in self.factors.values())

    @property
    def domain_problem(self) -> tuple[str, str]:
        domain, _, problem = self.task.partition("/")
        return domain, problem


def run_key(task: str, config: dict) -> str:
    """A hash of the task and the config's fields that differ from TrainConfig's defaults: a
    learner option added later (with a default that keeps the old behaviour) keeps the keys of a
    store written before it."""
    defaults = TrainConfig().to_dict()
    changed = {k: v for k, v in config.items() if k not in defaults or defaults[k] != v}
    text = json.dumps({"task": task, "config": changed}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


@dataclass(frozen=True)
class StudySpec:
    """A factorial study. ``config`` fixes TrainConfig fields that are not factors."""

    name: str
    factors: dict[str, tuple]
    tasks: tuple[str, ...]
    trials: int
    iterations: int
    stop: str = "first-optimal"
    first_seed: int = 0
    config: dict = field(default_factory=dict)

    def configurations(self) -> list[dict]:
        """Every combination of factor levels, the first factor varying slowest."""
        names = list(self.factors)
        return [dict(zip(names, levels, strict=True)) for levels in itertools.product(*self.factors.values())]

    def runs(self) -> list[Run]:
        """Trial by trial: a study stopped early has every configuration with a few seeds."""
        out = []
        for trial in range(self.trials):
            seed = self.first_seed + trial
            for task in self.tasks:
                for levels in self.configurations():
                    config = TrainConfig.preset(  # the paper's configuration, not hybrid train's default
                        "paper",
                        **self.config,
                        **levels,
                        seed=seed,
                        iterations=self.iterations,
                        stop=self.stop,
                    ).to_dict()
                    config["checkpoint_every"] = self.iterations + 1  # one checkpoint, at the end
                    out.append(Run(run_key(task, config), task, seed, levels, config))
        return out

    def to_dict(self) -> dict:
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        data["factors"] = {k: list(v) for k, v in self.factors.items()}
        data["tasks"] = list(self.tasks)
        return data

    @classmethod
    def from_dict(cls, data: dict) -> StudySpec:
        data = dict(data)
        data["factors"] = {k: tuple(v) for k, v in data["factors"].items()}
        data["tasks"] = tuple(data["tasks"])
        return cls(**data)


def paper_study(quick: bool = False, larger: bool = False) -> StudySpec:
    """The paper's study; ``quick``: one trial, a 3,000-iteration cap; ``larger``: our full-size
    boil-water and make-ramen problems in place of the paper-size ones."""
    name = "paper" + ("-larger" if larger else "") + ("-quick" if quick else "")
    return StudySpec(
        name=name,
        factors=dict(PAPER_FACTORS),
        tasks=LARGER_TASKS if larger else PAPER_TASKS,
        trials=QUICK_TRIALS if quick else PAPER_TRIALS,
        iterations=QUICK_CAP if quick else PAPER_CAP,
    )


# -- study files -------------------------------------------------------------------------------


def _line_of(text: str, key: str, section: str | None = None) -> int | None:
    """The line (1-based) where ``key = ...`` is written, inside ``[section]`` when given."""
    current = None
    for number, line in enumerate(text.splitlines(), 1):
        header = re.match(r"\s*\[([^\]]+)\]", line)
        if header:
            current = header.group(1).strip()
            if section is not None and current == section and key == "":
                return number
            continue
        if current == section and re.match(rf"\s*\"?{re.escape(key)}\"?\s*=", line):
            return number
    return None


def load_study(path: str | Path, quick: bool = False) -> StudySpec:
    """Read and check a study file; errors name the file, the line and the key.

    ``quick`` keeps the file's factors and tasks with one trial and a cap of at most 3,000."""
    path = Path(path)
    text = read_text(path, "study")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        match = re.search(r"line (\d+), column (\d+)", str(exc))
        where = (
            Location(str(path), int(match.group(1)), int(match.group(2))) if match else Location(str(path))
        )
        raise StudyFileError(f"not valid TOML: {str(exc).split(' (at')[0]}", location=where) from None

    def fail(message: str, key: str, section: str | None = None, hint: str | None = None):
        raise StudyFileError(message, location=Location(str(path), _line_of(text, key, section)), hint=hint)

    for key in data:
        if key not in STUDY_KEYS:
            fail(f"unknown key {key!r}", key, hint=f"a study file has {', '.join(sorted(STUDY_KEYS))}")
    train_fields = {f.name: f for f in fields(TrainConfig)}

    factors = data.get("factors")
    if not isinstance(factors, dict) or not factors:
        fail(
            "a study needs a [factors] table with at least one factor",
            "factors",
            hint='e.g. reward = ["ir", "otr"]',
        )
    for name, levels in factors.items():
        if name not in train_fields or name in RESERVED:
            fail(
                f"unknown factor {name!r}",
                name,
                "factors",
                hint="a factor is a training option (reward, estimate, source, net, memory, ...); "
                "seeds are the trials",
            )
        if not isinstance(levels, list) or not levels:
            fail(f"factor {name!r} needs a non-empty list of levels", name, "factors")
        if len(set(map(str, levels))) != len(levels):
            fail(f"factor {name!r} lists a level twice", name, "factors")
        for level in levels:
            try:
                TrainConfig(**{name: level})
            except (HybridError, TypeError) as exc:
                message = exc.message if isinstance(exc, HybridError) else str(exc)
                fail(f"factor {name}: {message}", name, "factors", getattr(exc, "hint", None))

    fixed = data.get("config", {})
    if not isinstance(fixed, dict):
        fail("config must be a table of training options", "config")
    for name, value in fixed.items():
        if name not in train_fields or name in RESERVED:
            fail(f"unknown training option {name!r} in [config]", name, "config")
        if name in factors:
            fail(f"{name!r} is both a factor and a fixed option", name, "config")
        try:
            TrainConfig(**{name: value})
        except (HybridError, TypeError) as exc:
            message = exc.message if isinstance(exc, HybridError) else str(exc)
            fail(f"config {name}: {message}", name, "config", getattr(exc, "hint", None))

    def integer(key: str, default: int | None, minimum: int) -> int:
        value = data.get(key, default)
        if value is None:
            fail(f"{key} is required", key, hint=f"e.g. {key} = 10")
        if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
            fail(f"{key} must be an integer of at least {minimum}, got {value!r}", key)
        return value

    trials = integer("trials", None, 1)
    iterations = integer("iterations", None, 1)
    first_seed = integer("first_seed", 0, 0)
    stop = data.get("stop", "first-optimal")
    if stop not in STOP_RULES:
        fail(f"unknown stop rule {stop!r}", "stop", hint=f"choose one of {', '.join(STOP_RULES)}")

    tasks = data.get("tasks")
    if not isinstance(tasks, list) or not tasks or not all(isinstance(t, str) for t in tasks):
        fail(
            'tasks must be a non-empty list of "domain/problem" names',
            "tasks",
            hint='e.g. ["kitchen/boil-water-paper"]',
        )
    from hybrid.domains import resolve

    for task in tasks:
        domain, slash, problem = task.partition("/")
        if not slash or not domain or not problem:
            fail(f'task {task!r} is not "domain/problem"', "tasks", hint="e.g. kitchen/boil-water-paper")
        try:
            resolve(domain, problem)
        except HybridError as exc:
            fail(f"task {task!r}: {exc.message}", "tasks", hint=exc.hint)
    if len(set(tasks)) != len(tasks):
        fail("tasks lists a task twice", "tasks")

    name = data.get("name", path.stem)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9._-]+", name):
        fail(f"name must be letters, digits, '.', '_' or '-', got {name!r}", "name")
    if quick:
        name, trials, iterations = name + "-quick", QUICK_TRIALS, min(iterations, QUICK_CAP)
    return StudySpec(
        name=name,
        factors={k: tuple(v) for k, v in factors.items()},
        tasks=tuple(tasks),
        trials=trials,
        iterations=iterations,
        stop=stop,
        first_seed=first_seed,
        config=dict(fixed),
    )
