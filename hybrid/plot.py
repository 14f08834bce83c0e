"""Pictures of a run and of a policy check, for ``hybrid plot``, the notebooks and the view.

Two inputs, each read into plain data first and drawn second, so that a caller can take the data
alone (a web page draws its own) or the matplotlib figure:

* a run folder written by ``hybrid train --out``: :func:`read_run` gives its :class:`RunCurves`
  (the training and test episodes of ``metrics.jsonl``, the reference plan, its exact optimal
  values V* and the Q estimates logged along it from ``config.json``); :func:`run_figure` draws the
  learning curve, the test-episode lengths against the optimum and V along the plan against V*.
* a policy check, the JSON of ``hybrid check --policy ... --json`` (or its ``policy_check``, a
  :class:`hybrid.validate.Validation` as a dict): :func:`read_check` reads it, :func:`check_graph`
  lays the task's state graph out by distance to the goal with each checked start state's outcome
  (:data:`OUTCOMES`), and :func:`check_figure` draws it.

matplotlib is imported inside the drawing functions, and figures are built on the Agg canvas
directly (``matplotlib.figure.Figure``, never pyplot), so nothing here sets a global backend or
keeps a figure alive after the caller drops it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hybrid.errors import InputFileError, Location, UsageError
from hybrid.model.task import Task

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FORMATS = ("png", "svg")
# what a checked start state's rollouts did, as the state graph colours it; "goal" and
# "unchecked" (a dead end, or a state the check did not start from) are the states around them
OUTCOMES = ("optimal", "longer", "fails")
COLOURS = {
    "optimal": "#2a9d8f",
    "longer": "#e9a23b",
    "fails": "#d1495b",
    "goal": "#264653",
    "unchecked": "#c8c8c8",
}
MAX_GRAPH_STATES = 3_000  # more states than this make a picture no one can read
AVERAGE_EPISODES = 10  # the learning curve's moving average
MAX_NAMED_STEPS = 15  # a longer plan's states are labelled S0, S1, ... only


# -- a run folder --------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunCurves:
    """What a run folder says about its learning, as plain lists."""

    folder: str
    task: str
    train: list[dict]  # one per training episode: episode, iteration, return, length, success
    test: list[dict]  # one per greedy test episode: the same, and optimal, values
    policy: list[dict]  # the optimal-policy stop rule's checks: episode, iteration, optimal (a share)
    optimal_length: int | None  # the planner's optimal plan length
    reference_plan: list[str]  # its operators
    exact_values: list[float] | None  # V* of each state along it (the goal state left out)
    estimate: str  # the run's estimate: which reading of V its targets use
    config: dict = field(default_factory=dict)

    @property
    def last_values(self) -> dict[str, list[float]] | None:
        """The Q estimates along the plan at the last test episode that logged them."""
        for record in reversed(self.test):
            if record.get("values"):
                return record["values"]
        return None

    def to_dict(self) -> dict:
        """A summary for --json and a page: counts and the last figures, not every episode."""
        last = self.test[-1] if self.test else None
        return {
            "folder": self.folder,
            "task": self.task,
            "train_episodes": len(self.train),
            "test_episodes": len(self.test),
            "iterations": self.train[-1]["iteration"] if self.train else 0,
            "optimal_length": self.optimal_length,
            "last_test": None
            if last is None
            else {k: last[k] for k in ("iteration", "length", "success", "optimal") if k in last},
            "first_optimal_iteration": next((r["iteration"] for r in self.test if r.get("optimal")), None),
            "policy_checks": [{"iteration": r["iteration"], "optimal": r["optimal"]} for r in self.policy],
            "exact_values": self.exact_values,
            "last_values": self.last_values,
        }


def _read_json_file(path: Path, what: str, hint: str) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputFileError(f"{what} not found", location=Location(str(path)), hint=hint) from None
    except IsADirectoryError:
        raise InputFileError(
            f"{what} is a folder, not a file", location=Location(str(path)), hint=hint
        ) from None
    except UnicodeDecodeError:
        raise InputFileError(f"{what} is not a text file", location=Location(str(path)), hint=hint) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise InputFileError(
            f"{what} is not valid JSON: {error.msg}",
            location=Location(str(path), error.lineno, error.colno),
            hint=hint,
        ) from None


def read_run(folder: str | Path) -> RunCurves:
    """The curves of the run in ``folder`` (InputFileError, exit 3, when it is not a run)."""
    folder = Path(folder)
    hint = "give a folder that `hybrid train --out` wrote"
    if not folder.is_dir():
        raise InputFileError("no such run folder", location=Location(str(folder)), hint=hint)
    if not (folder / "config.json").is_file():
        raise InputFileError(
            "this folder is not a run: it has no config.json", location=Location(str(folder)), hint=hint
        )
    saved = _read_json_file(folder / "config.json", "the run's config", hint)
    if not isinstance(saved, dict) or not isinstance(saved.get("config"), dict):
        raise InputFileError(
            "this config.json is not a run's: it has no 'config' object",
            location=Location(str(folder / "config.json")),
            hint=hint,
        )
    metrics = folder / "metrics.jsonl"
    if not metrics.is_file():
        raise InputFileError(
            "the run has no metrics.jsonl yet: no episode has ended",
            location=Location(str(folder)),
            hint="plot it once `hybrid train` has run an episode or more",
        )
    records: dict[str, list[dict]] = {"train": [], "test": [], "policy": []}
    for number, line in enumerate(metrics.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as error:
            raise InputFileError(
                f"not a JSON record: {error.msg}",
                location=Location(str(metrics), number, error.colno),
                hint="each line of metrics.jsonl is one JSON object, as `hybrid train` writes it",
            ) from None
        if not isinstance(record, dict) or "iteration" not in record:
            raise InputFileError(
                "not a run's record: it has no 'iteration'",
                location=Location(str(metrics), number),
                hint="each line of metrics.jsonl is one JSON object, as `hybrid train` writes it",
            )
        records.setdefault(record.get("kind", "train"), []).append(record)
    config = saved["config"]
    return RunCurves(
        folder=str(folder),
        task=str(saved.get("task", "")),
        train=records["train"],
        test=records["test"],
        policy=records["policy"],
        optimal_length=saved.get("optimal_length"),
        reference_plan=list(saved.get("reference_plan") or []),
        exact_values=saved.get("exact_values"),
        estimate=str(config.get("estimate", "local")),
        config=config,
    )


def moving_average(values: list[float], window: int = AVERAGE_EPISODES) -> list[float]:
    """The mean of each value and the up to ``window - 1`` before it."""
    out, total = [], 0.0
    for i, value in enumerate(values):
        total += value
        if i >= window:
            total -= values[i - window]
        out.append(total / min(i + 1, window))
    return out


def _figure(width: float, height: float, columns: int = 1) -> tuple[Figure, list]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(1, columns, squeeze=False)[0]
    return figure, list(axes)


def draw_learning_curve(ax, curves: RunCurves) -> None:
    """Training return per episode (and its moving average) and test returns, by iteration."""
    if curves.train:
        x = [r["iteration"] for r in curves.train]
        returns = [r["return"] for r in curves.train]
        ax.plot(x, returns, color="#9bb7d4", linewidth=0.6, label="training episode")
        ax.plot(
            x,
            moving_average(returns),
            color="#1f5f9f",
            linewidth=1.5,
            label=f"mean of the last {AVERAGE_EPISODES}",
        )
    if curves.test:
        ax.scatter(
            [r["iteration"] for r in curves.test],
            [r["return"] for r in curves.test],
            s=10,
            color="#d1495b",
            zorder=3,
            label="greedy test episode",
        )
    ax.set_xlabel("iteration")
    ax.set_ylabel("return")
    ax.set_title("learning curve", fontsize=10)
    if curves.train or curves.test:
        ax.legend(fontsize=7, loc="lower right")
    if curves.policy:  # the optimal-policy stop rule's checks, on a scale of their own
        share = ax.twinx()
        share.plot(
            [r["iteration"] for r in curves.policy],
            [r["optimal"] for r in curves.policy],
            color=COLOURS["optimal"],
            marker="D",
            markersize=4,
            linestyle="",
            label="policy check: optimal share",
        )
        share.set_ylim(0, 1.05)
        share.set_ylabel("optimal share of the checked states", fontsize=8)
        share.legend(fontsize=7, loc="center right")


def draw_test_lengths(ax, curves: RunCurves) -> None:
    """Each greedy test episode's length, coloured by what it did, against the optimal length."""
    for outcome, label in (
        ("optimal", "optimal"),
        ("longer", "reaches the goal, longer"),
        ("fails", "misses the goal"),
    ):
        chosen = [r for r in curves.test if _test_outcome(r) == outcome]
        if chosen:
            ax.scatter(
                [r["iteration"] for r in chosen],
                [r["length"] for r in chosen],
                s=12,
                color=COLOURS[outcome],
                label=label,
                zorder=3,
            )
    if curves.optimal_length is not None:
        ax.axhline(curves.optimal_length, color="#264653", linestyle="--", linewidth=1)
        ax.annotate(
            f"optimum {curves.optimal_length}",
            (0, curves.optimal_length),
            xycoords=("axes fraction", "data"),
            xytext=(4, 3),
            textcoords="offset points",
            fontsize=7,
            color="#264653",
        )
    lengths = [r["length"] for r in curves.test]
    if lengths and max(lengths) >= 10 * max(1, min(lengths)):  # failures at the cap beside short plans
        from matplotlib.ticker import ScalarFormatter

        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(ScalarFormatter())
        ax.set_ylabel("steps (log scale)")
    else:
        from matplotlib.ticker import MaxNLocator

        ax.set_ylim(0, max([*lengths, curves.optimal_length or 1]) * 1.2)
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylabel("steps")
    ax.set_xlabel("iteration")
    ax.set_title("test episodes against the optimum", fontsize=10)
    if curves.test:
        ax.legend(fontsize=7, loc="upper right")
    else:
        ax.text(0.5, 0.5, "no test episode yet", transform=ax.transAxes, ha="center", fontsize=8)


def _test_outcome(record: dict) -> str:
    if record.get("optimal"):
        return "optimal"
    return "longer" if record.get("success") else "fails"


def draw_values(ax, curves: RunCurves) -> None:
    """The network's V of each state along the reference plan at the last test, beside V*."""
    values = curves.last_values
    exact = curves.exact_values
    n = len(exact) if exact else len(values["global"]) if values else 0
    if exact:
        ax.plot(range(n), exact, color="black", marker="o", markersize=3, linewidth=1.5, label="exact V*")
    if values:
        for reading, colour, words in (
            ("local", "#1f5f9f", "max Q of the action group (local)"),
            ("global", "#e9a23b", "max Q over all groups (global)"),
        ):
            if reading in values:
                style = "-" if reading == curves.estimate or curves.estimate == "mean" else ":"
                ax.plot(
                    range(len(values[reading])),
                    values[reading],
                    color=colour,
                    linestyle=style,
                    marker=".",
                    label=words + (" - the run's estimate" if reading == curves.estimate else ""),
                )
    if n:
        ax.set_xticks(range(n))
        plan = curves.reference_plan[:n]
        if plan and n <= MAX_NAMED_STEPS:  # each state named by the step the plan takes from it
            ax.set_xticklabels(
                [f"S{i} {name}" for i, name in enumerate(plan)], fontsize=6, rotation=35, ha="right"
            )
        else:
            ax.set_xticklabels([f"S{i}" for i in range(n)], fontsize=7)
        ax.set_xlabel("state along the optimal plan, and the step taken from it", fontsize=8)
        ax.legend(fontsize=7, loc="best")
        if not values:
            ax.text(
                0.5,
                0.5,
                "no estimates yet: a test episode logs them",
                transform=ax.transAxes,
                ha="center",
                fontsize=8,
            )
    else:
        ax.text(0.5, 0.5, "no values logged", transform=ax.transAxes, ha="center", fontsize=8)
    ax.set_ylabel("V")
    ax.set_title("V along the optimal plan against V*", fontsize=10)


def run_figure(curves: RunCurves) -> Figure:
    """The run's three panels side by side: learning curve, test lengths, V against V*."""
    figure, (curve, lengths, values) = _figure(15, 4.6, 3)
    draw_learning_curve(curve, curves)
    draw_test_lengths(lengths, curves)
    draw_values(values, curves)
    figure.suptitle(f"{curves.task}: {Path(curves.folder).name}", fontsize=11)
    return figure


# -- a policy check ------------------------------------------------------------------------------
def read_check(path: str | Path) -> dict:
    """The policy check in a JSON file: ``hybrid check --policy ... --json``'s output, or its
    ``policy_check`` alone. InputFileError (exit 3) for a file that is neither."""
    path = Path(path)
    hint = "write one with `hybrid check --policy FILE DOMAIN PROBLEM --json > check.json`"
    data = _read_json_file(path, "the check file", hint)
    check = data.get("policy_check", data) if isinstance(data, dict) else None
    if not isinstance(check, dict):
        raise InputFileError(
            "not a policy check: the file holds no JSON object", location=Location(str(path)), hint=hint
        )
    if "per_state" not in check:
        if "states" in check and "failures" in check:
            raise InputFileError(
                "this check has no per-state outcomes (a run's check.json from `hybrid train`, or "
                "`hybrid check RUNDIR --json`)",
                location=Location(str(path)),
                hint="draw the run folder itself (`hybrid plot --check RUNDIR`), or write a check with "
                "`hybrid check --policy RUNDIR DOMAIN PROBLEM --json > check.json`",
            )
        raise InputFileError(
            "not a policy check: it has no 'per_state'", location=Location(str(path)), hint=hint
        )
    rows = check["per_state"]
    required = {"state", "rollouts", "reached", "cost_optimal"}
    for number, row in enumerate(rows if isinstance(rows, list) else [None], 1):
        if not isinstance(row, dict) or not required <= set(row):
            raise InputFileError(
                f"per_state entry {number} is not a start state's outcome (it needs {', '.join(sorted(required))})",
                location=Location(str(path)),
                hint=hint,
            )
    if not isinstance(check.get("task"), str):
        raise InputFileError(
            "not a policy check: it names no 'task'", location=Location(str(path)), hint=hint
        )
    return check


def state_outcome(row: dict) -> str:
    """What most of a start state's rollouts did (a greedy check has one): optimal (at the optimal
    cost), longer (reaches the goal at a higher cost) or fails; a tie goes to the worse
    (hybrid.validate.start_outcome, on a row of a check's JSON)."""
    from hybrid.validate import start_outcome

    return start_outcome(row["rollouts"], row["reached"], row["cost_optimal"])


@dataclass(frozen=True)
class GraphNode:
    state: tuple[str, ...]  # its true atoms
    distance: int | None  # steps to the nearest goal state (None: a dead end)
    outcome: str  # one of OUTCOMES, "goal" or "unchecked"
    initial: bool
    x: float  # the layout: minus the distance (the goal on the right), dead ends at the far left
    y: float


@dataclass(frozen=True)
class StateGraph:
    """A task's state graph with a policy check's outcomes, laid out for drawing."""

    task: str
    policy: str
    mode: str
    nodes: list[GraphNode]
    edges: list[tuple[int, int]]  # node indices, one per ordered pair of states linked by an operator
    counts: dict[str, int]  # nodes per outcome

    def to_dict(self) -> dict:
        return {
            "task": self.task,
            "policy": self.policy,
            "mode": self.mode,
            "counts": self.counts,
            "nodes": [
                {
                    "state": list(n.state),
                    "distance": n.distance,
                    "outcome": n.outcome,
                    "initial": n.initial,
                    "x": n.x,
                    "y": n.y,
                }
                for n in self.nodes
            ],
            "edges": [list(e) for e in self.edges],
        }


def check_graph(task: Task, check: dict) -> StateGraph:
    """The state graph of ``task`` coloured by ``check`` (what :func:`read_check` gives, or
    ``Validation.to_dict()``). UsageError when the check is of another task, sampled, or its
    task has more than MAX_GRAPH_STATES states."""
    from hybrid.errors import SearchLimitError
    from hybrid.planning.exact import explore

    if check.get("task") != task.name:
        raise UsageError(
            f"the check is of {check.get('task')!r}, not of {task.name!r}",
            hint="name the check's own DOMAIN PROBLEM, or none to take them from the file",
        )
    if check.get("sampled"):
        raise UsageError(
            f"the check sampled {check.get('states', 0):,} states of a task too large to enumerate: "
            "there is no whole state graph to draw",
            hint="draw the check of a smaller task, one whose every reachable state is checked",
        )
    try:
        space = explore(task, max_states=MAX_GRAPH_STATES)
    except SearchLimitError:
        raise UsageError(
            f"{task.name} has more than {MAX_GRAPH_STATES:,} reachable states: too many to draw",
            hint="draw the check of a smaller task",
        ) from None
    outcomes = {tuple(row["state"]): state_outcome(row) for row in check["per_state"]}
    described = [tuple(task.describe(s)) for s in space.states]
    unknown = set(outcomes) - set(described)
    if unknown:
        example = " ".join(next(iter(unknown))) or "(no atom true)"
        raise UsageError(
            f"the check starts from {len(unknown)} state(s) that {task.name} does not reach, such as {example}",
            hint="the check file was written for another version of the task: check the policy again",
        )
    distances = space.distances
    far = max((d for d in distances.values() if d is not None), default=0)
    layers: dict[int, list[int]] = {}
    for i, state in enumerate(space.states):
        d = distances[state]
        layers.setdefault(far + 1 if d is None else d, []).append(i)
    position: dict[int, tuple[float, float]] = {}
    for d, members in layers.items():
        for rank, i in enumerate(members):  # breadth-first order within a layer
            position[i] = (-float(d), rank - (len(members) - 1) / 2)
    nodes = []
    for i, state in enumerate(space.states):
        outcome = "goal" if i in space.goal_states else outcomes.get(described[i], "unchecked")
        nodes.append(
            GraphNode(described[i], distances[state], outcome, state == task.initial_state, *position[i])
        )
    edges = sorted({(src, dst) for src, _, dst in space.edges if src != dst})
    counts = {name: sum(n.outcome == name for n in nodes) for name in (*OUTCOMES, "goal", "unchecked")}
    return StateGraph(
        task.name, str(check.get("policy", "")), str(check.get("mode", "")), nodes, edges, counts
    )


def check_figure(graph: StateGraph) -> Figure:
    """The state graph, each state a dot coloured by its outcome, the goal on the right."""
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    layers = {n.x for n in graph.nodes}
    widest = max((sum(n.x == x for n in graph.nodes) for x in layers), default=1)
    figure, (ax,) = _figure(max(6.0, 0.9 * len(layers) + 2), max(4.0, min(0.16 * widest + 1.5, 30.0)))
    ax.add_collection(
        LineCollection(
            [
                [(graph.nodes[a].x, graph.nodes[a].y), (graph.nodes[b].x, graph.nodes[b].y)]
                for a, b in graph.edges
            ],
            colors="#b0b0b0",
            linewidths=0.3,
            alpha=0.6,
            zorder=1,
        )
    )
    size = 30 if len(graph.nodes) < 300 else 12
    ax.scatter(
        [n.x for n in graph.nodes],
        [n.y for n in graph.nodes],
        s=size,
        c=[COLOURS[n.outcome] for n in graph.nodes],
        edgecolors=["black" if n.initial else "none" for n in graph.nodes],
        linewidths=1.2,
        zorder=2,
    )
    words = {
        "optimal": "optimal",
        "longer": "reaches the goal, longer",
        "fails": "fails",
        "goal": "goal state",
        "unchecked": "dead end / not checked",
    }
    handles = [
        Line2D(
            [],
            [],
            marker="o",
            linestyle="",
            color=COLOURS[name],
            label=f"{words[name]} ({graph.counts[name]})",
        )
        for name in (*OUTCOMES, "goal", "unchecked")
        if graph.counts[name]
    ]
    handles.append(
        Line2D(
            [],
            [],
            marker="o",
            linestyle="",
            markerfacecolor="white",
            markeredgecolor="black",
            label="initial state",
        )
    )
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    distances = sorted({n.distance for n in graph.nodes if n.distance is not None})
    ax.set_xticks([-d for d in distances])
    ax.set_xticklabels([str(d) for d in distances], fontsize=7)
    ax.set_xlabel("steps to the goal (optimal)")
    ax.set_yticks([])
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    ax.autoscale_view()
    mode = f", {graph.mode}" if graph.mode else ""
    ax.set_title(f"{graph.task}: {graph.policy}{mode}, from each state", fontsize=10)
    return figure


# -- writing -------------------------------------------------------------------------------------
def output_path(default: Path, out: str | None, fmt: str | None) -> tuple[Path, str]:
    """Where a figure goes and in which format: ``--out`` (its suffix names the format unless
    ``--format`` does), else ``default`` with the format's suffix (PNG unless told)."""
    if fmt is not None and fmt not in FORMATS:
        raise UsageError(f"--format must be one of {', '.join(FORMATS)}, not {fmt!r}")
    if out is None:
        fmt = fmt or "png"
        return default.with_suffix("." + fmt), fmt
    path = Path(out)
    suffix = path.suffix.lower().lstrip(".")
    if fmt is None:
        if suffix not in FORMATS:
            raise UsageError(
                f"cannot tell the format of {out}: it ends neither in .png nor .svg",
                hint="name the file .png or .svg, or pass --format",
            )
        return path, suffix
    if suffix in FORMATS and suffix != fmt:
        raise UsageError(f"--out {out} is a .{suffix} file but --format is {fmt}", hint="give one of the two")
    return (path if suffix == fmt else path.with_name(path.name + "." + fmt)), fmt


def save(figure: Figure, path: Path, fmt: str) -> None:
    """Write ``figure`` to ``path`` (UsageError when the folder cannot be written)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        import matplotlib

        # an SVG without a date and with ids from a fixed salt: the same figure writes the same file
        with matplotlib.rc_context({"svg.hashsalt": "hybrid"}):
            figure.savefig(path, format=fmt, dpi=120, metadata={"Date": None} if fmt == "svg" else None)
    except OSError as error:
        raise UsageError(f"cannot write {path}: {error.strerror}", hint="choose another --out") from None
