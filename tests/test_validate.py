"""hybrid.validate: any policy against the optimum, checked against an independent rollout over
unified-planning's SequentialSimulator (its own states, applicable actions and goal test, its own
breadth-first distances), for a hand-written policy, a TorchScript module and an SB3 MaskablePPO."""

from __future__ import annotations

import json
import warnings
import zipfile
from collections import deque
from dataclasses import replace

import numpy as np
import pytest
import torch

from hybrid.cli import main
from hybrid.errors import InputFileError, PlanFileError, UsageError
from hybrid.model import load_task
from hybrid.model.encode import state_to_vector
from hybrid.model.parse import parse_files
from hybrid.planning.exact import explore
from hybrid.plans import format_plan
from hybrid.sim import simulator_of
from hybrid.validate import (
    PlanPolicy,
    SB3Policy,
    TorchScriptPolicy,
    check_policy,
    load_policy,
    render,
    start_states,
    wilson_interval,
)

from .conftest import project_paths

PAPER = project_paths("kitchen", "boil-water-paper")
pytestmark = pytest.mark.filterwarnings("ignore:`torch.jit.:DeprecationWarning")


@pytest.fixture(scope="module")
def task():
    return load_task(*PAPER)


@pytest.fixture(scope="module")
def space(task):
    return explore(task)


def _optimal_operator(task, space):
    """The first operator (by index) that leads one step closer to the goal, per state."""
    sim, distances = simulator_of(task), space.distances

    def choose(state: int) -> int | None:
        for op in sim.applicable(state):
            if distances[sim.successor(state, op)] == distances[state] - 1:
                return op
        return None

    return choose


@pytest.fixture(scope="module")
def erring(task, space):
    """A hand-written policy: the optimal plan everywhere but in one state on the initial state's
    optimal path, where it takes the first other applicable operator."""
    optimal = _optimal_operator(task, space)
    sim = simulator_of(task)
    state = task.initial_state
    for _ in range(3):
        state = sim.successor(state, optimal(state))
    wrong_state = state
    wrong = next(op for op in sim.applicable(wrong_state) if op != optimal(wrong_state))

    def policy(state: int) -> int | None:
        return wrong if state == wrong_state else optimal(state)

    return policy, wrong_state, wrong


# -- the independent rollout -----------------------------------------------------------------
class UnifiedPlanningWorld:
    """The task as unified-planning's SequentialSimulator sees it: every state reachable from the
    initial one (keyed by its atoms' bits), its applicable actions and successors (hybrid operator
    indices mapped to unified-planning's action instances by name), its goal test, and the
    breadth-first distances to the goal over that graph."""

    def __init__(self, task):
        from unified_planning.shortcuts import SequentialSimulator

        parsed = parse_files(*PAPER)
        self.task = task
        problem = parsed.up_problem
        checked = parsed.checked
        objects = {name: problem.object(checked.reader_name("object", name)) for name, _ in task.objects}
        self.fluents = [problem.fluent(a.predicate)(*(objects[x] for x in a.args)) for a in task.atoms]
        by_name = {}
        for index, op in enumerate(task.operators):
            key = (
                checked.reader_name("action", op.schema),
                tuple(checked.reader_name("object", a) for a in op.args),
            )
            by_name[key] = index
        self.successors: dict[int, dict[int, int]] = {}  # bits -> {operator: successor bits}
        goals = set()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            simulator = SequentialSimulator(problem)
            initial = simulator.get_initial_state()
            queue = deque([initial])
            self.successors[self.bits(initial)] = {}
            while queue:
                up_state = queue.popleft()
                here = self.bits(up_state)
                if simulator.is_goal(up_state):
                    goals.add(here)
                for action, params in simulator.get_applicable_actions(up_state):
                    child = simulator.apply(up_state, action, params)
                    there = self.bits(child)
                    self.successors[here][by_name[(action.name, tuple(p.object().name for p in params))]] = (
                        there
                    )
                    if there not in self.successors:
                        self.successors[there] = {}
                        queue.append(child)
        back = {}
        for src, targets in self.successors.items():
            for dst in targets.values():
                back.setdefault(dst, set()).add(src)
        self.distance, queue = dict.fromkeys(goals, 0), deque(goals)
        while queue:
            state = queue.popleft()
            for src in back.get(state, ()):
                if src not in self.distance:
                    self.distance[src] = self.distance[state] + 1
                    queue.append(src)

    def bits(self, up_state) -> int:
        return sum(1 << i for i, f in enumerate(self.fluents) if up_state.get_value(f).is_true())

    def rollouts(self, choose, max_steps: int = 500) -> dict[int, dict]:
        """The greedy policy ``choose(observation, mask) -> operator`` from every solvable non-goal
        state: whether it reaches the goal, in how many steps, and its first step off the optimum."""
        distance, n_atoms = self.distance, len(self.fluents)
        out = {}
        for start, d in distance.items():
            if d == 0:
                continue
            here, visited, steps, bad, reached = start, {start}, 0, None, False
            while steps < max_steps:
                applicable = self.successors[here]
                observation = np.array([here >> i & 1 for i in range(n_atoms)], dtype=np.int8)
                mask = np.zeros(len(self.task.operators), dtype=np.int8)
                mask[list(applicable)] = 1
                op = choose(observation, mask)
                optimal = {o for o, after in applicable.items() if distance.get(after) == distance[here] - 1}
                if bad is None and op not in optimal:
                    bad = (here, op, optimal)
                if op not in applicable:
                    break
                here = applicable[op]
                steps += 1
                if distance.get(here) == 0:
                    reached = True
                    break
                if here in visited:
                    break
                visited.add(here)
            out[start] = {"reached": reached, "steps": steps, "distance": d, "bad": bad}
        return out


@pytest.fixture(scope="module")
def world(task):
    return UnifiedPlanningWorld(task)


def assert_equal_to_unified_planning(task, result, expected: dict[int, dict]):
    """The check's shares, per-state outcomes and first bad decisions equal the independent rollout's."""
    n = len(expected)
    assert result.states == n
    assert result.reaches_goal == pytest.approx(sum(e["reached"] for e in expected.values()) / n)
    optimal = sum(e["reached"] and e["steps"] == e["distance"] for e in expected.values())
    assert result.optimal == pytest.approx(optimal / n)
    by_start = {task.state_from_atoms(s.state): s for s in result.per_state}
    assert set(by_start) == set(expected)
    for start, e in expected.items():
        assert by_start[start].reached == int(e["reached"])
        assert by_start[start].optimal_length == e["distance"]
    failures = {task.state_from_atoms(f.start): f for f in result.failures}
    failing = {s for s, e in expected.items() if not (e["reached"] and e["steps"] == e["distance"])}
    assert set(failures) == failing
    for start in failing:
        here, op, optimal = expected[start]["bad"]
        decision = failures[start].decision
        assert task.state_from_atoms(decision.state) == here
        assert decision.chosen == (task.operators[op].name if op is not None and op >= 0 else None)
        assert set(decision.optimal) == {task.operators[o].name for o in optimal}


def test_a_hand_written_policy_equals_unified_planning(task, world, erring):
    policy, wrong_state, wrong = erring
    result = check_policy(task, policy)
    expected = world.rollouts(
        lambda observation, mask: policy(int(observation @ (1 << np.arange(len(observation)))))
    )
    assert_equal_to_unified_planning(task, result, expected)
    assert 0 < result.optimal < 1  # it errs, and the error costs steps or the goal
    first = next(f for f in result.failures if task.state_from_atoms(f.start) == wrong_state)
    assert first.decision.step == 1 and first.decision.chosen == task.operators[wrong].name
    assert (
        first.outcome in ("suboptimal", "cycle")
        and result.mode == "greedy"
        and result.reaches_goal_interval is None
    )


class GoalCounting(torch.nn.Module):
    """A hand-written torch policy: one linear layer scoring each operator by the goal atoms true
    after it (its unconditional adds and deletes), ties to the lower index."""

    def __init__(self, task):
        super().__init__()
        goal = task.goal_atoms
        n_atoms, n_ops = len(task.atoms), len(task.operators)
        adds = torch.zeros((n_atoms, n_ops))
        deletes = torch.zeros((n_atoms, n_ops))
        for j, op in enumerate(task.operators):
            for i in range(n_atoms):
                if goal >> i & 1:
                    adds[i, j] = float(op.add >> i & 1)
                    deletes[i, j] = float(op.delete >> i & 1 and not op.add >> i & 1)
        self.layer = torch.nn.Linear(n_atoms, n_ops)
        with torch.no_grad():
            self.layer.weight.copy_(-(adds + deletes).T)
            self.layer.bias.copy_(adds.sum(0))

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.layer(observation)


@pytest.fixture(scope="module")
def torchscript_file(task, tmp_path_factory):
    path = tmp_path_factory.mktemp("policies") / "goal-counting.pt"
    torch.jit.script(GoalCounting(task)).save(str(path))
    return path


def test_a_torchscript_policy_equals_unified_planning(task, world, torchscript_file, capsys):
    policy = load_policy(torchscript_file, task)
    assert isinstance(policy, TorchScriptPolicy)
    result = check_policy(task, policy)
    module = torch.jit.load(str(torchscript_file))

    def choose(observation, mask):
        with torch.no_grad():
            scores = module(torch.as_tensor(observation, dtype=torch.float32)[None])[0].numpy()
        allowed = np.flatnonzero(mask)
        return int(allowed[np.argmax(scores[allowed])])

    assert_equal_to_unified_planning(task, result, world.rollouts(choose))
    assert result.failures and result.score == "output"
    sampled = check_policy(task, policy, rollouts=2, seed=2, max_steps=20)
    assert sampled.mode == "stochastic" and sampled.reaches_goal_interval is not None
    args = ["--rollouts", "2", "--seed", "2", "--max-steps", "20", "--json"]
    main(["check", "--policy", str(torchscript_file), "kitchen", "boil-water-paper", *args])
    assert json.loads(capsys.readouterr().out)["policy_check"] == json.loads(json.dumps(sampled.to_dict()))
    decision = result.failures[0].decision
    assert set(decision.scores) == {decision.chosen, *decision.optimal}


@pytest.fixture(scope="module")
def maskable_zip(tmp_path_factory):
    """A MaskablePPO trained a few hundred steps on the flat wrapper, saved as its .zip."""
    from sb3_contrib import MaskablePPO
    from sb3_contrib.common.wrappers import ActionMasker

    from hybrid.env import FlatActionWrapper, HybridEnv

    torch.set_num_threads(1)
    env = ActionMasker(
        FlatActionWrapper(HybridEnv(load_task(*PAPER), max_steps=50)), lambda e: e.unwrapped.operator_mask()
    )
    model = MaskablePPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=2, seed=0, device="cpu")
    model.learn(256)
    path = tmp_path_factory.mktemp("policies") / "maskable.zip"
    model.save(str(path))
    return path


def test_maskable_ppo_through_the_cli_equals_the_library_and_unified_planning(
    task, world, maskable_zip, capsys
):
    from sb3_contrib import MaskablePPO

    code = main(["check", "--policy", str(maskable_zip), "kitchen", "boil-water-paper", "--json"])
    data = json.loads(capsys.readouterr().out)
    policy = load_policy(maskable_zip, task)
    assert isinstance(policy, SB3Policy) and policy.maskable and policy.space == "flat"
    library = check_policy(task, policy)
    assert data["policy_check"] == json.loads(json.dumps(library.to_dict()))
    assert code == (12 if library.initial_reaches_goal < 1 else 0 if library.passed() else 15)
    model = MaskablePPO.load(str(maskable_zip), device="cpu")

    def choose(observation, mask):
        action, _ = model.predict(observation, deterministic=True, action_masks=mask.astype(bool))
        return int(action)

    assert_equal_to_unified_planning(task, library, world.rollouts(choose))
    assert library.score == "probability"
    for failure in library.failures:
        if failure.decision.chosen is not None:
            assert all(0.0 <= p <= 1.0 for p in failure.decision.scores.values())


def test_a_plan_file_policy_follows_its_plan_and_fails_off_it(task, space, tmp_path, capsys):
    from hybrid.planning import astar

    plan = list(astar(task).plan)
    path = tmp_path / "optimal.plan"
    path.write_text(format_plan(task, plan))
    policy = load_policy(path, task)
    assert isinstance(policy, PlanPolicy)
    result = check_policy(task, policy)
    assert result.reaches_goal == pytest.approx(len(plan) / result.states)  # the plan's states, no other
    assert result.optimal == result.reaches_goal and result.initial_plan == tuple(
        task.operators[op].name for op in plan
    )
    off = result.failures[0]
    assert off.outcome == "no_action" and off.decision.chosen is None and off.decision.optimal
    assert main(["check", "--policy", str(path), "kitchen", "boil-water-paper"]) == 15  # fails off its path
    out = capsys.readouterr().out
    assert "reaches the goal: yes" in out and "no action" in out


def test_stochastic_rollouts_give_wilson_intervals(task, space):
    optimal = _optimal_operator(task, space)

    def flaky(state: int, rng: np.random.Generator) -> int | None:
        """Optimal, but gives up (no action) with probability 0.2 in every state."""
        return None if rng.random() < 0.2 else optimal(state)

    result = check_policy(task, flaky, rollouts=30, rng=np.random.default_rng(1))
    starts = [s for s in space.states if space.distances[s] not in (None, 0)]
    truth = float(np.mean([0.8 ** space.distances[s] for s in starts]))
    low, high = result.reaches_goal_interval
    assert low < truth < high and result.mode == "stochastic" and result.rollouts == 30
    reached = round(result.reaches_goal * result.states * 30)
    assert result.reaches_goal_interval == pytest.approx(wilson_interval(reached, result.states * 30))
    assert result.optimal == result.reaches_goal  # an optimal policy that reaches the goal does so optimally
    assert all(f.outcome == "no_action" for f in result.failures)
    again = check_policy(task, flaky, rollouts=30, rng=np.random.default_rng(1))
    assert again == result  # the same generator, the same numbers
    assert "Wilson" in render(result)


def test_wilson_interval_known_values():
    assert wilson_interval(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    assert wilson_interval(0, 20) == pytest.approx((0.0, 0.1611), abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_a_factored_group_vector_is_read_as_the_operator_it_names(task, space):
    from hybrid.model.encode import ActionGroups

    groups, optimal = ActionGroups.of(task), _optimal_operator(task, space)
    flat = check_policy(task, optimal)
    factored = check_policy(task, lambda state: groups.encode(optimal(state)))
    assert flat.optimal == factored.optimal == 1.0


def test_bad_inputs_are_clear_errors(task, tmp_path, torchscript_file):
    with pytest.raises(InputFileError, match="policy file not found"):
        load_policy(tmp_path / "missing.zip", task)
    with pytest.raises(InputFileError, match="not a hybrid run folder"):
        load_policy(tmp_path, task)
    weights = tmp_path / "weights.pt"
    torch.save(GoalCounting(task).state_dict(), weights)
    with pytest.raises(InputFileError, match="neither a Stable-Baselines3 model nor a TorchScript module"):
        load_policy(weights, task)
    other = load_task(*project_paths("kitchen", "boil-water"))
    with pytest.raises(
        InputFileError, match=r"fails on a batch of one observation of 16 atoms: .*1x16 and 10x8"
    ):
        load_policy(torchscript_file, other)
    with pytest.raises(InputFileError, match=r"maps a \(1, 10\) observation to shape \(1, 3\)"):
        TorchScriptPolicy(torch.jit.script(torch.nn.Linear(10, 3)), task, name="three-scores")
    broken = tmp_path / "broken.zip"
    with zipfile.ZipFile(broken, "w") as archive:
        archive.writestr("data", "not json")
        archive.writestr("policy.pth", b"")
    with pytest.raises(InputFileError, match="no readable 'data' member"):
        load_policy(broken, task)
    plan = tmp_path / "bad.plan"
    plan.write_text("(fly kettle)\n")
    with pytest.raises(PlanFileError, match="unknown action 'fly'"):
        load_policy(plan, task)
    with pytest.raises(UsageError, match=r"an action of shape \(2, 2\)"):
        check_policy(task, lambda state: np.zeros((2, 2)))
    with pytest.raises(UsageError, match="rollouts must be at least 1"):
        check_policy(task, lambda state: 0, rollouts=0)


def test_the_cli_reports_bad_files_without_a_traceback(capsys, tmp_path):
    code = main(["check", "--policy", str(tmp_path / "nope.zip"), "kitchen", "boil-water-paper"])
    err = capsys.readouterr().err
    assert code == 3 and "policy file not found" in err and "Traceback" not in err
    assert main(["check", "kitchen", "boil-water-paper"]) == 2  # DOMAIN PROBLEM without --policy
    assert "--policy FILE DOMAIN PROBLEM" in capsys.readouterr().err


def test_a_run_folder_checked_with_policy_equals_hybrid_check_rundir(tmp_path, capsys):
    """The --policy form wraps the run's agent (grounded groups here): hybrid's own check's numbers."""
    folder = tmp_path / "bw"
    args = [
        "kitchen",
        "boil-water-paper",
        "--groups",
        "grounded",
        "--iterations",
        "600",
        "--out",
        str(folder),
    ]
    main(["train", *args, "--json"])
    capsys.readouterr()
    own_code = main(["check", str(folder), "--json"])
    own = json.loads(capsys.readouterr().out)
    code = main(["check", "--policy", str(folder), "kitchen", "boil-water-paper", "--json"])
    ours = json.loads(capsys.readouterr().out)
    assert code == own_code and ours["verdict"]["reaches_goal"] == own["verdict"]["reaches_goal"]
    for key in ("states", "sampled", "reaches_goal", "optimal", "mean_excess", "dead_ends"):
        assert ours["policy_check"][key] == pytest.approx(own["policy_check"][key])
    assert ours["policy_check"]["score"] == "Q"
    code = main(["check", "--policy", str(folder), "kitchen", "boil-water"])
    assert code == 3 and "whose atoms or operators differ" in capsys.readouterr().err


def test_action_costs_judge_by_cost_to_go():
    """On tests/pddl/roads the shortest plans are not the cheapest: a policy that takes the fewest
    steps is optimal in steps and fails on cost, one that follows the cost-to-go the other way."""
    from pathlib import Path

    roads = Path(__file__).resolve().parent / "pddl" / "roads"
    task = load_task(roads / "domain.pddl", roads / "problems" / "detour.pddl", use_cache=False)
    space = explore(task)
    sim, steps, costs = simulator_of(task), space.distances, space.cost_distances
    operator_costs = task.operator_costs

    def fewest_steps(state):
        return next(o for o in sim.applicable(state) if steps[sim.successor(state, o)] == steps[state] - 1)

    def cheapest(state):
        return next(
            o
            for o in sim.applicable(state)
            if operator_costs[o] + costs[sim.successor(state, o)] == costs[state]
        )

    short, cheap = check_policy(task, fewest_steps), check_policy(task, cheapest)
    assert not short.unit_costs and short.optimal == 1.0 and 0 < short.cost_optimal < 1
    assert cheap.cost_optimal == 1.0 and cheap.optimal < 1 and cheap.failures_total == 0
    assert short.failures_total == round((1 - short.cost_optimal) * short.states)
    for failure in short.failures:
        decision = failure.decision
        state = task.state_from_atoms(decision.state)
        assert (
            failure.outcome == "suboptimal"
            and failure.cost > failure.optimal_cost == costs[task.state_from_atoms(failure.start)]
        )
        for name in decision.optimal:  # each named operator keeps to the cost-to-go; the chosen one does not
            op = task.operator(name)
            assert operator_costs[op] + costs[sim.successor(state, op)] == costs[state]
        chosen = task.operator(decision.chosen)
        assert operator_costs[chosen] + costs[sim.successor(state, chosen)] > costs[state]
    assert "optimal cost" in render(short)


def test_a_large_task_is_checked_on_the_sample_hybrid_check_draws(task, space):
    from hybrid.learn.check import start_states as hybrid_start_states

    optimal = _optimal_operator(task, space)
    result = check_policy(task, optimal, max_states=50, sample=30, seed=3)
    theirs = hybrid_start_states(task, max_states=50, sample=30, seed=3)
    assert result.sampled and result.states == len(theirs.states) == 30
    assert [task.state_from_atoms(s.state) for s in result.per_state] == theirs.states
    assert [s.optimal_length for s in result.per_state] == theirs.distances
    ours = start_states(task, max_states=50, sample=30, seed=3)
    assert [list(plan) for plan in ours.plans] == theirs.plans  # what learn/check.py hands the demonstrations
    assert start_states(task).plans is None
    assert result.optimal == 1.0 and result.optimal_interval == pytest.approx(wilson_interval(30, 30))


def test_a_smaller_sample_is_the_first_part_of_a_larger_one(task):
    """Starts.first(n) is what start_states finds with sample=n, without a search of its own."""
    large = start_states(task, max_states=50, sample=40, seed=5)
    for n in (1, 7, 40):
        small, part = start_states(task, max_states=50, sample=n, seed=5), large.first(n)
        assert part.states == small.states and part.dead_ends == small.dead_ends
        assert part.found_at == small.found_at and part.plans == small.plans
    searched = len(large.distances.plans)
    large.first(10).plans  # noqa: B018 -- the plans are the larger sample's, found already
    assert len(large.distances.plans) == searched
    every = start_states(task)
    assert every.first(3) is every  # enumerated: every state, whatever the sample


def test_hybrid_runs_find_their_start_states_once(task, monkeypatch):
    """The policy check's start states are found once per task, limit and seed in a process: the
    learner's pool, its demonstrations and the final check share one pool's searches."""
    import hybrid.learn.check as check
    import hybrid.validate as validate
    from hybrid.learn.demos import demonstration_plans

    searched = []
    real = validate.PlannerSearch.__call__

    def counting(self, task, start):
        searched.append(start)
        return real(self, task, start)

    monkeypatch.setattr(validate.PlannerSearch, "__call__", counting)
    fresh = load_task(*PAPER)  # a task object no earlier test has asked about
    pool = check.start_states(fresh, max_states=50, sample=20, seed=2)
    assert pool.sampled and len(searched) == len(set(searched)) >= 20
    before = len(searched)
    again = check.start_states(fresh, max_states=50, sample=8, seed=2)
    assert again.states == pool.states[:8] and again.plans == pool.plans[:8]
    assert len(searched) == before  # no search: the prefix of the pool found already
    plans = demonstration_plans(fresh, 5, seed=2, starts=pool)
    assert len(searched) == before
    sim = simulator_of(fresh)
    assert plans[0][0] == fresh.initial_state and len(plans) == 5
    for start, steps in plans[1:]:
        assert start in pool.states[:5] and steps == pool.plans[pool.states.index(start)]
        state = start
        for op in steps:
            state = sim.successor(state, op)
        assert fresh.goal_reached(state)
    assert check.start_states(fresh, max_states=50, sample=30, seed=2).states[:20] == pool.states
    assert len(searched) > before  # a larger sample searches again


@pytest.mark.parametrize("algorithm", ["DQN", "PPO"])
def test_sb3_dqn_on_the_flat_wrapper_and_ppo_on_the_factored_env(task, algorithm, tmp_path):
    import stable_baselines3

    from hybrid.env import FlatActionWrapper, HybridEnv

    torch.set_num_threads(1)
    env = HybridEnv(task, max_steps=30)
    if algorithm == "DQN":
        env = FlatActionWrapper(env)
        model = stable_baselines3.DQN("MlpPolicy", env, learning_starts=32, seed=0, device="cpu")
    else:
        model = stable_baselines3.PPO(
            "MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu"
        )
    model.learn(64)
    path = tmp_path / f"{algorithm}.zip"
    model.save(str(path))
    policy = load_policy(path, task)
    assert policy.space == ("flat" if algorithm == "DQN" else "factored")
    result = check_policy(task, policy, max_failures=len(task.operators) * 1000)
    assert result.score == ("Q" if algorithm == "DQN" else "probability")
    loaded = type(model).load(str(path), device="cpu")
    by_start = {task.state_from_atoms(s.state): s for s in result.per_state}
    groups = env.unwrapped.groups
    failures = {task.state_from_atoms(f.start): f for f in result.failures}
    for start, outcome in by_start.items():  # the first step as the model's own predict takes it
        observation = np.array([start >> i & 1 for i in range(len(task.atoms))], dtype=np.int8)
        action, _ = loaded.predict(observation, deterministic=True)
        operator = int(action) if algorithm == "DQN" else groups.decode(action)
        if operator is None or not task.operators[operator].applicable(start):
            assert outcome.reached == 0 and failures[start].outcome == "stuck"
            assert failures[start].decision.step == 1
            assert failures[start].decision.chosen == (
                None if operator is None else task.operators[operator].name
            )
    failure = next(f for f in result.failures if f.decision and f.decision.scores)
    value = next(iter(failure.decision.scores.values()))
    assert isinstance(value, float) if algorithm == "DQN" else isinstance(value, tuple)


def test_objectives_requirements_and_argument_checks_on_the_command_line(capsys):
    """--objective names the task (its goal: here the end of the paper's sequence), --require
    optimal asks for the optimum, and the RUNDIR form refuses the --policy form's arguments."""
    paper_plan = str(project_paths("kitchen", "boil-water")[0].parent / "plans" / "boil-water.paper.plan")
    code = main(
        ["check", "--policy", paper_plan, "kitchen", "--objective", "boil-water-paper-goal", "--json"]
    )
    data = json.loads(capsys.readouterr().out)
    assert (
        code == 15 and data["verdict"]["reaches_goal"] and data["policy_check"]["initial_reaches_goal"] == 1.0
    )
    assert data["task"] == "kitchen/boil-water" and 0 < data["policy_check"]["reaches_goal"] < 1
    assert main(["check", "some-run", "--rollouts", "5"]) == 2
    assert "hybrid check takes RUNDIR, or --policy" in capsys.readouterr().err


def test_a_callable_on_the_factored_environment(task, space):
    """A callable on HybridEnv's info (a tuple of group masks) that returns group vectors: the
    optimal policy, so it passes the optimal requirement."""

    from hybrid.model.encode import ActionGroups
    from hybrid.validate import CallablePolicy

    groups, optimal = ActionGroups.of(task), _optimal_operator(task, space)
    seen = []

    def factored(observation, info):
        seen.append(len(info["action_mask"]))
        return groups.encode(optimal(int(observation @ (1 << np.arange(len(observation))))))

    result = check_policy(task, CallablePolicy(factored, space="factored"))
    assert result.passed("optimal") and set(seen) == {len(groups.sizes)}
    with pytest.raises(UsageError, match="unknown policy space 'grouped'"):
        CallablePolicy(factored, space="grouped")


def test_a_sampled_cost_task_reports_the_cost_share_only():
    from pathlib import Path

    roads = Path(__file__).resolve().parent / "pddl" / "roads"
    task = load_task(roads / "domain.pddl", roads / "problems" / "detour.pddl", use_cache=False)
    sim = simulator_of(task)
    result = check_policy(task, lambda state: sim.applicable(state)[0], max_states=20, sample=5, seed=0)
    assert (
        result.sampled and result.states == 5 and result.optimal is None and result.optimal_interval is None
    )
    assert result.cost_optimal_interval is not None and "at the optimal cost" in render(result)


def test_render_words_its_failure_lines_for_any_count(task, erring):
    """render(failures=N) names what failed (start states of a greedy check) and never 'the first 0'."""
    policy, _, _ = erring
    result = check_policy(task, policy)
    total = result.failures_total
    assert total > 1
    assert f"{total} failing start states (their first bad decisions are in --json)" in render(
        result, failures=0
    )
    assert "first 0" not in render(result, failures=0) and "from (" not in render(result, failures=0)
    assert f"{total} failing start states; the first bad decision of the first 2:" in render(
        result, failures=2
    )
    assert f"{total} failing start states; the first bad decisions:" in render(result, failures=total)
    one = replace(result, failures_total=1, failures=result.failures[:1])
    assert "1 failing start state; its first bad decision:" in render(one)


def test_start_outcome_and_the_optimal_next_steps_are_one_rule(task, space):
    """StartOutcome.outcome is start_outcome's rule; Distances.optimal_operators are the operators
    one cost-to-go step down (what the view's steps and the check's bad decisions both show)."""
    from hybrid.validate import Distances, start_outcome

    assert start_outcome(1, 1, 1) == "optimal" and start_outcome(1, 1, 0) == "longer"
    assert start_outcome(1, 0, 0) == "fails" and start_outcome(4, 2, 2) == "fails"
    result = check_policy(task, _optimal_operator(task, space))
    assert {per.outcome for per in result.per_state} == {"optimal"}
    sim, distances = simulator_of(task), Distances(task, space)
    for state in space.states[:40]:
        expected = [
            op
            for op in sim.applicable(state)
            if space.distances[state]
            and space.distances[sim.successor(state, op)] == space.distances[state] - 1
        ]
        assert distances.optimal_operators(state) == expected


def _first_step_off_the_optimum(task, choose, start):
    """The old judge's rule, step by step: the first state on the greedy path from ``start`` whose
    chosen operator is not among Distances.optimal_operators there, and its 1-based step."""
    distances = start_states(task).distances
    sim, state, seen = simulator_of(task), start, {start}
    for step in range(1, 501):
        op = choose(state)
        if op is None or op not in distances.optimal_operators(state, sim):
            return state, step
        state = sim.successor(state, op)
        if task.goal_reached(state) or state in seen:
            return None
        seen.add(state)
    return None


def test_the_first_bad_decision_is_found_after_the_rollout_and_optimal_only_stops_there(
    task, torchscript_file
):
    """A failing rollout is judged once it ends (a rollout at the optimal cost took optimal steps
    only), with the same first bad decision as judging every step; optimal_only stops each rollout
    there and gives the full check's optimal shares and decisions for at most the optimal number
    of the policy's steps per start state."""
    policy = load_policy(torchscript_file, task)
    calls = []
    real_act = policy.act

    def counted(observation, info, state, greedy, rng):
        calls.append(state)
        return real_act(observation, info, state, greedy, rng)

    policy.act = counted
    full = check_policy(task, policy)
    full_calls, calls[:] = len(calls), []
    cut = check_policy(task, policy, optimal_only=True)
    assert 0 < full.cost_optimal < 1 and full.failures_total > 10
    assert cut.optimal_only and not full.optimal_only
    assert (cut.cost_optimal, cut.optimal, cut.failures_total) == (
        full.cost_optimal,
        full.optimal,
        full.failures_total,
    )
    assert cut.reaches_goal == cut.cost_optimal and cut.mean_excess is None
    assert [s.cost_optimal for s in cut.per_state] == [s.cost_optimal for s in full.per_state]
    assert [(f.start, f.decision) for f in cut.failures] == [(f.start, f.decision) for f in full.failures]
    assert {f.outcome for f in cut.failures} == {"off_optimal"}
    starts = start_states(task)
    optimal_steps = sum(starts.distances.length(s) for s in starts.states)
    # at most the optimal number of the policy's steps from each start state (and the initial one)
    assert (
        len(calls) <= optimal_steps + starts.distances.length(task.initial_state) and len(calls) <= full_calls
    )

    module = torch.jit.load(str(torchscript_file))
    sim = simulator_of(task)

    def choose(state):  # the module's greedy choice among the applicable operators
        observation = torch.as_tensor(state_to_vector(state, len(task.atoms)), dtype=torch.float32)
        with torch.no_grad():
            scores = module(observation[None])[0].numpy()
        allowed = np.flatnonzero(state_to_vector(sim.applicable_mask(state), len(task.operators)))
        return int(allowed[np.argmax(scores[allowed])]) if len(allowed) else None

    for failure in full.failures[:20]:
        expected = _first_step_off_the_optimum(task, choose, task.state_from_atoms(failure.start))
        assert expected is not None
        assert (task.state_from_atoms(failure.decision.state), failure.decision.step) == expected
    assert "each rollout stopped at its first step off the optimal operators" in render(cut)
    assert "reach the goal" not in render(cut).splitlines()[0]
    with pytest.raises(UsageError, match="optimal_only judges a greedy policy"):
        check_policy(task, policy, rollouts=2, optimal_only=True)
