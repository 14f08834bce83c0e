"""Choosing a training run's snapshot by the greedy policy on validation problems.

A general policy's training loss says little about its greedy policy on problems larger than the
labelled ones: two seeds of one recipe with alike losses can solve 20 of 20 and 14 of 20 fifty-block
problems (docs/general.md). The field's trainers select a run's weights on held-out problems (the
R-GNN papers keep the best of several on a validation set). :class:`Validation` does that inside one
run: every ``validation_every`` steps from ``validation_start`` of the steps on, and once after the
last step, the greedy policy of the network being trained runs from each validation problem's
initial state (no search; a cycle, a dead end or the step cap is a failure, as ``hybrid check``
counts them), and the snapshot that solves the most, then at the least cost (with unit costs: the
fewest steps) over those it solves, then the latest, is the one the run keeps. A validation stops as soon as it can no longer
solve as many as the best so far (``complete`` false: its count is then of the problems it ran).
The validation problems are never labelled and never trained on; they should be other problems
than the test's.

Nothing random is drawn and the training's generators are not touched, so the same seed trains the
same weights with and without validation; only which snapshot is kept differs.

:class:`WeightAverage` keeps instead the mean of the weights along the run's last part (stochastic
weight averaging: Izmailov et al. 2018): from ``average_start`` of the steps on, the weights after
every ``average_every`` steps join a running mean, and the run ends with that mean. A network whose
greedy policy on problems far larger than the labelled ones swings from one snapshot to the next
(docs/general.md: blocks at 50 blocks) is steadier averaged; the training itself does not change,
the averaged weights are never trained on. With both, a
validation judges the weights the run would keep if it ended there: the mean so far once averaging
has begun.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import asdict, dataclass

from hybrid.general.graphs import ProblemGraphs
from hybrid.general.policy import GeneralPolicy
from hybrid.model.task import Task


class Every:
    """Every ``every`` steps from ``start`` of ``steps`` on: when validations run and weights join
    the mean."""

    def __init__(self, every: int, start: float, steps: int):
        self.every = every
        self.first = math.ceil(start * steps)

    def due(self, step: int) -> bool:
        return step >= self.first and (step - self.first) % self.every == 0


@dataclass
class Validated:
    """One validation: the step it ran before, the problems solved, the cost of those plans
    together (``length``: their steps where costs are unit), its CPU seconds, and whether it ran
    every problem (false: stopped once it could not reach the best so far)."""

    step: int
    solved: int
    length: int
    cpu_s: float
    complete: bool = True

    def score(self) -> tuple[int, int, int]:
        """Most solved, then least cost, then latest: the larger the better."""
        return (self.solved, -self.length, self.step)


class Validation:
    """The validations of one run and its best snapshot so far (see the module docstring)."""

    def __init__(self, graphs: list[ProblemGraphs], every: int, start: float, steps: int, choice, rounds):
        if not graphs:
            raise ValueError("a validation needs at least one problem")
        self.graphs = graphs
        self.schedule = Every(every, start, steps)
        self.choice, self.rounds = choice, rounds
        self.history: list[Validated] = []
        self.best: Validated | None = None
        self._best_weights: dict | None = None

    @property
    def tasks(self) -> list[Task]:
        return [g.task for g in self.graphs]

    def due(self, step: int) -> bool:
        """Whether a validation runs before ``step``."""
        return self.schedule.due(step)

    def run(self, network, step: int) -> Validated:
        """The greedy policy of ``network`` now on every validation problem; its weights kept when
        they are the best so far. ``network`` is left in training mode."""
        began = time.process_time()
        policy = GeneralPolicy(network, "", choice=self.choice, rounds=self.rounds)
        policy.share_graphs(self.graphs)
        solved = length = 0
        tasks = self.tasks
        complete = True
        for i, task in enumerate(tasks):
            if self.best is not None and solved + len(tasks) - i < self.best.solved:
                complete = False
                break
            rollout = policy.rollout(task)
            if rollout.solved:
                solved += 1
                length += int(task.plan_cost(rollout.plan))
        network.train()
        done = Validated(step, solved, length, round(time.process_time() - began, 3), complete)
        self.history.append(done)
        if self.best is None or done.score() > self.best.score():
            self.best = done
            self._best_weights = copy.deepcopy(network.state_dict())
        return done

    def finish(self, network, step: int) -> None:
        """Validate after the last step (unless that was just done) and load the best snapshot."""
        if not self.history or self.history[-1].step != step:
            self.run(network, step)
        network.load_state_dict(self._best_weights)

    def report(self) -> dict:
        """The validations' figures for the run's training report."""
        return {
            "validation_problems": len(self.graphs),
            "validations": [asdict(v) for v in self.history],
            "kept_step": None if self.best is None else self.best.step,
            "validation_cpu_s": round(sum(v.cpu_s for v in self.history), 3),
        }


class WeightAverage:
    """The running mean of a network's weights from ``start`` of ``steps`` on, every ``every`` steps
    (see the module docstring)."""

    def __init__(self, every: int, start: float, steps: int):
        self.schedule = Every(every, start, steps)
        self.count = 0
        self.first_step: int | None = None
        self._mean: dict | None = None

    def due(self, step: int) -> bool:
        """Whether the weights after ``step`` steps join the mean."""
        return self.schedule.due(step)

    def add(self, network, step: int) -> None:
        """Add ``network``'s weights now (after ``step`` steps) to the mean."""
        import torch

        with torch.no_grad():
            weights = network.state_dict()
            if self._mean is None:
                self._mean = {name: value.detach().clone() for name, value in weights.items()}
                self.first_step = step
            else:
                for name, value in weights.items():
                    mean = self._mean[name]
                    if mean.is_floating_point():
                        mean += (value - mean) / (self.count + 1)
            self.count += 1

    def weights(self) -> dict | None:
        """The mean so far (None before the first weights joined)."""
        return self._mean

    def report(self) -> dict:
        return {"averaged": self.count, "averaged_from_step": self.first_step}
