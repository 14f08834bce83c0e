"""Intention detection: an instruction in words -> one of a domain's objectives (the paper's Sec. 3.1).

:mod:`~hybrid.intent.corpora` reads VEIL-500 or hybrid's built-in kitchen corpus,
:mod:`~hybrid.intent.features` turns text into binary bags of words, :mod:`~hybrid.intent.models`
holds the classifiers (named in :data:`hybrid.registry.INTENT_MODELS`), :mod:`~hybrid.intent.evaluate` cross-validates them and
:mod:`~hybrid.cli.intent` adds ``hybrid intent cv`` and ``hybrid intent train``.
torch and scikit-learn are imported only by the models that need them.
"""
