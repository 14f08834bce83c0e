"""One study run, wherever it happens (a pool worker, a Ray worker, this process).

:func:`execute` trains the single-agent learner (:func:`hybrid.learn.dqn.train`) in a scratch run
folder and turns the folder's per-episode metrics into the result row's curves (see
:mod:`hybrid.study.store`). A batched executor would produce the same rows for a group of runs.
"""

from __future__ import annotations

import os
import socket
import tempfile
import time
from pathlib import Path

from hybrid.study.spec import Run


def _curves(metrics: list[dict]) -> dict:
    train = [m for m in metrics if m["kind"] == "train"]
    test = [m for m in metrics if m["kind"] == "test"]
    return {
        "train": {
            "iteration": [m["iteration"] for m in train],
            "return": [m["return"] for m in train],
            "length": [m["length"] for m in train],
        },
        "test": {
            "iteration": [m["iteration"] for m in test],
            "return": [m["return"] for m in test],
            "length": [m["length"] for m in test],
            "success": [m["success"] for m in test],
            "optimal": [m["optimal"] for m in test],
            "values_global": [m["values"]["global"] for m in test if "values" in m],
            "values_local": [m["values"]["local"] for m in test if "values" in m],
        },
    }


def execute(run: Run) -> dict:
    """Train one run and return its result row (see :mod:`hybrid.study.store`)."""
    import torch

    from hybrid.domains import resolve
    from hybrid.learn.config import TrainConfig
    from hybrid.learn.dqn import state_values, train
    from hybrid.learn.runs import read_json, read_metrics
    from hybrid.model import load_task

    torch.set_num_threads(1)
    task = load_task(*resolve(*run.domain_problem))
    config = TrainConfig.from_dict(run.config)
    with tempfile.TemporaryDirectory(prefix="hybrid-study-") as folder:
        result = train(task, config, out=folder)
        metrics = read_metrics(folder)
        written = read_json(Path(folder) / "config.json", "the run's reference")
    curves = _curves(metrics)
    singles = [1 << i for i in range(len(task.atoms))]  # the paper's Fig. 10: one atom alone
    curves["atoms"] = {
        "names": [str(a) for a in task.atoms],
        **state_values(result.agent, result.env, singles),
    }
    reference = {
        "optimal_length": written["optimal_length"],
        "reference_plan": written["reference_plan"],
        "exact_values": written["exact_values"],
        "reference_return": written["reference_return"],
    }
    return {
        "key": run.key,
        "task": run.task,
        "seed": run.seed,
        "label": run.label,
        "factors": run.factors,
        "config": run.config,
        "success": int(result.success),
        "optimal": int(result.first_optimal_iteration is not None),
        "first_success_iteration": result.first_success_iteration,
        "first_optimal_iteration": result.first_optimal_iteration,
        "iterations": result.iterations,
        "episodes": result.episodes,
        "seconds": round(result.seconds, 3),
        "training_seconds": round(result.training_seconds, 3),
        "stopped": result.stopped,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
        "finished": time.time(),
        "reference": reference,
        "curves": curves,
    }
