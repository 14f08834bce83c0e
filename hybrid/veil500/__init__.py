"""VEIL-500 (the Tell-Me-Dave corpus) at full scale: its 20 rooms and 448 annotated sequences.

``import`` turns the user's copy of the corpus into tellmedave PDDL problems and plan files
(:mod:`hybrid.veil500.importer`, from :mod:`hybrid.veil500.rooms`); ``replay`` runs every annotated
sequence in hybrid's simulator (:mod:`hybrid.veil500.sequence_replay`); ``goals`` takes each sequence's goal
from the state it reaches and sets the planner's optimum beside it (:mod:`hybrid.veil500.goals`).
:mod:`hybrid.cli.veil500` adds them to the ``hybrid`` command line. hybrid ships none of the
corpus; see docs/veil500.md.
"""
