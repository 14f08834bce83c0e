"""Draw the figures of docs/model.md: ``python docs/make_figures.py`` (needs matplotlib)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hybrid.domains import resolve
from hybrid.model import load_task
from hybrid.model.encode import ActionGroups, TensorView, state_to_vector
from hybrid.plans import read_plan
from hybrid.sim import simulator_of

ROOT = Path(__file__).resolve().parent.parent


def boil_water_encoding(out: Path) -> None:
    task = load_task(*resolve("kitchen", "boil-water"))
    steps = read_plan(ROOT / "domains/kitchen/plans/boil-water.paper.plan", task)
    states = [task.initial_state]
    for step in steps:
        states.append(simulator_of(task).successor(states[-1], step.operator))
    vectors = np.stack([state_to_vector(s, len(task.atoms)) for s in states])
    view = TensorView.of(task)
    groups = ActionGroups.of(task)

    fig = plt.figure(figsize=(15, 10.5))
    grid = fig.add_gridspec(2, 6, height_ratios=[1.05, 1], hspace=0.55, wspace=0.45)
    ax = fig.add_subplot(grid[0, :4])
    ax.imshow(vectors, cmap="Greys", vmin=0, vmax=1.4, aspect="auto")
    ax.set_xticks(range(len(task.atoms)), task.atom_names, rotation=60, ha="right", fontsize=8)
    labels = ["S0"] + [f"S{i}  {s.name}" for i, s in enumerate(steps, start=1)]
    ax.set_yticks(range(len(states)), labels, fontsize=8)
    ax.set_title("State vectors along the paper's Table 1 (one bit per fluent atom)", fontsize=10)
    ax.set_xticks(np.arange(-0.5, len(task.atoms)), minor=True)
    ax.set_yticks(np.arange(-0.5, len(states)), minor=True)
    ax.grid(which="minor", color="#bbbbbb", linewidth=0.5)
    ax.tick_params(which="minor", length=0)

    ax = fig.add_subplot(grid[0, 4:])
    ax.axis("off")
    chosen = groups.encode(task.operator("(keep kettle stovefire2 on)"))
    ax.set_title("Factored action groups: (keep kettle stovefire2 on)", fontsize=10)
    for g, (name, vocab) in enumerate(zip(groups.names, groups.vocabulary, strict=True)):
        x = g * 1.0
        ax.text(x, 1.02, name, ha="center", fontsize=8, weight="bold", transform=ax.transData)
        for k, word in enumerate(vocab):
            y = 0.95 - k * 0.065
            hit = k == chosen[g]
            ax.text(
                x,
                y,
                word,
                ha="center",
                va="center",
                fontsize=7,
                bbox={"boxstyle": "round,pad=0.2", "fc": "#333333" if hit else "#eeeeee", "ec": "#999999"},
                color="white" if hit else "black",
            )
    ax.set_xlim(-0.6, len(groups.names) - 0.4)
    ax.set_ylim(0.0, 1.08)

    final = view.tensor(states[-1])
    reachable = np.zeros(view.shape[0] * view.shape[1] * view.shape[2])
    reachable[view.flat_index] = 0.35
    reachable = reachable.reshape(view.shape)
    for k, predicate in enumerate(view.predicates):
        ax = fig.add_subplot(grid[1, k])
        rows, cols = view.axes[k]
        picture = np.maximum(reachable[k, : len(rows), : len(cols)], final[k, : len(rows), : len(cols)])
        ax.imshow(picture, cmap="Greys", vmin=0, vmax=1, aspect="auto")
        ax.set_title(f"({predicate} · ·)", fontsize=9)
        ax.set_yticks(range(len(rows)), rows, fontsize=6)
        ax.set_xticks(range(len(cols)), cols, rotation=90, fontsize=6)
    ax = fig.add_subplot(grid[1, 5])
    ax.axis("off")
    ax.text(
        0,
        0.5,
        "Tensor view of S8\n(predicate x argument 1\nx argument 2, Fig. 9)\n\n"
        "black: true in S8\ngrey: a fluent atom (a bit)\nwhite: never reachable\n(pruned by grounding)",
        fontsize=8,
        va="center",
    )
    fig.suptitle("hybrid's encoding of kitchen/boil-water", fontsize=12)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)


if __name__ == "__main__":
    boil_water_encoding(ROOT / "docs" / "img" / "boil-water-encoding.png")
    print("wrote docs/img/boil-water-encoding.png")
