"""General policies: one relational, goal-conditioned network for a whole domain, trained on small
problems and run greedily on unseen, larger ones (issue 25; docs/general.md).

On floor 5, above the model, the simulator and the planners it uses, below the registry (which
names ``gbfs-learned``) and the learner. The public API, which the benchmarks call:

* :func:`train_general` (``hybrid train DOMAIN --problems ... --policy relational --out RUNDIR``);
* :class:`GeneralPolicy`: ``GeneralPolicy.load(run_dir)``, ``policy.save(run_dir)``, its values,
  Q values and greedy rollouts; :class:`PolicyEnsemble`, several of them acting as one (their mean
  values; ``hybrid train ... --ensemble K``);
* :func:`evaluate`: the greedy policy on problems, as ``hybrid check RUNDIR --problems --json``
  prints it;
* :func:`gbfs_learned`: greedy best-first search guided by the learned value.
"""

from importlib import import_module

__all__ = ["GeneralOptions", "GeneralPolicy", "PolicyEnsemble", "evaluate", "gbfs_learned", "train_general"]

# torch is imported only when a general policy is trained, loaded or run, so that the problem
# generators (hybrid.general.generators, `hybrid generate`) start without it
_HOMES = {
    "evaluate": "hybrid.general.evaluation",
    "GeneralPolicy": "hybrid.general.policy",
    "PolicyEnsemble": "hybrid.general.policy",
    "gbfs_learned": "hybrid.general.search",
    "GeneralOptions": "hybrid.general.train",
    "train_general": "hybrid.general.train",
}


def __getattr__(name: str):
    if name in _HOMES:
        return getattr(import_module(_HOMES[name]), name)
    raise AttributeError(f"module 'hybrid.general' has no attribute {name!r}")
