"""Benchmark the relational network's speed: the fast path against the plain per-relation path.

The same network (the same seeded weights, ``hybrid.general.network``) run two ways in one process,
alternately over rounds: ``reference`` is :meth:`RelationalNetwork.embed_reference` (one MLP call per
relation and round, as the network was first written), ``fast`` is :meth:`RelationalNetwork.embed`
(the relations' MLPs stacked per arity, one gather and one scatter per round). Measured in CPU
seconds with one torch thread (the machine is shared), medians over rounds:

* the value of a batch of states (inference): the successors of random states of 20- and 50-block
  problems, per state;
* a training step (forward, backward and Adam) on 32 random six-block states with V and Q labels of
  zero (the time does not depend on the labels);
* ``gbfs-learned`` (:func:`hybrid.general.search.gbfs_learned`) on a 20- and a 50-block problem, a
  fixed number of expansions, per expansion (the network is untrained: the time of an expansion
  does not depend on the weights, the order of the search does, so both ways expand the same
  states; checked).

    .venv/bin/python -m bench.bench_relational            # ~2 minutes of CPU
    .venv/bin/python -m bench.bench_relational --quick    # a smoke run

Writes bench/results/relational.json and the "relational" section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import tempfile
import time
from pathlib import Path

import torch

from bench.common import RESULTS, cpu_description, cpu_per_call, timed, write_docs
from hybrid.general.generators import domain_file, generate_problems
from hybrid.general.graphs import ProblemGraphs, Vocabulary, batch_graphs
from hybrid.general.network import RelationalNetwork, initialise
from hybrid.general.policy import GeneralPolicy
from hybrid.general.search import gbfs_learned
from hybrid.general.train import LabelledState, _loss
from hybrid.model import load_task
from hybrid.model.task import set_bits
from hybrid.planning.planner import Limits
from hybrid.sim import simulator_of

WIDTH, LAYERS = 32, 16  # the shape docs/general.md trains with
WAYS = ("reference", "fast")


def _network(task, way: str) -> RelationalNetwork:
    network = RelationalNetwork(Vocabulary.of(task), width=WIDTH, layers=LAYERS)
    initialise(network, torch.Generator().manual_seed(0))
    if way == "reference":
        network.embed = network.embed_reference  # the instance's embed: the plain path
    return network


def _problem(folder: Path, size: int, seed: int):
    problem = generate_problems("blocksworld", size, 1, seed)[0]
    path = folder / f"{problem.name}.pddl"
    path.write_text(problem.text)
    return load_task(domain_file("blocksworld"), path)


def _successor_batches(task, count: int, seed: int) -> list[list[int]]:
    sim, rng = simulator_of(task), random.Random(seed)
    out = []
    for _ in range(count):
        state = sim.random_walk(rng, rng.randrange(2 * len(task.objects)))[-1]
        out.append([sim.successor(state, op) for op in set_bits(sim.applicable_mask(state))])
    return out


def measure(rounds: int, seconds: float, expansions: int) -> dict:
    torch.set_num_threads(1)
    folder = Path(tempfile.mkdtemp(prefix="bench-relational-"))
    tasks = {size: _problem(folder, size, seed=500 + size) for size in (6, 20, 50)}
    cases: dict[str, dict[str, list[float]]] = {}

    def record(case: str, way: str, value: float) -> None:
        cases.setdefault(case, {w: [] for w in WAYS})[way].append(value)

    networks = {(size, way): _network(task, way) for size, task in tasks.items() for way in WAYS}
    graphs = {size: ProblemGraphs(task, Vocabulary.of(task)) for size, task in tasks.items()}
    batches = {size: _successor_batches(tasks[size], 8, seed=size) for size in (20, 50)}
    training = [
        LabelledState(0, s, 0.0, set_bits(simulator_of(tasks[6]).applicable_mask(s)), None)
        for s in [b[0] for b in _successor_batches(tasks[6], 32, seed=6)]
    ]
    for state in training:
        state.q_labels = [0.0] * len(state.operators)
    checked_same_search = True
    for _ in range(rounds):
        for way in WAYS:
            for size in (20, 50):
                network, states = networks[size, way], [s for b in batches[size] for s in b]

                def values(network=network, size=size) -> None:
                    with torch.inference_mode():
                        for successors in batches[size]:
                            network(batch_graphs([(graphs[size], s) for s in successors]))

                record(
                    f"value, {size} blocks (ms per state)",
                    way,
                    1000 * cpu_per_call(values, seconds) / len(states),
                )
            network = networks[6, way]
            optimizer = torch.optim.Adam(network.parameters(), lr=1e-4)

            def step(network=network, optimizer=optimizer) -> None:
                loss = _loss(network, [graphs[6]], training, 1.0)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()

            record("training step, 32 six-block states (ms)", way, 1000 * cpu_per_call(step, seconds))
            for size in (20, 50):
                policy = GeneralPolicy(_network(tasks[size], way), "")
                _, cpu, result = timed(
                    lambda task=tasks[size], policy=policy: gbfs_learned(
                        task, Limits(nodes=expansions, seconds=None), model=policy
                    )
                )
                record(f"gbfs-learned, {size} blocks (ms per expansion)", way, 1000 * cpu / result.expanded)
                record(f"gbfs-learned, {size} blocks: states generated", way, float(result.generated))
    for case, by_way in cases.items():
        if case.endswith("states generated"):
            checked_same_search &= by_way["reference"] == by_way["fast"]
    results = {
        case: {
            **{way: round(statistics.median(by_way[way]), 3) for way in WAYS},
            "speedup": round(statistics.median(by_way["reference"]) / statistics.median(by_way["fast"]), 2),
        }
        for case, by_way in cases.items()
        if not case.endswith("states generated")
    }
    return {
        "date": time.strftime("%Y-%m-%d"),
        "machine": cpu_description(),
        "network": {"width": WIDTH, "layers": LAYERS},
        "rounds": rounds,
        "expansions": expansions,
        "same_search_both_ways": checked_same_search,
        "results": results,
    }


def section(data: dict, command: str) -> str:
    lines = [
        f"Measured {data['date']} on {data['machine']}: `{command}` (raw figures in "
        "`bench/results/relational.json`). The same seeded network (width "
        f"{data['network']['width']}, {data['network']['layers']} rounds) two ways in one process, "
        f"alternately, medians of {data['rounds']} rounds, CPU time, one torch thread: `reference` is "
        "the plain path (one MLP call per relation and round, as first written), `fast` the stacked "
        "path (`RelationalNetwork.embed`). gbfs-learned: "
        f"{data['expansions']} expansions each way"
        + (", the same states generated both ways." if data["same_search_both_ways"] else ".")
        + "",
        "",
        "| case | reference | fast | speedup |",
        "|---|---|---|---|",
    ]
    for case, row in data["results"].items():
        lines.append(f"| {case} | {row['reference']} | {row['fast']} | {row['speedup']}x |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one short round (a smoke run)")
    args = parser.parse_args()
    rounds, seconds, expansions = (1, 0.2, 5) if args.quick else (3, 1.0, 30)
    data = measure(rounds, seconds, expansions)
    print(json.dumps(data, indent=2))
    if args.quick:
        return
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "relational.json").write_text(json.dumps(data, indent=2) + "\n")
    write_docs(section(data, "nice -n 10 .venv/bin/python -m bench.bench_relational"), "relational",
               heading="The relational network's speed")  # fmt: skip


if __name__ == "__main__":
    main()
