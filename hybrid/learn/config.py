"""The learner's configuration: one frozen dataclass, every field documented, written beside each run.

The field defaults are the paper's best configuration (Zamani et al. 2018, Table 4: IR, UER, local
estimate, DRL2, trainable network), its hyperparameters (Sec. 3.3, 4.2), its stop rule (the first
optimal test episode) and its cap (150,000 iterations): the ``paper`` preset, which the study
trains. The named presets (:data:`PRESETS`, ``hybrid train --preset``) put options on top of them;
``hybrid``, the command line's default, is hybrid's best options, measured in docs/learning.md.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields

from hybrid.errors import UsageError

# The names users type. Kept here, free of torch, so that the command line starts fast; the
# modules that implement them (nets, replay, targets, policy) check that they agree.
NETWORKS = {"drl1": 1, "drl2": 2, "drl3": 3, "drl4": 4, "relational": 4}  # hidden layers; relational: rounds
MEMORIES = ("uer", "per")
ESTIMATES = ("local", "global", "mean")
MASKS = ("none", "grounded", "applicable")
GROUP_VALUES = ("grounded", "typed")  # hybrid.model.encode.GROUP_VALUES (a test keeps them equal)

REWARDS = {"ir": "intermediate", "otr": "terminal", "pbr": "potential", "hpbr": "heuristic"}
SOURCES = ("trainable", "target")
OBSERVATIONS = ("atoms", "tensor")
STOP_RULES = ("none", "first-optimal", "first-success", "optimal-policy")
STARTS = ("initial", "random", "reachable")
HEADS = ("shared", "per-schema")


# hybrid's best options (docs/learning.md, "Defaults"): DQfD's demonstrations kept apart with the
# large-margin loss, training episodes started anywhere, the greedy and random choices among the
# applicable operators (the symbolic half's action mask, which lifted the policy's optimal share on
# states no demonstration visited: ferry's problem1 92 % against 84-86 % without), and the optimal-policy stop
# rule (on the policy check, sampled on large tasks) under a cap, so that a run ends when the
# policy is optimal from most states rather than at one optimal plan.
HYBRID_OPTIONS: dict[str, object] = {
    "demonstrations": 500,
    "demo_batch": 16,
    "margin": 1.0,
    "starts": "reachable",
    "mask": "applicable",
    "stop": "optimal-policy",
    "iterations": 50_000,
}
PRESETS: dict[str, dict[str, object]] = {
    "hybrid": HYBRID_OPTIONS,
    "paper": {},  # TrainConfig's field defaults, exactly
}
DEFAULT_PRESET = "hybrid"


@dataclass(frozen=True)
class TrainConfig:
    reward: str = field(default="ir", metadata={"choices": tuple(REWARDS)})
    """ir: 0.1 the first time in an episode a goal atom holds (at most k-1) and 1 at the goal;
    otr: only the goal's 1; pbr: otr plus potential-based shaping by the goal atoms (hybrid's;
    it keeps otr's optimal policies); hpbr: otr plus shaping by the planner's LM-cut estimate of
    the distance to the goal (hybrid's, after Gehring et al. 2022; also keeps otr's optimal
    policies). All pay -0.01 a step."""
    estimate: str = field(default="local", metadata={"choices": ESTIMATES})
    """The next-state value: local (max within each group, eq. 8), global (max over the action's
    used groups, eq. 6), or mean (hybrid's: the mean of the group maxima that the greedy action in
    s' uses; hybrid.learn.targets)."""
    source: str = field(default="trainable", metadata={"choices": SOURCES})
    """Which network gives V(s'): the trainable network itself, or a target network copied from it
    every ``target_update`` iterations."""
    double: bool = False
    """Double DQN: the trainable network picks the next action, the source network values it."""
    net: str = field(default="drl2", metadata={"choices": tuple(NETWORKS)})
    """drl1..drl4: 1 to 4 fully connected ReLU hidden layers."""
    width: int = 128
    """Units per hidden layer (the paper does not give it)."""
    memory: str = field(default="uer", metadata={"choices": MEMORIES})
    """uer: uniform replay; per: rank-based prioritized replay."""
    heads: str = field(default="shared", metadata={"choices": HEADS})
    """shared (the paper's): one output group per action group, the objects' values shared by
    every schema; per-schema (hybrid's): the action group, then one group per (schema, parameter
    position), so that an object's value is learned for each schema on its own."""
    observation: str = field(default="atoms", metadata={"choices": OBSERVATIONS})
    """atoms: one bit per reachable atom (the environment's observation); tensor: the paper's
    predicate x object x object tensor, flattened, unreachable bits included."""
    groups: str = field(default="grounded", metadata={"choices": GROUP_VALUES})
    """grounded: the action group lists the schemas, and each object group the objects, that some
    ground operator uses (as the paper's hand-made kitchen groups do); typed: every schema, and
    every object of the types each position takes (constants included)."""
    mask: str = field(default="none", metadata={"choices": MASKS})
    """none (the paper's), grounded or applicable: what the greedy and random choices may pick."""
    epsilon: float = 0.1
    """Exploration rate of the epsilon-greedy choice (after the decay below, if any)."""
    epsilon_start: float | None = None
    """If set, epsilon falls linearly from this value to ``epsilon`` over the first
    ``epsilon_decay`` iterations (as in Mnih et al. 2015); None: constant (the paper's)."""
    epsilon_decay: int = 10_000
    """Iterations of the linear epsilon decay."""
    gamma: float = 0.9
    """Discount factor."""
    learning_rate: float = 1e-3
    """Adam's step size."""
    batch_size: int = 32
    """Transitions per update (one update per environment step)."""
    memory_size: int = 100_000
    """Replay capacity."""
    learning_starts: int = 32
    """Updates begin once the memory holds this many transitions."""
    target_update: int = 5_000
    """Iterations between copies into the target network (source=target)."""
    alpha: float = 0.7
    """PER's prioritization exponent."""
    beta_start: float = 0.5
    """PER's importance-sampling exponent at the start; it grows linearly to ``beta_end``."""
    beta_end: float = 1.0
    """... reached at the last iteration (``iterations``)."""
    resort_every: int = 1_000
    """PER: the heap is sorted exactly every this many additions."""
    max_episode_steps: int = 500
    """Episode length cap; reaching it is truncation, so the last step still bootstraps."""
    test_every: int = 5
    """A greedy test episode after every this many training episodes."""
    iterations: int = 150_000
    """The run's cap of training iterations (environment steps)."""
    stop: str = field(default="first-optimal", metadata={"choices": STOP_RULES})
    """first-optimal: stop at the first test episode whose plan is optimal; first-success: at the
    first that reaches the goal at all (what an interactive caller wants); optimal-policy: at the
    first optimal test episode after which the policy check finds the greedy policy optimal from
    at least ``policy_target`` of the reachable states (checked at optimal test episodes only);
    none: run to the cap."""
    policy_target: float = 0.95
    """The optimal share the optimal-policy stop rule waits for."""
    check_sample: int = 1_000
    """The policy check's start states on a task with more than 20,000 reachable states (a seeded
    sample at the ends of random walks, each with an optimal search): for the optimal-policy stop
    rule, ``starts = reachable`` and the check at the end of ``hybrid train``."""
    starts: str = field(default="initial", metadata={"choices": STARTS})
    """Where training episodes start: the initial state (the paper's); ``random``: a random state
    reached by a random walk of up to ``start_walk`` applicable steps from it; ``reachable``: a
    state drawn uniformly from the policy check's start states (every reachable state from which
    the goal can be reached, or a seeded sample of them on large tasks). Test episodes always start
    at the initial state."""
    start_walk: int = 30
    """The longest random walk of random starts."""
    demonstrations: int = 0
    """Optimal plans from the planner put into the replay memory before training (hybrid's
    option; hybrid.learn.demos): the initial state's plan, then plans from seeded start states."""
    demo_batch: int = 0
    """Demonstration transitions added to every update's batch, drawn uniformly from the
    demonstrations, which are also kept apart for the whole run (DQfD's kept demonstrations;
    hybrid.learn.demos). Needs ``demonstrations``."""
    margin: float = 0.0
    """Weight of DQfD's large-margin loss on those demonstration transitions (each used group's
    largest Q over its other values plus hybrid.learn.targets.DEMO_MARGIN must not pass the demonstrated value's);
    0: off. Needs ``demo_batch``."""
    seed: int = 0
    """Seeds the network initialisation (torch.Generator) and exploration and sampling
    (numpy Generator)."""
    threads: int = 1
    """torch threads (one is fastest for these small networks)."""
    checkpoint_every: int = 10_000
    """A checkpoint at the first episode end after every this many iterations (and at the end)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            choices = f.metadata.get("choices")
            value = getattr(self, f.name)
            if choices and value not in choices:
                raise UsageError(f"unknown {f.name} {value!r}", hint=f"choose one of {', '.join(choices)}")
        positive = (
            "width",
            "batch_size",
            "memory_size",
            "target_update",
            "max_episode_steps",
            "test_every",
            "iterations",
            "threads",
            "checkpoint_every",
            "resort_every",
            "epsilon_decay",
            "check_sample",
        )
        for name in positive:
            if getattr(self, name) < 1:
                raise UsageError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not 0.0 <= self.epsilon <= 1.0:
            raise UsageError(f"epsilon must lie in [0, 1], got {self.epsilon}")
        if self.demonstrations < 0:
            raise UsageError(f"demonstrations must be at least 0, got {self.demonstrations}")
        if self.demo_batch < 0:
            raise UsageError(f"demo_batch must be at least 0, got {self.demo_batch}")
        if self.demo_batch and not self.demonstrations:
            raise UsageError("demo_batch draws from the demonstrations", hint="set demonstrations too")
        if not self.margin >= 0:  # NaN too
            raise UsageError(f"margin must be at least 0, got {self.margin}")
        if self.margin and not self.demo_batch:
            raise UsageError("the margin loss acts on the demonstration batch", hint="set demo_batch too")
        if self.epsilon_start is not None and not 0.0 <= self.epsilon_start <= 1.0:
            raise UsageError(f"epsilon_start must lie in [0, 1], got {self.epsilon_start}")
        if not 0.0 <= self.policy_target <= 1.0:
            raise UsageError(f"policy_target must lie in [0, 1], got {self.policy_target}")
        if self.start_walk < 0:
            raise UsageError(f"start_walk must be at least 0, got {self.start_walk}")
        if not 0.0 <= self.gamma <= 1.0:
            raise UsageError(f"gamma must lie in [0, 1], got {self.gamma}")
        if self.learning_rate <= 0:
            raise UsageError(f"learning_rate must be positive, got {self.learning_rate}")

    @property
    def env_reward(self) -> str:
        return REWARDS[self.reward]

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> TrainConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise UsageError(f"unknown config field(s) {', '.join(unknown)}")
        return cls(**data)

    @classmethod
    def preset(cls, name: str = DEFAULT_PRESET, **overrides) -> TrainConfig:
        """A named preset (:data:`PRESETS`), then ``overrides``: ``TrainConfig.preset("paper")`` is
        ``TrainConfig()``."""
        if name not in PRESETS:
            raise UsageError(f"unknown preset {name!r}", hint=f"choose one of {', '.join(PRESETS)}")
        return cls(**{**PRESETS[name], **overrides})

    def label(self) -> str:
        """Short name such as ``IR+L+UER+DRL2+trainable``."""
        parts = [
            self.reward.upper(),
            "G" if self.estimate == "global" else "L",
            self.memory.upper(),
            self.net.upper(),
            self.source + ("+double" if self.double else ""),
        ]
        return "+".join(parts)
