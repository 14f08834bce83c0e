"""The learner's one engine: K factored-DQN agents trained as one computation, one run being K = 1.

:func:`hybrid.learn.dqn.train` is this engine with one agent (plus its run folder); the study's
executors give it 40 (``train_batched(task, configs)``, :class:`BatchedTrainer`). Each agent of a
batch gets exactly the numbers it gets alone (same :class:`TrainConfig` and seed); the K of them
share every matrix product. Each iteration of :meth:`BatchedTrainer.run`, top to bottom: every
agent's epsilon-greedy action, one step of the environments, the transitions into the replay
memories, one update of every agent on its own batch (the loss of :mod:`hybrid.learn.targets`), the
target syncs, and the episode ends (test episodes, stop rules: :mod:`hybrid.learn.episodes`). The
pieces:

* networks: each agent's :class:`~hybrid.learn.agent.Agent` is built from its own seeded
  ``torch.Generator``; flat networks' parameters are then stacked along a leading K axis and every
  layer is one ``torch.baddbmm`` over the K agents. An update runs the live networks once over
  the batch's s and s' rows together (each row's products do not depend on the others), without
  autograd: the loss's gradient in Q is written out (:func:`~hybrid.learn.targets.loss_gradient`;
  on CPU one compiled pass gives the TD errors, their priorities and that gradient, another the
  next-state values), and :func:`stacked_backward` writes out the layers' backward pass (the
  products autograd's would compute, so its floats, without its graph); autograd's own pass stays
  for DQfD's margin loss and for networks trained as one module. :func:`adam_step` then calls torch's fused Adam
  kernel once over all the stacks (``torch.optim.Adam(fused=True)``'s arithmetic without its
  per-tensor bookkeeping): Adam is elementwise, and the trainer keeps each agent's step count,
  stepping neighbouring rows with equal counts as one tensor, so each agent's slice gets exactly
  its own run's update. Each slice has the single agent's
  weight layout (:class:`~hybrid.learn.nets.Dense`), so on CPU the batched products give bit for
  bit the numbers of one agent (tests/test_batched.py). A network that is not stackable is
  trained as one module with autograd and ``torch.optim.Adam``, one agent a batch
  (:func:`batch_key`);
* acting: one batched forward for the K current states; the unmasked greedy choice over shared
  heads (the paper's) is one compiled pass over those agents, and so are the unmasked random
  actions, each agent's groups drawn from its own numpy Generator as its :class:`ActionChooser`
  draws them (:meth:`~hybrid.learn.generators.Generators.random_actions`); masked choices and
  per-schema heads' greedy choices use each agent's chooser;
* environments: one :class:`~hybrid.vector.HybridVectorEnv` per environment setting (reward kind),
  autoreset disabled (the heuristic reward, which it does not compute: :class:`EnvironmentCopies`);
  an agent's copy is reset when its episode ends, with its exploring start when it has one;
* replay: the agents' ring memories side by side (:class:`~hybrid.learn.memory.StackedReplay`:
  states packed into words, so K large memories fit), every agent's transition written in one
  compiled pass and the drawn states unpacked straight into the update's float input in another;
  uniform draws use each agent's generator;
  rank-based PER's heaps are rows of :class:`~hybrid.learn.memory.RankHeaps`, every heap operation
  (the draw's search and weights too) one compiled call over all of them; demonstrations (and DQfD's kept batch and margin) go in
  before the first step;
* denormals: flushed to zero during the run unless ``flush_denormal=False`` (see :func:`train_batched`);
* test episodes, stop rules and logs: an agent's stacked weights are copied into its ``Agent`` and
  :func:`~hybrid.learn.episodes.greedy_episode` runs; the agent keeps that network for its result
  (plan, checkpoint and policy check: one network). An agent that meets its stop rule or its
  iteration cap leaves the batch: with ``slots``, a run waiting with the same replay kind and
  environment setting takes its row (:func:`next_waiting`), starting afresh there (its network,
  zero moments and step count, an empty memory, its own iteration count); else the stacks,
  moments and memories shrink to the others.

What is shared in one batch must be equal across its agents (the network's shape, the step's
hyperparameters: see :data:`SHARED_FIELDS`); :func:`train_batched` splits a list of configurations
into such batches and runs them one after another. Records go to each agent's ``Logger`` (a run
folder, a :class:`~hybrid.learn.runs.MemoryLog`); a :class:`BatchedTrainer` pickles whole between
iterations, which is how a run folder and the study checkpoint a batch in flight
(:meth:`BatchedTrainer.set_checkpoint`); a :class:`StopRequest` asks it to save and stop.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from hybrid.errors import UsageError
from hybrid.learn.agent import Agent
from hybrid.learn.check import needs_start_states, start_states, stop_rule_checker
from hybrid.learn.config import TrainConfig
from hybrid.learn.episodes import EpisodeBook, TrainingStarts, TrainResult
from hybrid.learn.generators import Generators
from hybrid.learn.memory import Batch, StackedReplay
from hybrid.learn.nets import Workspace, denormals_flushed, stackable, stacked_forward
from hybrid.learn.network_io import ObservationEncoder
from hybrid.learn.policy import compiled_greedy_unmasked_rows, greedy_unmasked
from hybrid.learn.reference import References, environment_for
from hybrid.learn.runs import Logger, NullRun
from hybrid.learn.schedules import beta, epsilon
from hybrid.learn.targets import (
    COMPILED_LOSS_GROUPS,
    GroupIndex,
    agents_next_state_values,
    compiled_loss_rows,
    compiled_next_state_values,
    loss_and_priorities,
    loss_gradient,
    margin_loss,
    mean_absolute_errors,
    td_errors,
)
from hybrid.model.encode import pack_states, packed_to_vectors, words_for
from hybrid.model.task import Task
from hybrid.vector import HybridVectorEnv

# fields that must be equal within one batch: the network's shape, what one batched step shares
SHARED_FIELDS = (
    "net",
    "width",
    "observation",
    "groups",
    "learning_rate",
    "batch_size",
    "memory_size",
    "learning_starts",
    "gamma",
    "max_episode_steps",
    "threads",
    "heads",
)
# fields a copy of the vector environment depends on (one HybridVectorEnv per distinct value)
ENV_FIELDS = ("reward",)


def _env_key(config: TrainConfig) -> tuple:
    return tuple(getattr(config, name) for name in ENV_FIELDS)


class StoppedAfterCheckpoint(SystemExit):
    """Raised out of :meth:`BatchedTrainer.run` once it has saved its checkpoint after its
    :class:`StopRequest` was made. A SystemExit, so that a process pool's worker exits with it
    (quietly, with the code) rather than report it as its task's error."""


# the exit code of StoppedAfterCheckpoint: 128 + SIGTERM, the signal that asks for it in a study's workers
STOPPED_AFTER_CHECKPOINT = 143


class StopRequest:
    """A request that the trainers watching it save their checkpoint at the end of their current
    iteration and stop (:class:`StoppedAfterCheckpoint`). A trainer watches its request while it
    loops with a checkpoint set. :meth:`request` only sets a flag, so a signal handler may call it
    (a study worker's SIGTERM handler holds the request it gave its trainers)."""

    def __init__(self) -> None:
        self.requested = False
        self.watching = 0  # trainers looping with a checkpoint set

    def request(self) -> bool:
        """Ask the watching trainers to stop; False when none watches (nothing would be saved,
        nothing is asked, and the caller may stop at once)."""
        self.requested = self.watching > 0
        return self.requested

    def answered(self) -> None:
        self.requested = False


def batch_key(config: TrainConfig) -> tuple:
    """Configurations with the same key can share one batch. A run with demonstrations is a batch
    of its own: its memory starts with its own number of demonstrated transitions."""
    alone = None
    if config.demonstrations:
        alone = (config.seed, config.demonstrations, config.demo_batch, config.margin)
    elif not stackable(config.net):  # one network trained as it is
        alone = (config.seed,)
    return (*(getattr(config, name) for name in SHARED_FIELDS), alone)


def train_batched(
    task: Task,
    configs: Sequence[TrainConfig],
    *,
    device: str = "cpu",
    progress: bool = False,
    loggers: Sequence[Logger] | None = None,
    max_batch: int | None = None,
    flush_denormal: bool = True,
    finished: Callable[[int, TrainResult], None] | None = None,
    on_progress: Callable[[int], None] | None = None,
    progress_every: float = 30.0,
    references: References | None = None,
) -> list[TrainResult]:
    """Train one agent per configuration; ``results[i]`` is what ``train(task, configs[i])`` gives
    (``seconds`` and ``training_seconds`` are the batch's). Compatible configurations (same
    :func:`batch_key`) are trained together, at most ``max_batch`` at a time: the others wait and
    take the rows of runs that leave (:class:`BatchedTrainer`'s ``slots``).

    ``flush_denormal``: during the run, float32 values below 1.2e-38 count as zero (torch's
    ``set_flush_denormal``, restored afterwards). They arise in Adam's moments of parameters whose
    gradient is zero (the weights of atoms that never hold), and x86 computes on them slowly: the
    updates get about 1.5x faster. A difference of that size changes no weight, so the runs stay
    bit-identical to train()'s in the tests; ``False`` keeps train()'s arithmetic exactly.

    ``finished(i, result)`` is called as each agent leaves its batch (its stop rule, or the cap; not
    on an interrupt), so a caller can keep its result before the whole batch is done; ``result.seconds`` and
    ``training_seconds`` are then the batch's so far.

    ``on_progress(n)`` gets the agent-iterations done since its last call (summed over the agents
    training), at most once in ``progress_every`` seconds and always just before an agent leaves,
    so that the calls add up to the iterations of the agents that have left and those still
    training (a study's progress during batches that last hours).

    ``references``: the task's reference plans when the caller has them already."""
    configs = list(configs)
    if not configs:
        return []
    if loggers is not None and len(loggers) != len(configs):
        raise UsageError(f"train_batched got {len(loggers)} loggers for {len(configs)} configurations")
    check_batchable(configs, device)
    groups: dict[tuple, list[int]] = {}
    for i, config in enumerate(configs):
        groups.setdefault(batch_key(config), []).append(i)
    references = references if references is not None else References(task)
    results: list[TrainResult | None] = [None] * len(configs)
    for members in groups.values():
        batch = BatchedTrainer(
            task,
            [configs[i] for i in members],
            device=device,
            loggers=[loggers[i] for i in members] if loggers is not None else None,
            references=references,
            finished=None
            if finished is None
            else (lambda j, result, members=members: finished(members[j], result)),
            on_progress=on_progress,
            progress_every=progress_every,
            slots=max_batch,
        )
        batch.run(progress, flush_denormal=flush_denormal)
        for a in batch.agents_at_start:  # every run that joined (all but on an interrupt)
            if a.result is not None:
                results[members[a.number]] = a.result
    return [r for r in results if r is not None]


def next_waiting(configs: Sequence[TrainConfig], waiting: Sequence[int], leaving: TrainConfig) -> int | None:
    """Which of the ``waiting`` configurations (numbers into ``configs``, in their order) takes the
    row of a run with configuration ``leaving``: the first with the same replay kind and
    environment setting (the row's memory and environment copy), one with the same target source
    first; None when none fits."""
    fits = [
        k
        for k in waiting
        if (configs[k].memory == "per") == (leaving.memory == "per")
        and _env_key(configs[k]) == _env_key(leaving)
    ]
    same_source = [k for k in fits if configs[k].source == leaving.source]
    return (same_source or fits or [None])[0]


def check_batchable(configs: Sequence[TrainConfig], device: str = "cpu") -> None:
    """Raise UsageError unless the engine can train on ``device``."""
    if device != "cpu" and not device.startswith("cuda"):
        raise UsageError(f"unknown device {device!r}", hint="use cpu or cuda (cuda:N)")
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise UsageError(f"device {device!r} asked for, but torch sees no CUDA GPU", hint="use --device cpu")


@dataclass
class _AgentState:
    """One agent's place in its run (what train keeps in local variables)."""

    config: TrainConfig
    agent: Agent
    rng: np.random.Generator
    starts: TrainingStarts  # where its training episodes start
    env_index: int  # which vector environment
    copy: int  # which copy of it
    book: EpisodeBook  # its episodes, tests, stop rules and result (its episode's steps and
    # reward so far are the trainer's arrays, a row an agent: BatchedTrainer.episode_steps, episode_rewards)
    result: TrainResult | None = None
    number: int = 0  # its place in the trainer's configurations
    joined_at: int = 0  # the batch's iteration when it joined (0: it started with the batch)


def environment_copies(task: Task, config: TrainConfig, copies: int) -> HybridVectorEnv | EnvironmentCopies:
    """``copies`` training environments of ``config``'s setting as one vector environment (autoreset
    off); :class:`EnvironmentCopies` for the heuristic reward, which the vector one does not compute."""
    if config.env_reward == "heuristic":
        return EnvironmentCopies(task, config, copies)
    return HybridVectorEnv(
        task,
        copies,
        reward=config.env_reward,
        max_steps=config.max_episode_steps,
        groups=config.groups,
        gamma=config.gamma,
        autoreset_mode="Disabled",
        info=False,
    )


class EnvironmentCopies:
    """``copies`` :class:`~hybrid.env.HybridEnv` stepped one after another behind what the engine
    reads of a :class:`~hybrid.vector.HybridVectorEnv`: packed states (``_states``), operator masks
    (``_applicable``), ``reset`` with a reset mask and start states, ``step_rewards``, ``keep``."""

    def __init__(self, task: Task, config: TrainConfig, copies: int):
        self.copies = [environment_for(task, config) for _ in range(copies)]
        self.n_atoms = len(task.atoms)
        self.n_words = words_for(task)
        self.num_envs = copies
        self._states = np.zeros((copies, self.n_words), dtype=np.uint64)
        self._applicable = np.zeros((copies, len(task.operators)), dtype=bool)

    def _read(self, i: int) -> None:
        env = self.copies[i]
        self._states[i] = pack_states([env.state], self.n_words)[0]
        self._applicable[i] = env.operator_mask()

    def reset(self, *, seed=None, options: dict | None = None) -> None:
        options = options or {}
        mask = options.get("reset_mask", np.ones(self.num_envs, dtype=bool))
        starts = options.get("state") or [None] * self.num_envs
        for i in np.flatnonzero(mask):
            start = starts[i]
            self.copies[i].reset(options=None if start is None else {"state": start})
            self._read(i)

    def step_rewards(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        for i, env in enumerate(self.copies):
            _, rewards[i], terminated[i], truncated[i], _ = env.step(actions[i])
            self._read(i)
        return rewards, terminated, truncated

    def keep(self, copies: Sequence[int]) -> None:
        self.copies = [self.copies[i] for i in copies]
        self.num_envs = len(self.copies)
        self._states, self._applicable = self._states[list(copies)], self._applicable[list(copies)]


def stacked_backward(
    params: list[torch.Tensor],
    inputs: list[torch.Tensor],
    gradient: torch.Tensor,
    workspace: Workspace | None = None,
) -> list[torch.Tensor]:
    """The gradients of the K stacked networks' weights and biases (``params``' order) from the
    gradient of their output, written out: the products and reductions autograd's backward of
    ``baddbmm`` and ``relu`` computes (so the same floats), without its graph. Per layer, from the
    last: the weights' gradient ``input^T @ g`` (K products over the batch's rows), the bias's the
    sum of g over the rows, and (but for the first layer) the input's ``g @ W^T``, zero where the
    ReLU's output is 0. ``workspace``: every gradient and product written into its tensors there
    (the gradients valid until the next call with it), not into new ones."""

    def into(name: str, i: int, shape: tuple[int, ...]) -> torch.Tensor | None:
        return None if workspace is None else workspace.get((name, i), shape, gradient)

    gradients: list[torch.Tensor] = [gradient] * len(params)
    for i in range(len(inputs) - 1, -1, -1):
        weight = params[2 * i]
        gradients[2 * i] = torch.bmm(
            inputs[i].transpose(1, 2), gradient, out=into("weight", i, tuple(weight.shape))
        )
        gradients[2 * i + 1] = torch.sum(
            gradient, dim=1, out=into("bias", i, (gradient.shape[0], gradient.shape[2]))
        )
        if i:
            shape = (*gradient.shape[:2], weight.shape[1])
            product = torch.bmm(gradient, weight.transpose(1, 2), out=into("product", i, shape))
            out = into("input", i, shape)
            if out is None:
                gradient = torch.ops.aten.threshold_backward(product, inputs[i], 0)
            else:
                gradient = torch.ops.aten.threshold_backward.grad_input(product, inputs[i], 0, grad_input=out)
    return gradients


class _Stacked:
    """One parameter of the K networks with a leading K axis (``whole``, what the forward pass
    reads) and its Adam moments. Adam's step counts are the trainer's (one per agent, since a run
    may join the batch later than the others): :func:`adam_step` steps each block of agents with
    equal counts as one tensor. Fused Adam computes a tensor's last elements (beyond its largest
    multiple of the SIMD width) by another code path, whose floats differ in the last bit; a
    parameter whose size is no multiple of ``ALIGN`` is therefore stepped row by row (each row
    then ends where the single agent's tensor does), one whose size is in blocks of rows."""

    ALIGN = 64

    def __init__(self, stacked: torch.Tensor):
        self.split = stacked[0].numel() % self.ALIGN != 0
        self.whole = stacked.clone()
        self.exp_avg = torch.zeros_like(self.whole)
        self.exp_avg_sq = torch.zeros_like(self.whole)

    def value(self) -> torch.Tensor:
        return self.whole

    def agent(self, k: int) -> torch.Tensor:
        return self.whole[k]

    def adam_tensors(
        self, gradient: torch.Tensor, blocks: Sequence[tuple[int, int]], steps: Sequence[torch.Tensor]
    ) -> tuple[list[torch.Tensor], ...]:
        """What the fused Adam kernel steps for this parameter: the values, gradients, first and
        second moments and step counts of the agents' ``blocks`` (rows a..b-1 with the step count
        ``steps[i]``), a tensor (a view) per block or (``split``) per row. The views are kept
        for the next call with the same blocks, steps and gradient tensor (the trainer's, until
        agents join or leave; a workspace's gradient is the same tensor every update)."""
        tensors = (self.whole, gradient, self.exp_avg, self.exp_avg_sq)
        kept = getattr(self, "_adam_views", None)
        if (
            kept is not None
            and kept[0] is blocks
            and kept[1] is steps
            and all(mine is theirs for mine, theirs in zip(kept[2], tensors, strict=True))
        ):
            return kept[3]
        columns: tuple[list[torch.Tensor], ...] = ([], [], [], [], [])
        for (a, b), step in zip(blocks, steps, strict=True):
            for column, tensor in zip(columns, tensors, strict=False):
                column.extend(tensor[a:b].unbind(0) if self.split else (tensor[a:b],))
            columns[4].extend([step] * (b - a if self.split else 1))
        self._adam_views = (blocks, steps, tensors, columns)
        return columns

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_adam_views", None)  # views, made again on the first step
        return state

    def keep(self, index: torch.Tensor) -> None:
        """Keep the agents at ``index`` (values and moments)."""
        self.whole, self.exp_avg, self.exp_avg_sq = (
            t[index].clone() for t in (self.whole, self.exp_avg, self.exp_avg_sq)
        )

    def start(self, k: int, value: torch.Tensor) -> None:
        """Row k becomes a new agent's parameter (``value``) with zero moments."""
        self.whole[k] = value
        self.exp_avg[k] = 0.0
        self.exp_avg_sq[k] = 0.0


def fused_adam(
    values: list[torch.Tensor],
    gradients: list[torch.Tensor],
    exp_avgs: list[torch.Tensor],
    exp_avg_sqs: list[torch.Tensor],
    steps: list[torch.Tensor],
    learning_rate: float,
) -> None:
    """One call of torch's fused Adam kernel over these tensors (each list in the same order):
    what ``torch.optim.Adam(fused=True)`` with its defaults computes, without the optimizer's
    per-tensor bookkeeping. ``steps``: each tensor's step count (a 0-dim tensor), already counting
    this step."""
    with torch.no_grad():
        torch._fused_adam_(
            values,
            gradients,
            exp_avgs,
            exp_avg_sqs,
            [],
            steps,
            amsgrad=False,
            lr=learning_rate,
            beta1=0.9,
            beta2=0.999,
            weight_decay=0.0,
            eps=1e-8,
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )


def adam_step(
    stacks: Sequence[_Stacked],
    gradients: Sequence[torch.Tensor],
    learning_rate: float,
    blocks: Sequence[tuple[int, int]],
    steps: Sequence[torch.Tensor],
) -> None:
    """One Adam step of the stacks' agent ``blocks``, with their gradients: :func:`fused_adam`
    called once for all the tensors. ``steps``: each block's step count (a 0-dim tensor), already
    counting this step."""
    columns: tuple[list[torch.Tensor], ...] = ([], [], [], [], [])
    for stack, gradient in zip(stacks, gradients, strict=True):
        for column, tensors in zip(columns, stack.adam_tensors(gradient, blocks, steps), strict=True):
            column.extend(tensors)
    fused_adam(*columns, learning_rate)


# what a pickled BatchedTrainer says it is; one of another format is refused on loading
CHECKPOINT_FORMAT = 6


class BatchedTrainer:
    """One batch of compatible agents (see the module docstring); :meth:`run` trains them."""

    def __init__(
        self,
        task: Task,
        configs: Sequence[TrainConfig],
        *,
        device: str = "cpu",
        loggers: Sequence[Logger] | None = None,
        references: References | None = None,
        finished: Callable[[int, TrainResult], None] | None = None,
        on_progress: Callable[[int], None] | None = None,
        progress_every: float = 30.0,
        stop: StopRequest | None = None,
        capacity: int | None = None,
        slots: int | None = None,
    ):
        """``stop``: the request the trainer watches while it loops with a checkpoint set (by
        default one of its own). ``capacity``: the replay memories' slots (default the least that
        holds the run: memory_size, or fewer for a shorter run; the same slots either way).
        ``slots``: how many agents train at once (default all); the runs past the first ``slots``
        wait, in the configurations' order, and each takes the row of a run that leaves (its stop
        rule or its cap), so that the batch stays full (:meth:`_refill`)."""
        self.started = time.perf_counter()
        self.stop = stop if stop is not None else StopRequest()
        self.finished = finished
        self.on_progress = on_progress
        self.progress_every = progress_every
        self.checkpoint: Callable[[BatchedTrainer], None] | None = None  # see set_checkpoint
        self.checkpoint_every: float | None = 600.0
        self.checkpoint_iterations: int | None = None
        self.checkpoint_on_interrupt = False
        self.next_checkpoint: int | None = None
        self.interrupted = False  # saved after Ctrl-C (a resumed trainer starts new episodes)
        self.iteration = 0  # iterations done (the loop's counter, kept here so a checkpoint holds it)
        self.agents_at_start: list[_AgentState] = []
        self.resumed = False
        self._unreported = 0  # agent-iterations not yet given to on_progress
        self._reported_at = self.started
        keys = {batch_key(c) for c in configs}
        if len(keys) != 1:
            differing = [name for name in SHARED_FIELDS if len({getattr(c, name) for c in configs}) > 1]
            differing = differing or [
                "seed (a run with demonstrations, or with a network the engine does not stack, is a "
                "batch of its own)"
            ]
            raise UsageError(
                f"configurations differ in {', '.join(differing)}, which one batch shares",
                hint="use train_batched, which splits them into batches",
            )
        first = configs[0]
        torch.set_num_threads(first.threads)
        self.task = task
        self.device = torch.device(device)
        references = references if references is not None else References(task)
        self.references = references
        self.shared = first
        self.capacity = capacity

        self.configs = list(configs)
        self.loggers = list(loggers) if loggers is not None else [NullRun() for _ in configs]
        self.slots = len(configs) if slots is None else max(1, slots)
        # the runs that start now: the first ``slots``; the others wait for a slot (_refill)
        starting = list(range(min(self.slots, len(configs))))
        self.waiting = list(range(len(starting), len(configs)))
        self._pools: dict = {}  # (seed, sample) -> StartStates, found once per seed
        self._start(starting)
        prototype = self.agents[0].agent
        if not prototype.network.stackable and len(self.agents) > 1:
            raise UsageError(
                f"the engine stacks no {first.net} networks: each such run is a batch of its own",
                hint="use train_batched, which splits them into batches",
            )

    def _start(self, numbers: list[int]) -> None:
        """The batch's agents become those of configurations ``numbers`` (a new batch, or the next
        runs waiting once every row has left): their environments, stacks and memories."""
        configs = self.configs
        # the agents with a target network first: the values of s' are then one product over the
        # stacks' first rows (targets) and one over the rest (live), not both over all of them
        order = sorted(numbers, key=lambda k: configs[k].source != "target")
        # the vector environments, one per reward kind; each agent owns one copy
        env_keys: dict[tuple, list[int]] = {}
        for k in order:
            env_keys.setdefault(_env_key(configs[k]), []).append(k)
        self.envs: list[HybridVectorEnv | EnvironmentCopies] = []
        self.agents: list[_AgentState] = []
        placement: dict[int, tuple[int, int]] = {}
        for index, members in enumerate(env_keys.values()):
            self.envs.append(environment_copies(self.task, configs[members[0]], len(members)))
            for copy, k in enumerate(members):
                placement[k] = (index, copy)
        for k in order:
            self.agents.append(self._new_agent(k, *placement[k], joined_at=self.iteration))
        prototype = self.agents[0].agent
        self.encoder = prototype.encoder
        # the input is the state's atoms as they are: states are unpacked straight into floats
        self._atoms_input = type(self.encoder) is ObservationEncoder and self.encoder.kind == "atoms"
        self.index = GroupIndex(
            prototype.index.offsets.to(self.device),
            prototype.index.padded.to(self.device),
            prototype.index.total,
        )
        self._padded = prototype.index.padded.numpy()
        self.chooser = prototype.chooser
        self.slices = prototype.network.group_slices
        self.n_groups = len(self.chooser.sizes)
        self.heads = prototype.heads
        self.schema_groups = prototype.heads.schema_groups.to(self.device)
        self._build_stacks()
        self.kept: list | None = None  # each agent's demonstrations kept apart for demo_batch
        demonstrated = self._demonstrations(self.task)
        self._build_memory(len(demonstrated[0]) if demonstrated else 0)
        for rows in zip(*demonstrated, strict=True):  # into the memory before the first step
            self.memory.add(*(np.stack(column) for column in zip(*rows, strict=True)))

    def _begin_episodes(self) -> None:
        """Every agent's first training episode (the environments reset with the agents' seeds)."""
        for env in self.envs:
            env.reset(seed=[a.config.seed for a in self.agents if self.envs[a.env_index] is env])
        self._reset_copies(list(range(len(self.agents))))

    # -- runs joining ---------------------------------------------------------------------------
    def _refill(self, leaving: list[int]) -> None:
        """The rows of the agents ``leaving`` (their results given): each is taken by a run waiting
        with the same replay kind and environment setting (:meth:`_join`), the same target source
        first (so that the target-network agents keep leading the batch); a row that none fits
        is dropped. Once no row is left, the next ``slots`` waiting runs start as a new batch."""
        vacated = []
        for i in leaving:
            k = self._next_waiting(self.agents[i].config)
            if k is None:
                vacated.append(i)
            else:
                self._join(i, k)
        if vacated:
            self._keep([i for i in range(len(self.agents)) if i not in vacated])
        if not self.agents and self.waiting:
            self._start_waiting()
        elif self.agents:
            self._gather()

    def _start_waiting(self) -> None:
        """The next ``slots`` waiting runs start as a new batch (every row has left)."""
        starting, self.waiting = self.waiting[: self.slots], self.waiting[self.slots :]
        self._start(starting)
        self.agents_at_start.extend(self.agents)
        self._begin_episodes()

    def _next_waiting(self, leaving: TrainConfig) -> int | None:
        """The waiting run that takes the row of a run with configuration ``leaving`` (None: none fits)."""
        k = next_waiting(self.configs, self.waiting, leaving)
        if k is not None:
            self.waiting.remove(k)
        return k

    def _join(self, i: int, k: int) -> None:
        """Configuration k's run takes row i, as a fresh run: its own network (built from its
        seed), zero Adam moments and step count, an empty memory, its first episode in the row's
        environment copy, its iterations counted from now."""
        old = self.agents[i]
        a = self._new_agent(k, old.env_index, old.copy, joined_at=self.iteration)
        self.agents[i] = a
        self.agents_at_start.append(a)
        layers = a.agent.network.layers()
        with torch.no_grad():
            for j, layer in enumerate(layers):
                for stack, value in (
                    (self.params[2 * j], layer.weight),
                    (self.params[2 * j + 1], layer.bias),
                ):
                    stack.start(i, value.detach().to(self.device))
            if self.targets is None and a.config.source == "target":  # the batch's first
                self.uses_target = True
                self.targets = [stack.value().clone() for stack in self.params]
            if self.targets is not None:
                for target, stack in zip(self.targets, self.params, strict=True):
                    target[i] = stack.agent(i)
        self.adam_steps[i] = 0.0
        self.step_counts[i] = 0
        self._blocks = None
        config = a.config
        self.memory.clear(i, (config.alpha, config.resort_every) if config.memory == "per" else None)
        self._refresh_flags()
        self._reset_copies([i])

    def _new_agent(self, k: int, env_index: int, copy: int, joined_at: int = 0) -> _AgentState:
        """Configuration k's agent as train builds it (its torch.Generator, its numpy Generator,
        its starts), in copy ``copy`` of vector environment ``env_index``."""
        config, task = self.configs[k], self.task
        generator = torch.Generator().manual_seed(config.seed)
        rng = np.random.default_rng(config.seed)
        pool = (config.seed, config.check_sample)
        if needs_start_states(config) and pool not in self._pools:
            self._pools[pool] = start_states(
                task, sample=config.check_sample, seed=config.seed
            )  # as train does
        found = self._pools.get(pool)
        starts = TrainingStarts(task, config, rng, found.states if found is not None else None)
        test_env = environment_for(task, config)
        agent = Agent(task, test_env.groups, config, generator)
        checker = stop_rule_checker(task, config, found=found)
        book = EpisodeBook(config, self.references, self.loggers[k], test_env, checker)
        return _AgentState(config, agent, rng, starts, env_index, copy, book, number=k, joined_at=joined_at)

    def own_iteration(self, a: _AgentState) -> int:
        """The iterations agent ``a`` has trained (the batch's, less those before it joined)."""
        return self.iteration - a.joined_at

    # -- parameters --------------------------------------------------------------------------
    def _build_stacks(self) -> None:
        """Stack the agents' weights as (K, in, out), each slice in its Dense layer's layout (the
        same layout is what makes the products the single agent's, bit for bit), and their biases
        (K, out); and their targets'."""
        networks = [a.agent.network for a in self.agents]
        self.params: list[_Stacked] = []
        self.uses_target = any(a.config.source == "target" for a in self.agents)
        self.modules: tuple[torch.nn.Module, torch.nn.Module | None] | None = None
        if not networks[0].stackable:  # one agent (batch_key): its network trained as it is
            import copy

            live = copy.deepcopy(networks[0]).to(self.device)
            target = copy.deepcopy(live).requires_grad_(False) if self.uses_target else None
            self.modules = (live, target)
            self.optimizer = torch.optim.Adam(live.parameters(), lr=self.shared.learning_rate, fused=True)
            self.targets = None
            self._refresh_flags()
            return
        for i in range(len(networks[0].layers())):
            layers = [n.layers()[i] for n in networks]
            weights = torch.stack([m.weight.detach() for m in layers]).contiguous()
            self.params.append(_Stacked(weights.to(self.device)))
            self.params.append(_Stacked(torch.stack([m.bias.detach() for m in layers]).to(self.device)))
        self.optimizer = None  # the stacks' Adam is adam_step
        self.targets = [p.value().clone() for p in self.params] if self.uses_target else None
        # each agent's Adam step count (as torch.optim.Adam(fused=True) keeps one per tensor);
        # adam_step steps the agents in blocks of equal counts (_adam_blocks)
        self.adam_steps = torch.zeros(len(networks), dtype=torch.float32, device=self.device)
        self.step_counts = np.zeros(len(networks), dtype=np.int64)  # the same, on the CPU
        self._blocks: tuple[list[tuple[int, int]], list[torch.Tensor]] | None = None
        self._refresh_flags()

    def _refresh_flags(self) -> None:
        """What the loop reads of the agents as arrays (their flags, schedules, places), made again
        whenever agents join or leave."""
        agents = self.agents
        device = self.device
        self._joined = np.array([a.joined_at for a in agents], dtype=np.int64)
        self._caps = np.array([a.config.iterations for a in agents], dtype=np.int64)
        self._beta_start = np.array([a.config.beta_start for a in agents], dtype=np.float64)
        self._beta_end = np.array([a.config.beta_end for a in agents], dtype=np.float64)
        self._epsilon = np.array([a.config.epsilon for a in agents], dtype=np.float64)
        self._epsilon_start = np.array(
            [np.nan if a.config.epsilon_start is None else a.config.epsilon_start for a in agents],
            dtype=np.float64,
        )
        self._epsilon_decay = np.array([a.config.epsilon_decay for a in agents], dtype=np.int64)
        self._epsilon_constant = bool(np.isnan(self._epsilon_start).all())  # epsilon() gives _epsilon
        self._target_every = np.array(
            [a.config.target_update if a.config.source == "target" else 0 for a in agents], dtype=np.int64
        )
        # each vector environment with the batch rows it steps and their copies
        self._placed = []
        for env_index, env in enumerate(self.envs):
            rows = np.array([i for i, a in enumerate(agents) if a.env_index == env_index], dtype=np.int64)
            if len(rows):
                self._placed.append((env, rows, np.array([agents[i].copy for i in rows], dtype=np.int64)))
        # one environment whose copies are the agents in order: stepped with the agents' actions as they are
        self._one_env = len(self._placed) == 1 and all(
            len(part) == len(agents) and (part == np.arange(len(agents))).all()
            for part in self._placed[0][1:]
        )
        self._group_numbers = np.arange(self.n_groups)[None, :]  # a factored action uses groups 0..arity
        self.generators = Generators([a.rng for a in agents])  # the agents' own, drawn together
        self.is_target = torch.tensor([a.config.source == "target" for a in agents], device=device)
        self.is_double = torch.tensor([a.config.double for a in agents], device=device)
        self.all_target = bool(self.is_target.all())
        # how many agents lead the batch with a target network, when they do (None: mixed order)
        flags = [a.config.source == "target" for a in agents]
        leading = flags.index(False) if False in flags else len(flags)
        self.target_prefix = leading if not any(flags[leading:]) else None
        self.any_double = bool(self.is_double.any())
        # what each update's loss reads of the agents and the output groups
        self._estimates = [a.config.estimate for a in agents]
        offsets = self.index.offsets.cpu().numpy()
        self._group_offsets = (
            offsets,
            np.diff(offsets, append=self.index.total),
            np.array([estimate == "global" for estimate in self._estimates]),
        )
        self._gamma = np.float32(self.shared.gamma)
        # the paper's unmasked choice over shared heads, vectorised for those agents at once (flat
        # networks only: it reads the output group by group; another network's chooser decides alone)
        self.unmasked = np.array(
            [
                a.config.mask == "none" and a.config.heads == "shared" and a.agent.network.stackable
                for a in agents
            ]
        )
        self._float = torch.empty(0)  # the dtype and device of what the update unpacks into
        # whose random choice is the unmasked one (any heads): drawn together (Generators.random_actions)
        self._unmasked_random = np.array([a.agent.chooser.mask == "none" for a in agents])

    def _live(self) -> list[torch.Tensor]:
        return [p.value() for p in self.params]

    def _forward(self, x: torch.Tensor, target: bool = False, rows: slice = slice(None)) -> torch.Tensor:
        """Q values of the agents ``rows`` for x (agents, states, inputs): (agents, states, outputs),
        from their live networks or (``target``) their target networks."""
        if self.modules is not None:  # one agent, its network not stacked
            return self.modules[1 if target else 0](x[0]).unsqueeze(0)
        params = self.targets if target else self._live()
        if rows != slice(None):
            params = [p[rows] for p in params]
        return stacked_forward(params, x)

    def _forward_for_gradient(self, x: torch.Tensor) -> tuple[torch.Tensor, list[torch.Tensor] | None]:
        """The live networks' Q values for x (agents, states, inputs), to be differentiated: for
        stacked networks a leaf computed without autograd and each layer's input kept for
        :func:`stacked_backward`; for one network trained as it is, its output with its graph
        (and None)."""
        if self.modules is not None:
            return self._forward(x), None
        with torch.no_grad():
            activations: list[torch.Tensor] = []
            q = stacked_forward(self._live(), x, activations, self._workspace())
        return q.detach().requires_grad_(), activations  # (not the workspace's own tensor)

    def _live_for_gradient(
        self, both: torch.Tensor, size: int
    ) -> tuple[torch.Tensor, list[torch.Tensor] | None, torch.Tensor]:
        """:meth:`_forward_for_gradient` for the first ``size`` rows of ``both`` (agents, 2 x size,
        inputs), and the live networks' Q values of the other rows, without gradient; for stacked
        networks one product over all the rows."""
        if self.modules is not None:
            q, _ = self._forward_for_gradient(both[:, :size])
            with torch.no_grad():
                return q, None, self._forward(both[:, size:])
        with torch.no_grad():
            activations: list[torch.Tensor] = []
            q_both = stacked_forward(self._live(), both, activations, self._workspace())
        kept = [a[:, :size] for a in activations]
        return q_both[:, :size].detach().requires_grad_(), kept, q_both[:, size:]

    def _workspace(self) -> Workspace:
        """Where the update's forward pass for the gradient and its backward pass write (one
        update's tensors at a time: they are read before the next update writes them again)."""
        if getattr(self, "workspace", None) is None:  # none in a trainer just unpickled
            self.workspace = Workspace()
        return self.workspace

    def _sync_target(self, k: int) -> None:
        """Agent k's target network becomes a copy of its live one."""
        with torch.no_grad():
            if self.modules is not None:
                self.modules[1].load_state_dict(self.modules[0].state_dict())
                return
            for target, live in zip(self.targets, self.params, strict=True):
                target[k] = live.agent(k)

    def agent(self, k: int) -> Agent:
        """Agent k with its current weights (copied from the stacks into its own network)."""
        self._copy_into_agent(k)
        return self.agents[k].agent

    def _copy_into_agent(self, k: int) -> None:
        """Agent k's stacked weights into its own network (for test episodes, checks, the result)."""
        if self.modules is not None:
            self.agents[k].agent.network.load_state_dict(self.modules[0].state_dict())
            return
        layers = self.agents[k].agent.network.layers()
        values = [p.value() for p in self.params]
        with torch.no_grad():
            for layer, weight, bias in zip(layers, values[::2], values[1::2], strict=True):
                layer.weight.copy_(weight[k].cpu())
                layer.bias.copy_(bias[k].cpu())

    def _keep(self, keep: list[int]) -> None:
        """Shrink the batch to the agents ``keep`` (indices into the current batch)."""
        if not keep:  # the last agents have left
            self.agents = []
            return
        index = torch.tensor(keep, dtype=torch.long, device=self.device)
        for p in self.params:
            p.keep(index)
        if self.targets is not None:
            self.targets = [t[index].clone() for t in self.targets]
        cpu_keep = np.array(keep, dtype=np.int64)
        if self.params:
            self.adam_steps = self.adam_steps[index].clone()
            self.step_counts = self.step_counts[cpu_keep]
            self._blocks = None
        self.memory.keep(keep)
        self.current = self.current[cpu_keep]
        self.masks = self.masks[cpu_keep]
        self.episode_steps, self.episode_rewards = (
            self.episode_steps[cpu_keep],
            self.episode_rewards[cpu_keep],
        )
        self.agents = [self.agents[k] for k in keep]
        for env_index, env in enumerate(self.envs):  # the vector environments keep the agents' copies
            members = [a for a in self.agents if a.env_index == env_index]
            if members:
                env.keep([a.copy for a in members])
                for copy, a in enumerate(members):
                    a.copy = copy
        self._refresh_flags()

    # -- replay ------------------------------------------------------------------------------
    def _demonstrations(self, task: Task) -> list[list[tuple]]:
        """Each agent's demonstrated transitions (packed), stepped through its own environment;
        the agents of one batch have the same plans (see :func:`batch_key`). Keeps them apart
        too when ``demo_batch`` asks for it (DQfD's)."""
        if not self.shared.demonstrations:
            return []
        from hybrid.learn.demos import demonstrated_transitions, demonstration_plans, kept_demonstrations

        # the reference planned once: its plan is the first demonstration ([] where there is none)
        plans = demonstration_plans(
            task, self.shared.demonstrations, self.shared.seed, reference=self.references.plan or []
        )
        words = self.envs[0].n_words
        out = []
        for a in self.agents:
            out.append(
                [
                    (
                        pack_states([state], words)[0],
                        action,
                        a.agent.chooser.used(action),
                        reward,
                        pack_states([following], words)[0],
                        terminated,
                    )
                    for state, action, reward, following, terminated in demonstrated_transitions(
                        a.book.test_env, plans
                    )
                ]
            )
        if self.shared.demo_batch and out[0]:
            self.kept = [kept_demonstrations(a.book.test_env, a.agent, plans) for a in self.agents]
        return out

    def _build_memory(self, demonstrated: int = 0) -> None:
        most = max(c.iterations for c in self.configs) + demonstrated
        capacity = self.capacity or min(self.shared.memory_size, most)
        # each heap's ring is the batch's ring: the slot numbers agree with a memory of memory_size
        # as long as the run is shorter than memory_size, and are memory_size's ring otherwise
        prioritized = [
            (a.config.alpha, a.config.resort_every) if a.config.memory == "per" else None for a in self.agents
        ]
        self.memory = StackedReplay(capacity, self.envs[0].n_words, self.n_groups, prioritized)

    def _sample(self, ready: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each agent's batch indices and importance weights, drawn as its memory would draw them;
        the agents not ``ready`` (a memory short of learning_starts) draw nothing and get slot 0
        and weight 0 (their rows are computed and not applied: :meth:`_learn`)."""
        k, size = len(self.agents), self.shared.batch_size
        rows = ready.nonzero()[0]
        if len(rows) == k:  # every agent (no gathers of the arrays)
            betas = beta(self._beta_start, self._beta_end, self.iteration - self._joined, self._caps)
        else:
            own = self.iteration - self._joined[rows]
            betas = beta(self._beta_start[rows], self._beta_end[rows], own, self._caps[rows])
        generators = self.generators if len(rows) == k else self.generators.subset(rows)
        drawn = self.memory.draw(generators, size, betas, rows)
        if len(rows) == k:
            return drawn
        indices, weights = np.zeros((k, size), dtype=np.int64), np.zeros((k, size), dtype=np.float32)
        indices[rows], weights[rows] = drawn
        return indices, weights

    def _update(
        self, indices: np.ndarray, weights: np.ndarray, ready: np.ndarray | None = None
    ) -> np.ndarray:
        """One gradient step for every agent (Agent.update, batched), or those ``ready``; returns
        (K, batch) priorities."""
        k, drawn = indices.shape
        n_atoms = self.envs[0].n_atoms
        if self.kept is None and self._atoms_input:  # the states' atoms are the input: unpacked as floats
            both = self._workspace().get(("input", 0), (k, 2 * drawn, n_atoms), self._float)
            gathered = self.memory.gather_unpacked(indices, n_atoms, both.numpy())
            if gathered is not None:
                return self._learn(both.to(self.device), *gathered, weights, ready)
        states, next_states, actions, used, rewards, terminated = self.memory.gather(indices)
        states = np.concatenate((states, next_states), axis=1)
        bits = packed_to_vectors(states.reshape(k * 2 * drawn, -1), n_atoms, dtype=np.uint8)
        encoded = self.encoder(bits).reshape(k, 2, drawn, -1)
        if self.kept is not None:  # the demonstrations drawn beside the batch, after it (DQfD's)
            demo = [
                kept.sample(self.shared.demo_batch, a.rng)
                for kept, a in zip(self.kept, self.agents, strict=True)
            ]
            stacked = [np.stack(column) for column in zip(*demo, strict=True)]
            encoded = np.concatenate((encoded, np.stack((stacked[0], stacked[4]), axis=1)), axis=2)
            actions = np.concatenate((actions, stacked[1]), axis=1)
            used = np.concatenate((used, stacked[2]), axis=1)
            rewards = np.concatenate((rewards, stacked[3]), axis=1)
            terminated = np.concatenate((terminated, stacked[5]), axis=1)
            weights = np.concatenate((weights, stacked[6]), axis=1)
        both = torch.from_numpy(encoded.reshape(k, -1, encoded.shape[-1])).to(self.device).float()
        return self._learn(both, actions, used, rewards, terminated, weights, ready)[:, :drawn]

    def update(self, batches: Sequence[Batch]) -> np.ndarray:
        """One gradient step for every agent on its own batch of encoded transitions (a
        :class:`~hybrid.learn.memory.Batch` each, of equal sizes): their (K, batch) new priorities."""
        encoded = np.stack([np.stack((b.observations, b.next_observations)) for b in batches])
        columns = [np.stack([getattr(b, name) for b in batches]) for name in ("actions", "used", "rewards")]
        terminated = np.stack([b.terminated for b in batches])
        weights = np.stack([b.weights for b in batches])
        both = torch.from_numpy(encoded.reshape(len(batches), -1, encoded.shape[-1])).to(self.device).float()
        return self._learn(both, *columns, terminated, weights)

    def _learn(self, both, actions, used, rewards, terminated, weights, ready=None) -> np.ndarray:
        """The step itself on (K, 2 x rows, inputs) float encoded states, then next states, on the
        engine's device (the rest numpy (K, rows, ...)), the demonstrations' rows last where there
        are any; ``ready`` (default all): the agents whose step is applied (the others' rows are
        computed, each agent's independent of the others')."""
        k, size = both.shape[0], both.shape[1] // 2
        drawn = size - (self.shared.demo_batch if self.kept is not None else 0)
        device = self.device
        if self.heads.outputs_are_actions:  # shared heads: the output groups are the action groups
            actions, used = torch.from_numpy(actions).to(device), torch.from_numpy(used).to(device)
        else:
            actions, used = self.heads.outputs(
                torch.from_numpy(actions.reshape(k * size, -1)), torch.from_numpy(used.reshape(k * size, -1))
            )
            actions = actions.reshape(k, size, -1).to(device)
            used = used.reshape(k, size, -1).to(device)
        rewards = torch.from_numpy(rewards).to(device)
        terminated = torch.from_numpy(terminated).to(device)
        weight = torch.from_numpy(weights).to(device)
        # Q(s) with what its gradient needs, Q(s') without: the live network's s and s' rows in one
        # product where both are wanted (each row's products do not depend on the others, so the
        # floats are those of two products; the backward pass reads the s rows only)
        split = getattr(self, "target_prefix", None)  # None in a checkpoint of older code
        if self.all_target:  # as Agent.update with a target network: s, then s' without gradient
            if self.any_double:
                q, activations, online = self._live_for_gradient(both, size)
            else:
                q, activations = self._forward_for_gradient(both[:, :size])
                online = None
            with torch.no_grad():
                q_next = self._forward(both[:, size:], target=True)
        elif self.uses_target and not self.any_double and split is not None:
            # each agent's s' values from its own source only: targets for the leading rows, the
            # live weights for the rest (the products of one agent do not depend on the others',
            # so these are the floats of the two full products)
            q, activations = self._forward_for_gradient(both[:, :size])
            with torch.no_grad():
                parts = []
                if split:
                    parts.append(self._forward(both[:split, size:], True, slice(None, split)))
                if split < k:
                    parts.append(self._forward(both[split:, size:], False, slice(split, None)))
                q_next = torch.cat(parts) if len(parts) > 1 else parts[0]
            online = None
        else:
            q, activations, q_next = self._live_for_gradient(both, size)
            online = q_next
            if self.uses_target:
                with torch.no_grad():
                    q_target = self._forward(both[:, size:], target=True)
                q_next = torch.where(self.is_target[:, None, None], q_target, q_next)
        # the loss's gradient in Q written out (targets.loss_gradient) unless a network is trained
        # as it is or DQfD's margin loss joins it: then autograd's, through the loss
        margin = self.kept is not None and bool(self.shared.margin)
        by_hand = activations is not None and not margin
        if by_hand:
            q = q.detach()
        flat = k * size
        estimates = self._estimates
        compiled = (
            by_hand
            and compiled_loss_rows is not None
            and device.type == "cpu"
            and used.shape[-1] < COMPILED_LOSS_GROUPS
            and rewards.dtype == weight.dtype == torch.float32
        )
        if compiled and not self.any_double and "mean" not in estimates:  # one compiled pass too
            values = torch.empty(flat, used.shape[-1], dtype=q_next.dtype)
            offsets, group_sizes, is_global = self._group_offsets
            compiled_next_state_values(
                q_next.numpy(), offsets, group_sizes, used.numpy(), is_global, values.numpy()
            )
        else:
            online_flat = online.reshape(flat, -1) if online is not None else None
            with torch.no_grad():
                values = agents_next_state_values(
                    self.index,
                    q_next.reshape(flat, -1),
                    used.reshape(flat, -1),
                    estimates,
                    [a.config.double for a in self.agents],
                    online_flat,
                    self.schema_groups,
                )
        if compiled:  # td_errors, their priorities and the loss's gradient in one compiled pass
            priorities = np.empty(flat, dtype=np.float32)
            q_gradient = self._workspace().get(("loss", 0), tuple(q.shape), q)
            compiled_loss_rows(
                q.numpy(),
                actions.numpy(),
                self._group_offsets[0],
                used.numpy(),
                rewards.numpy(),
                terminated.numpy(),
                values.numpy(),
                weight.numpy(),
                self._gamma,
                priorities,
                q_gradient.numpy(),
            )
            gradients = stacked_backward(self._live(), activations, q_gradient, self._workspace())
            blocks, steps = self._adam_blocks(ready)
            adam_step(self.params, gradients, self.shared.learning_rate, blocks, steps)
            return priorities.reshape(k, size)
        actions_flat, used_flat = actions.reshape(flat, -1), used.reshape(flat, -1)
        q_taken = self.index.taken(q.reshape(flat, -1), actions_flat)
        errors = td_errors(
            q_taken,
            rewards.reshape(flat),
            terminated.reshape(flat),
            values,
            used_flat,
            self.shared.gamma,
        )
        if by_hand:  # the loss's gradient in Q, then the layers' (autograd's steps and products, its floats)
            priorities = mean_absolute_errors(errors, used_flat)
            q_gradient = loss_gradient(self.index, errors, used_flat, weight, actions_flat, agents=k)
            gradients = stacked_backward(
                self._live(), activations, q_gradient.reshape(q.shape), self._workspace()
            )
            blocks, steps = self._adam_blocks(ready)
            adam_step(self.params, gradients, self.shared.learning_rate, blocks, steps)
            return priorities.reshape(k, size).cpu().numpy()
        # the agents' losses summed: each agent's gradient is its own
        loss, priorities = loss_and_priorities(errors, used_flat, weight, agents=k)
        if margin:  # DQfD's margin loss on the demonstrations
            q_demo, demo_actions, demo_used = (t[:, drawn:] for t in (q, actions, used))
            for agent in range(k):
                loss = loss + self.shared.margin * margin_loss(
                    self.index, q_demo[agent], demo_actions[agent], demo_used[agent]
                )
        if activations is None:  # one network trained as it is
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
        else:
            (q_gradient,) = torch.autograd.grad(loss, q)
            gradients = stacked_backward(self._live(), activations, q_gradient, self._workspace())
            blocks, steps = self._adam_blocks(ready)
            adam_step(self.params, gradients, self.shared.learning_rate, blocks, steps)
        return priorities.reshape(k, size).cpu().numpy()

    def _adam_blocks(self, ready: np.ndarray | None) -> tuple[list[tuple[int, int]], list[torch.Tensor]]:
        """Count this Adam step for the agents ``ready`` (default all) and give them as blocks of
        neighbouring rows with equal step counts, each with its count (a view of ``adam_steps``)."""
        if ready is None or ready.all():
            if self.adam_steps.device.type == "cpu":  # through numpy: the same float32 sums, cheaper
                counts = self.adam_steps.numpy()
                counts += 1
            else:
                self.adam_steps += 1
            self.step_counts += 1
            if self._blocks is None:  # the blocks change only as agents join or leave
                self._blocks = self._blocks_of(np.arange(len(self.step_counts)))
            return self._blocks
        rows = np.flatnonzero(ready)
        self.adam_steps[torch.from_numpy(rows).to(self.device)] += 1
        self.step_counts[rows] += 1
        self._blocks = None
        return self._blocks_of(rows)

    def _blocks_of(self, rows: np.ndarray) -> tuple[list[tuple[int, int]], list[torch.Tensor]]:
        counts = self.step_counts[rows]
        breaks = np.flatnonzero((np.diff(rows) != 1) | (np.diff(counts) != 0)) + 1
        starts, ends = np.concatenate(([0], breaks)), np.concatenate((breaks, [len(rows)]))
        blocks = [(int(rows[a]), int(rows[b - 1]) + 1) for a, b in zip(starts, ends, strict=True)]
        return blocks, [self.adam_steps[a] for a, _ in blocks]

    # -- acting ------------------------------------------------------------------------------
    def _act(self, epsilon_draws: np.ndarray | list[bool]) -> np.ndarray:
        """Each agent's epsilon-greedy action, as Agent.act chooses it (``epsilon_draws``: whose
        choice is the random one). The unmasked choices over shared heads (the paper's), greedy
        and random, are one compiled call each over those agents (the same argmax, the same
        draws on each agent's own generator); the others' are their choosers'."""
        k = len(self.agents)
        actions = np.zeros((k, self.n_groups), dtype=np.int64)
        random = np.array(epsilon_draws, dtype=bool)
        greedy = ~random
        if greedy.any():
            with torch.no_grad():
                # the atoms as input: the bits are floats already (_gather)
                bits = self.current_bits if self._atoms_input else self.encoder(self.current_bits)
                x = torch.from_numpy(bits).to(self.device).float().unsqueeze(1)
                q = self._forward(x)[:, 0].cpu().numpy()
            vector_rows = (greedy & self.unmasked).nonzero()[0]
            if len(vector_rows) and compiled_greedy_unmasked_rows is not None:
                compiled_greedy_unmasked_rows(
                    q, vector_rows, self._padded, self.index.total, self.chooser.arity, actions
                )
            elif len(vector_rows):  # the paper's unmasked choice for all of them at once
                actions[vector_rows] = greedy_unmasked(q[vector_rows], self._padded, self.chooser.arity)
            for i in (greedy & ~self.unmasked).nonzero()[0].tolist():
                chooser = self.agents[i].agent.chooser
                actions[i] = chooser.greedy(q[i], chooser.allowed(self.masks[i]))
        random_rows = random.nonzero()[0]
        unmasked = random_rows[self._unmasked_random[random_rows]]
        if len(unmasked) and self.generators.random_actions(
            unmasked, self.chooser.sizes, self.chooser.arity, actions
        ):
            random_rows = random_rows[~self._unmasked_random[random_rows]]
        for i in random_rows.tolist():
            chooser = self.agents[i].agent.chooser
            actions[i] = chooser.random(self.agents[i].rng, chooser.allowed(self.masks[i]))
        return actions

    # -- the loop ----------------------------------------------------------------------------
    def _reset_copies(self, ks: list[int]) -> None:
        """Start a new training episode for agents ``ks`` (train's exploring start, if any)."""
        by_env: dict[int, dict[int, int | None]] = {}
        for i in ks:
            a = self.agents[i]
            by_env.setdefault(a.env_index, {})[a.copy] = a.starts.next(a.rng)
        if len(getattr(self, "episode_steps", ())) != len(self.agents):  # a new batch: every row starts
            self.episode_steps = np.zeros(len(self.agents), dtype=np.int64)
            self.episode_rewards = np.zeros(len(self.agents), dtype=np.float64)
        self.episode_steps[ks], self.episode_rewards[ks] = 0, 0.0
        for env_index, starts in by_env.items():
            env = self.envs[env_index]
            mask = np.zeros(env.num_envs, dtype=bool)
            mask[list(starts)] = True
            state = [starts.get(c) for c in range(env.num_envs)]
            env.reset(options={"reset_mask": mask, "state": state})
        self._gather()

    def _gather(self) -> None:
        """The agents' current packed states, bits and operator masks, from their copies."""
        k, first = len(self.agents), self._placed[0][0]
        self.current = np.empty((k, first._states.shape[1]), dtype=first._states.dtype)
        self.masks = np.empty((k, first._applicable.shape[1]), dtype=bool)
        for env, rows, copies in self._placed:
            self.current[rows] = env._states[copies]
            self.masks[rows] = env._applicable[copies]
        self.current_bits = packed_to_vectors(  # the atoms as input: floats at once
            self.current, self.envs[0].n_atoms, dtype=np.float32 if self._atoms_input else np.uint8
        )

    def run(
        self, progress: bool = False, flush_denormal: bool = True, pause_at: int | None = None
    ) -> list[TrainResult]:
        """Train the batch (see :func:`train_batched` for ``flush_denormal``). ``pause_at``: stop at
        the first episode end at or after this iteration, after the checkpoint (if one is set); the
        agents still training then give results with ``stopped="paused"``."""
        with denormals_flushed(flush_denormal):
            return self._run(progress, pause_at)

    def _run(self, progress: bool, pause_at: int | None) -> list[TrainResult]:
        if not self.resumed:
            self.agents_at_start = list(self.agents)
            self._begin_episodes()
            self.loop_started = time.perf_counter()
        elif self.interrupted:  # saved after Ctrl-C: each agent starts a new episode where it was
            self.interrupted = False
            if self.agents:
                self._reset_copies(list(range(len(self.agents))))
        if not self.agents and self.waiting:  # resumed with none of the rows kept
            self._start_waiting()
        if self.checkpoint_iterations and self.next_checkpoint is None:
            self.next_checkpoint = (
                self.iteration // self.checkpoint_iterations + 1
            ) * self.checkpoint_iterations
        total = sum(c.iterations for c in self.configs)
        bar = tqdm(
            total=total,
            initial=sum(min(self.own_iteration(a), a.config.iterations) for a in self.agents_at_start),
            disable=not progress,
            unit="agent-it",
            desc="training" if len(self.agents) == 1 else f"training {len(self.agents)} agents",
        )
        iteration = self.iteration
        checkpointed_at = time.perf_counter()
        looping = self.checkpoint is not None
        stop = self.stop
        stop.watching += looping
        try:
            while self.agents:
                k = len(self.agents)
                rates = (
                    self._epsilon
                    if self._epsilon_constant
                    else epsilon(
                        self._epsilon, self._epsilon_start, self._epsilon_decay, iteration - self._joined
                    )
                )
                # one draw on each agent's own generator (where its rate is above 0), as train makes it
                actions = self._act(self.generators.below(rates))
                used = self._group_numbers <= self.chooser.arity[actions[:, 0]][:, None]
                if self._one_env:  # every agent's copy in one environment, in the agents' order
                    rewards, terminated, truncated = self.envs[0].step_rewards(actions)
                else:
                    rewards = np.zeros(k)
                    terminated = np.zeros(k, dtype=bool)
                    truncated = np.zeros(k, dtype=bool)
                    for env, rows, copies in self._placed:
                        env_actions = np.zeros((env.num_envs, self.n_groups), dtype=np.int64)
                        env_actions[copies] = actions[rows]
                        r, term, trunc = env.step_rewards(env_actions)
                        rewards[rows], terminated[rows], truncated[rows] = (
                            r[copies],
                            term[copies],
                            trunc[copies],
                        )
                before = self.current
                self._gather()
                self.memory.add(before, actions, used, rewards, self.current, terminated)
                iteration += 1
                self.episode_steps += 1  # every agent's episode, a row each (float64 sums, as train's)
                self.episode_rewards += rewards
                self.iteration = iteration
                ready = self.memory.sizes >= self.shared.learning_starts
                if ready.all():
                    indices, weights = self._sample(ready)
                    self.memory.update_priorities(indices, self._update(indices, weights))
                elif ready.any():  # a run that joined lately is still filling its memory
                    rows = np.flatnonzero(ready)
                    indices, weights = self._sample(ready)
                    priorities = self._update(indices, weights, ready)
                    self.memory.update_priorities(indices[rows], priorities[rows], rows)
                own = iteration - self._joined  # each agent's own iterations
                if self.uses_target:
                    every = self._target_every
                    for i in ((every > 0) & (own % np.maximum(every, 1) == 0)).nonzero()[0]:
                        self._sync_target(int(i))
                bar.update(len(self.agents))
                if self.on_progress is not None:
                    self._unreported += len(self.agents)
                    if time.perf_counter() - self._reported_at >= self.progress_every:
                        self._report_progress()
                ended = (terminated | truncated | (own >= self._caps)).nonzero()[0].tolist()
                if ended:
                    leaving = [i for i in ended if self._end_episode(i, bool(terminated[i]))]
                    restart = [i for i in ended if i not in leaving]
                    if restart:
                        self._reset_copies(restart)
                    if leaving:
                        self._report_progress()  # before the rows, so the two add up
                        for i in leaving:
                            self._finish(i)
                        self._refill(leaving)
                if ended and restart and pause_at is not None and iteration >= pause_at:
                    if self.checkpoint is not None:
                        self.checkpoint(self)
                    return self._paused(iteration)
                if (
                    ended
                    and restart
                    and self.next_checkpoint is not None
                    and iteration >= self.next_checkpoint
                ):
                    every = self.checkpoint_iterations
                    self.next_checkpoint = (iteration // every + 1) * every
                    if self.checkpoint is not None:
                        self.checkpoint(self)
                if (
                    self.checkpoint is not None
                    and self.agents
                    and (
                        stop.requested
                        or (
                            self.checkpoint_every is not None
                            and time.perf_counter() - checkpointed_at >= self.checkpoint_every
                        )
                    )
                ):
                    self._report_progress()  # what the checkpoint holds is reported
                    self.checkpoint(self)
                    checkpointed_at = time.perf_counter()
                    if stop.requested:
                        stop.answered()
                        raise StoppedAfterCheckpoint(STOPPED_AFTER_CHECKPOINT)
        except KeyboardInterrupt:
            if self.checkpoint is not None and self.checkpoint_on_interrupt and self.agents:
                self.interrupted = True
                self.checkpoint(self)
                self.interrupted = False
            for i in range(len(self.agents)):
                if self.agents[i].result is None:  # not those that left just before the interrupt
                    self.agents[i].book.stopped = "interrupted"
                    self._finish(i)
        finally:
            stop.watching -= looping
            bar.close()
        return self._results({})

    def _results(self, unfinished: dict[int, TrainResult]) -> list[TrainResult]:
        """The results in the configurations' order (``unfinished``: those of agents still in the
        batch, by number), with the batch's clocks."""
        loop_seconds = time.perf_counter() - self.loop_started
        seconds = time.perf_counter() - self.started
        out = []
        for a in sorted(self.agents_at_start, key=lambda a: a.number):  # the configurations' order
            result = a.result if a.result is not None else unfinished.get(a.number)
            if result is None:  # left unfinished on resuming (resume's keep_numbers)
                continue
            result.seconds = seconds
            result.training_seconds = loop_seconds
            out.append(result)
        return out

    def _paused(self, iteration: int) -> list[TrainResult]:
        """The results at a pause: the agents still training as far as they went (their books are
        left as they are, so that the checkpoint just saved goes on as if there had been no pause)."""
        unfinished = {}
        for a in self.agents:
            result = a.book.result(a.agent, iteration - a.joined_at)
            result.stopped = "paused"
            unfinished[a.number] = result
        return self._results(unfinished)

    # -- checkpoints ---------------------------------------------------------------------------
    def set_checkpoint(
        self,
        checkpoint: Callable[[BatchedTrainer], None] | None,
        every: float | None = 600.0,
        *,
        every_iterations: int | None = None,
        on_interrupt: bool = False,
    ) -> None:
        """Call ``checkpoint(self)`` between iterations, every ``every`` seconds of training (None:
        not by the clock), and at the first episode end at or after each multiple of
        ``every_iterations`` (a single run's rule), while agents remain; with ``on_interrupt``, on
        Ctrl-C too. Pickle the trainer there (``torch.save``); later, in another process too,
        ``torch.load`` it, reattach the callbacks with :meth:`resume` and :meth:`run` it to go on
        where it was: the agents then give the numbers an uninterrupted run gives (after Ctrl-C,
        each with a new episode where it was). Agents that left before the checkpoint have their
        results in it."""
        self.checkpoint, self.checkpoint_every = checkpoint, every
        self.checkpoint_iterations, self.checkpoint_on_interrupt = every_iterations, on_interrupt
        self.next_checkpoint = None

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        now = time.perf_counter()
        # the callbacks and the stop request belong to the process that trains; the clocks are
        # kept as elapsed seconds
        state.update(
            finished=None,
            on_progress=None,
            checkpoint=None,
            stop=None,
            workspace=None,
            format=CHECKPOINT_FORMAT,
        )
        state["started"] = now - self.started
        state["loop_started"] = now - getattr(self, "loop_started", now)
        state["_reported_at"] = 0.0
        state["_unreported"] = 0
        return state

    def __setstate__(self, state: dict) -> None:
        if state.get("format") != CHECKPOINT_FORMAT:
            raise ValueError("a checkpoint of an older batched engine, which this one cannot resume")
        now = time.perf_counter()
        state = dict(state)
        state["stop"] = StopRequest()
        state["started"] = now - state["started"]
        state["loop_started"] = now - state["loop_started"]
        state["_reported_at"] = now
        state["resumed"] = True
        self.__dict__.update(state)
        if "episode_steps" not in state:  # a checkpoint of the code that kept them in each agent
            self.episode_steps = np.array([getattr(a, "steps", 0) for a in self.agents], dtype=np.int64)
            self.episode_rewards = np.array(
                [getattr(a, "episode_reward", 0.0) for a in self.agents], dtype=np.float64
            )
        if self.agents:  # the loop's arrays made again (a checkpoint of older code may lack some)
            self._refresh_flags()

    def resume(
        self,
        *,
        finished: Callable[[int, TrainResult], None] | None = None,
        on_progress: Callable[[int], None] | None = None,
        progress_every: float = 30.0,
        keep_numbers: set[int] | None = None,
        stop: StopRequest | None = None,
        loggers: Sequence[Logger] | None = None,
        configs: Sequence[TrainConfig] | None = None,
    ) -> None:
        """Reattach the callbacks of an unpickled trainer (``finished`` gets the agents' numbers,
        their places in the configurations it was made with); ``keep_numbers``: train only these
        agents on (the others leave the batch unfinished); ``stop``: the request to watch;
        ``loggers``: where the agents' records go now (by number); ``configs``: the agents'
        configurations from here on (by number; what one batch shares must stay as it was)."""
        self.finished, self.on_progress, self.progress_every = finished, on_progress, progress_every
        if loggers is not None:
            self.loggers = list(loggers)
        if configs is not None:
            for number, config in enumerate(configs):
                if batch_key(config) != batch_key(self.configs[number]):
                    raise UsageError(
                        "the run was trained with other settings than these (the network, the step's "
                        "hyperparameters), which the checkpoint cannot take",
                        hint="resume with the run's own config.json; only the cap and the stop rule may change",
                    )
            self.configs = list(configs)
        for a in self.agents_at_start:
            if loggers is not None:
                a.book.log = loggers[a.number]
            if configs is not None:
                a.config = a.book.config = configs[a.number]
        if configs is not None:
            self.shared = self.agents_at_start[0].config
        self.stop = stop if stop is not None else self.stop
        if keep_numbers is not None:
            self.waiting = [k for k in self.waiting if k in keep_numbers]
            keep = [i for i, a in enumerate(self.agents) if a.number in keep_numbers]
            if len(keep) < len(self.agents) and keep:
                self._keep(keep)
                self._gather()
            elif not keep:
                self.agents = []

    def _report_progress(self) -> None:
        if self.on_progress is not None and self._unreported:
            self.on_progress(self._unreported)
        self._unreported, self._reported_at = 0, time.perf_counter()

    def _end_episode(self, i: int, terminated: bool) -> bool:
        """train's episode end for agent i (its EpisodeBook); True when the agent leaves the batch."""
        a = self.agents[i]
        if a.book.test_due():
            self._copy_into_agent(i)  # the test episode reads the agent's own network
        ended = a.book.end_episode(
            a.agent,
            self.own_iteration(a),
            float(self.episode_rewards[i]),
            int(self.episode_steps[i]),
            terminated,
        )
        return ended is not None

    def _finish(self, i: int) -> None:
        """Agent i's TrainResult, as train builds it."""
        a = self.agents[i]
        iteration = self.own_iteration(a)
        if a.book.last_test is None or a.book.stopped == "interrupted":
            self._copy_into_agent(i)  # else the agent holds the network of its last test episode
        if a.book.stopped != "interrupted":
            a.book.finish(a.agent)
        result = a.book.result(a.agent, iteration)
        a.result = result
        if self.finished is not None and a.book.stopped != "interrupted":  # an interrupted run is not done
            now = time.perf_counter()
            result.seconds, result.training_seconds = now - self.started, now - self.loop_started
            self.finished(a.number, result)
