"""A study small enough for the default test suite and quick benchmarks: 4 configurations (reward x
memory) on boil-water-paper, short episodes, a test episode after each one."""

from __future__ import annotations

from pathlib import Path

TINY_STUDY = """\
name = "{name}"
tasks = ["kitchen/boil-water-paper"]
trials = {trials}
iterations = {cap}

[factors]
reward = ["ir", "otr"]
memory = ["uer", "per"]

[config]
width = 16
max_episode_steps = 40
test_every = 1
"""


def tiny_study_text(cap: int = 300, trials: int = 2, name: str = "tiny") -> str:
    """The tiny study as a TOML study file's text."""
    return TINY_STUDY.format(name=name, cap=cap, trials=trials)


def write_tiny_study(folder: Path, cap: int = 300, trials: int = 2, name: str = "tiny") -> Path:
    """The tiny study written to ``folder``/``name``.toml; its path."""
    path = Path(folder) / f"{name}.toml"
    path.write_text(tiny_study_text(cap, trials, name), encoding="utf-8")
    return path
