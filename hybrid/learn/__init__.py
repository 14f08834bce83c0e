"""The learner: the paper's factored DQN on the shared model (Zamani et al. 2018, Sec. 3.3).

``train(task, TrainConfig(...))`` runs one agent (:mod:`hybrid.learn.dqn`): the one engine
(:mod:`~hybrid.learn.batched`, K agents as one computation) with K = 1. Its parts live once
each: the factored Q-networks (:mod:`~hybrid.learn.nets`), replay memories
(:mod:`~hybrid.learn.memory`), learning targets (:mod:`~hybrid.learn.targets`), action choice and
masks (:mod:`~hybrid.learn.policy`), run folders (:mod:`~hybrid.learn.runs`) and the policy check
against exact distances (:mod:`~hybrid.learn.check`).
"""

from hybrid.learn.config import TrainConfig

__all__ = ["TrainConfig", "TrainResult", "train"]


def __getattr__(name: str):
    # torch is imported only when training is asked for, so that the command line starts fast
    if name in ("train", "TrainResult"):
        from hybrid.learn import dqn

        return getattr(dqn, name)
    raise AttributeError(f"module 'hybrid.learn' has no attribute {name!r}")
