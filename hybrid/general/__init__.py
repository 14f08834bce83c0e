"""General policies: one relational, goal-conditioned network for a whole domain, trained on small
problems and run greedily on unseen, larger ones (issue 25; docs/general.md).

On floor 5, above the model, the simulator and the planners it uses, below the registry (which
names ``gbfs-learned``) and the learner. The public API, which the benchmarks call:

* :func:`train_general` (``hybrid train DOMAIN --problems ... --policy relational --out RUNDIR``);
* :class:`GeneralPolicy`: ``GeneralPolicy.load(run_dir)``, ``policy.save(run_dir)``, its values,
  Q values and greedy rollouts;
* :func:`evaluate`: the greedy policy on problems, as ``hybrid check RUNDIR --problems --json``
  prints it;
* :func:`gbfs_learned`: greedy best-first search guided by the learned value.
"""

from hybrid.general.evaluate import evaluate
from hybrid.general.policy import GeneralPolicy
from hybrid.general.search import gbfs_learned
from hybrid.general.train import GeneralOptions, train_general

__all__ = ["GeneralOptions", "GeneralPolicy", "evaluate", "gbfs_learned", "train_general"]
