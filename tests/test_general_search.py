"""gbfs-learned's evaluations (hybrid.general.search): the network's numpy copy equals torch's.

GBFS guided by a general policy's V evaluates each expansion's successors in one batch through
:meth:`hybrid.general.frozen.FrozenNetwork.of`'s copy of the torch network; these tests hold that
copy to the torch network's values on blocksworld problems of several sizes and options, and the
search to a plan that replays.
"""

from __future__ import annotations

import random

import pytest
import torch

from hybrid.general import GeneralPolicy, gbfs_learned
from hybrid.general.frozen import FrozenNetwork
from hybrid.general.generators import domain_file, write_problems
from hybrid.general.graphs import ProblemGraphs, Vocabulary
from hybrid.general.network import RelationalNetwork, initialise
from hybrid.model import load_task
from hybrid.planning.planner import Limits, Status, execute
from hybrid.sim import simulator_of


@pytest.fixture(scope="module")
def tasks(tmp_path_factory):
    folder = tmp_path_factory.mktemp("blocks")
    return [
        load_task(domain_file("blocksworld"), path)
        for size in (3, 7)
        for path in write_problems("blocksworld", size, 1, seed=size, out=folder / str(size))
    ]


@pytest.mark.parametrize(
    "options",
    [{"readout": "mlp"}, {"readout": "additive"}, {"readout": "additive", "nullary_to_objects": False}],
)
def test_the_numpy_copy_equals_the_torch_network(tasks, options):
    network = RelationalNetwork(Vocabulary.of(tasks[0]), width=16, layers=3, **options)
    initialise(network, torch.Generator().manual_seed(0))
    network.eval()
    policy = GeneralPolicy(network, "")
    frozen = FrozenNetwork.of(network)
    for task in tasks:
        states = simulator_of(task).random_walk(random.Random(1), 25)
        graphs = ProblemGraphs(task, network.vocabulary)
        expected = policy.values(task, states)
        assert frozen.values([(graphs, s) for s in states], 3) == pytest.approx(expected, abs=1e-5)
        five_rounds = GeneralPolicy(network, "", rounds=5).values(task, states[:1])
        assert frozen.values([(graphs, states[0])], 5) == pytest.approx(five_rounds, abs=1e-5)


def test_gbfs_learned_on_the_numpy_copy_finds_a_plan_that_replays(tasks):
    network = RelationalNetwork(Vocabulary.of(tasks[0]), width=16, layers=3)
    initialise(network, torch.Generator().manual_seed(0))
    task = tasks[0]  # three blocks: an untrained network's search stays short
    result = gbfs_learned(task, Limits(nodes=20_000, seconds=None), model=GeneralPolicy(network, ""))
    assert result.status is Status.SOLVED and task.goal_reached(execute(task, result.plan)[-1])
    assert result.stats["evaluations"] >= result.expanded
