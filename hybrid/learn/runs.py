"""Run folders: what a training run leaves behind, and how it is read back.

A run folder holds ``config.json`` (every field of :class:`TrainConfig`, plus the task's files),
``metrics.jsonl`` (one line per episode, training and test), ``checkpoint.pt`` (the network of the
run's last test episode, state dicts only: read with ``torch.load(weights_only=True)``; what
``hybrid check`` and ``hybrid act`` load), ``trainer.pt`` (the whole engine pickled: weights,
Adam's moments, replay memory, generators, episode books; what ``--resume`` goes on with) and
``trainer.json`` (where the run is: its iteration), and at the end ``plan.txt`` (the learned plan in
IPC format), ``verdict.json`` (the comparator's), ``check.json`` (the policy check's) and
``result.json``. Run folders written before the one engine (issue 23) hold ``replay.npz`` and no
``trainer.pt``: they cannot be resumed, and their checkpoints are refused.

This is the learner's one logging seam (:class:`RunLog`): a :class:`RunFolder` writes the files,
a :class:`MemoryLog` keeps the same records and documents in memory (the study's executors, the
tests), a :class:`NullRun` keeps nothing; the training loops never ask which one they have.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Protocol

import torch

from hybrid.errors import InputFileError, UsageError


class Logger(Protocol):
    """Where an agent's records go (each a dict: train, test and policy records)."""

    def log(self, record: dict) -> None: ...


class RunLog(Logger, Protocol):
    """What a run keeps besides its records: its config, checkpoints, result files."""

    path: Path | None

    def write_config(self, data: dict) -> None: ...
    def flush(self) -> None: ...
    def truncate_metrics(self, iteration: int) -> None: ...
    def save_checkpoint(self, network_state: dict, trainer: object, where: dict) -> None: ...
    def write_text(self, name: str, text: str) -> None: ...
    def write_json(self, name: str, data) -> None: ...
    def close(self) -> None: ...


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


class RunFolder:
    """Writes a run's files into ``path`` (created; an existing run there needs ``resume``)."""

    def __init__(self, path: str | Path, resume: bool = False):
        self.path = Path(path)
        if not resume and (self.path / "config.json").exists():
            raise UsageError(
                f"{self.path} already holds a run",
                hint="pass --resume to continue it, or choose another --out folder",
            )
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"cannot create the run folder {self.path}: {exc.strerror}") from None
        self._metrics = None

    def write_config(self, data: dict) -> None:
        _write_atomic(self.path / "config.json", json.dumps(data, indent=2) + "\n")

    def log(self, record: dict) -> None:
        if self._metrics is None:
            self._metrics = open(self.path / "metrics.jsonl", "a", encoding="utf-8")  # noqa: SIM115
        self._metrics.write(json.dumps(record) + "\n")

    def flush(self) -> None:
        if self._metrics is not None:
            self._metrics.flush()

    def truncate_metrics(self, iteration: int) -> None:
        """On resume: drop the lines written after the checkpoint being resumed from."""
        path = self.path / "metrics.jsonl"
        if not path.exists():
            return
        kept = [
            line
            for line in path.read_text(encoding="utf-8").splitlines()
            if line.strip() and json.loads(line).get("iteration", 0) <= iteration
        ]
        _write_atomic(path, "".join(line + "\n" for line in kept))

    def save_checkpoint(self, network_state: dict, trainer: object, where: dict) -> None:
        """checkpoint.pt (``network_state``), trainer.pt (``trainer``, pickled) and trainer.json
        (``where``), each replaced whole."""
        self.flush()
        for name, value in (("checkpoint.pt", network_state), ("trainer.pt", trainer)):
            tmp = self.path / (name + ".tmp")
            torch.save(value, tmp)
            os.replace(tmp, self.path / name)
        _write_atomic(self.path / "trainer.json", json.dumps(where) + "\n")

    def __getstate__(self) -> dict:  # pickled with the engine (trainer.pt): the path, not the file
        return {"path": self.path, "_metrics": None}

    def write_text(self, name: str, text: str) -> None:
        _write_atomic(self.path / name, text)

    def write_json(self, name: str, data) -> None:
        _write_atomic(self.path / name, json.dumps(data, indent=2) + "\n")

    def close(self) -> None:
        if self._metrics is not None:
            self._metrics.close()
            self._metrics = None


class NullRun:
    """A run folder that keeps nothing."""

    path = None

    def write_config(self, data: dict) -> None: ...
    def log(self, record: dict) -> None: ...
    def flush(self) -> None: ...
    def truncate_metrics(self, iteration: int) -> None: ...
    def save_checkpoint(self, network_state: dict, trainer: object, where: dict) -> None: ...
    def write_text(self, name: str, text: str) -> None: ...
    def write_json(self, name: str, data) -> None: ...
    def close(self) -> None: ...


class MemoryLog(NullRun):
    """A run kept in memory: the records a run folder's metrics.jsonl would hold (``records``),
    its config.json (``config``) and the other documents it would write (``files``); checkpoints
    are not kept."""

    def __init__(self) -> None:
        self.records: list[dict] = []
        self.config: dict | None = None
        self.files: dict[str, object] = {}

    def write_config(self, data: dict) -> None:
        self.config = data

    def log(self, record: dict) -> None:
        self.records.append(record)

    def write_text(self, name: str, text: str) -> None:
        self.files[name] = text

    def write_json(self, name: str, data) -> None:
        self.files[name] = data


def read_json(path: Path, what: str) -> dict:
    if not path.is_file():
        raise InputFileError(
            f"{path} is missing: this is not a complete run folder ({what})",
            hint="give the folder that `hybrid train --out` wrote",
        )
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputFileError(f"{path} is not valid JSON: {exc}") from None


def read_metrics(path: str | Path) -> list[dict]:
    file = Path(path) / "metrics.jsonl"
    if not file.exists():
        return []
    return [json.loads(line) for line in file.read_text(encoding="utf-8").splitlines() if line.strip()]


def load_trainer(path: str | Path):
    """The engine a run folder's last checkpoint saved (trainer.pt), to go on with."""
    file = Path(path) / "trainer.pt"
    if not file.is_file():
        raise InputFileError(
            f"{file} is missing: the run has no checkpoint to resume from",
            hint="run folders written before hybrid's one engine cannot be resumed; train the run again",
        )
    return torch.load(file, weights_only=False)


def load_checkpoint(path: str | Path) -> dict:
    file = Path(path) / "checkpoint.pt"
    if not file.is_file():
        raise InputFileError(f"{file} is missing: the run has no checkpoint yet")
    return torch.load(file, weights_only=True)
