"""hybrid: a neuro-symbolic planner over one grounded PDDL model.

Pipeline: PDDL -> :mod:`hybrid.model` (parse, ground, encode) -> :mod:`hybrid.sim` (successors)
-> :mod:`hybrid.env` (gymnasium) ; planners and the comparator work on the same
:class:`hybrid.model.Task`. See docs/architecture.md.
"""

__version__ = "0.1.0"
