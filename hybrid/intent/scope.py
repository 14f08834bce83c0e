"""The scope gate: is an instruction about any of the corpus's objectives at all?

The pipeline's first stage asks it before the classifier's answer counts (``hybrid run`` refuses
with exit code 13 when it says no). A classifier spreads its probability over the objectives it
knows whatever the text, so "what is the weather tomorrow" got clean-kitchen at 77 %: its only
known words were "what", "is" and "the". The gate looks at the words instead, learned from the
training texts alone:

- a **cue** is a word of at least ``min_count`` training texts, at least ``purity`` of them of one
  objective ("kettle", "ramen", "trash"; not "make", which three objectives use), and no English
  function word (:data:`FUNCTION_WORDS`: "the", "to", "my", "please"); any other word of five
  letters or more one edit away from a cue with the same first two letters counts as that cue
  (typos: "boild", "kettel", "brekfast");
- an instruction is **in scope** when it holds at least one cue and its **cue share**, cues over
  cues plus unknown words (words no training text has), is at least ``min_cue_share``.

``min_cue_share`` is calibrated, not guessed: :meth:`ScopeGate.fit` cross-validates the gate on
its own training texts (folds grouped by text, :func:`hybrid.intent.folds.grouped_folds`) and
takes the largest share that refuses at most ``false_refusals`` of those in-scope texts held out.
No out-of-scope text is used: the held-in list of out-of-scope requests in the tests
(``tests/data/out_of_scope.txt``) only measures the gate.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

from hybrid.intent.features import tokenize


@dataclass(frozen=True)
class ScopeVerdict:
    """What the gate made of one instruction."""

    in_scope: bool
    cues: list[str]
    """The instruction's cue words (a typo stands as the cue it was read as)."""
    unknown: list[str]
    """Its words that no training text has (and that are no typo of a cue)."""
    cue_share: float
    """len(cues) / (len(cues) + len(unknown)); 0 when it has neither."""
    reason: str | None = None
    """Why it is out of scope, in words (None when in scope)."""


_FUNCTION_WORDS = """
    a an the this that these those some any all each every no none both either neither other another
    such what which who whom whose where when why how whether if then than so as because while until
    unless though although since before after about above below over under into onto out off up down
    in on at by for from of to with without within through across along around near upon via per
    i me my mine myself we us our ours you your yours yourself he him his she her hers it its itself
    they them their theirs one ones
    am is are was were be been being do does did done doing have has had having
    will would shall should can could may might must let lets let's
    i'm i'd i'll i've you're you'd you'll you've it's that's what's there's here's don't doesn't
    didn't can't won't isn't aren't wasn't
    and or but nor not also just only very too much many more most few less least there here now
    please thanks thank yes ok okay oh hey
"""
FUNCTION_WORDS = frozenset(_FUNCTION_WORDS.split())
"""English closed-class words (articles, pronouns, prepositions, auxiliaries, conjunctions) and
courtesies: never cues, whatever their counts in a small corpus ("to", "my", "some" lean to one
objective by chance), and never unknown either."""


def _one_edit_apart(a: str, b: str) -> bool:
    """True when ``a`` becomes ``b`` by one insertion, deletion, substitution or swap of neighbours."""
    if a == b or abs(len(a) - len(b)) > 1:
        return False
    if len(a) == len(b):
        diff = [i for i, (x, y) in enumerate(zip(a, b, strict=True)) if x != y]
        return len(diff) == 1 or (
            len(diff) == 2
            and diff[1] == diff[0] + 1
            and a[diff[0]] == b[diff[1]]
            and a[diff[1]] == b[diff[0]]
        )
    short, long = (a, b) if len(a) < len(b) else (b, a)
    i = 0
    while i < len(short) and short[i] == long[i]:
        i += 1
    return short[i:] == long[i + 1 :]


@dataclass
class ScopeGate:
    """Cue words and a calibrated least cue share (see the module docstring)."""

    min_count: int = 2
    """A cue occurs in at least this many training texts."""
    purity: float = 0.5
    """At least this share of a cue's training texts are of one objective."""
    false_refusals: float = 0.01
    """Calibration: the largest share of held-out in-scope texts the gate may refuse."""
    folds: int = 5
    """Calibration: folds of the cross-validation on the training texts."""
    min_cue_share: float = 0.0
    """The least cue share of an in-scope instruction (set by :meth:`fit`)."""
    cues: dict[str, str] = field(default_factory=dict)
    """cue word -> the objective most of its training texts have."""
    words: frozenset[str] = frozenset()
    """Every word of the training texts."""

    # -- the words ----------------------------------------------------------------------------

    def _learn_words(self, texts: Sequence[str], labels: Sequence[str]) -> None:
        per_word: dict[str, Counter] = {}
        for text, label in zip(texts, labels, strict=True):
            for word in set(tokenize(text)):
                per_word.setdefault(word, Counter())[label] += 1
        self.words = frozenset(per_word)
        self.cues = {}
        for word, by_label in per_word.items():
            total = sum(by_label.values())
            label, count = max(by_label.items(), key=lambda item: (item[1], item[0]))
            if total >= self.min_count and count / total >= self.purity and word not in FUNCTION_WORDS:
                self.cues[word] = label

    def _typo_of(self, word: str) -> str | None:
        if len(word) < 5:
            return None
        return next(
            (
                cue
                for cue in sorted(self.cues)
                if len(cue) >= 4 and cue[:2] == word[:2] and _one_edit_apart(word, cue)
            ),
            None,
        )

    def judge(self, text: str) -> ScopeVerdict:
        """In scope or not, with the cues and unknown words that decided it."""
        cues: list[str] = []
        unknown: list[str] = []
        for word in dict.fromkeys(tokenize(text)):
            if word in self.cues:
                cues.append(word)
            elif word not in FUNCTION_WORDS:
                typo = self._typo_of(word)
                if typo:
                    cues.append(typo)
                elif word not in self.words:
                    unknown.append(word)
        cues = list(dict.fromkeys(cues))
        share = len(cues) / (len(cues) + len(unknown)) if cues or unknown else 0.0
        if not cues:
            reason = "no word of it points to one"
            if unknown:
                reason += f" (new words: {', '.join(unknown[:5])})"
            return ScopeVerdict(False, cues, unknown, share, reason)
        if share < self.min_cue_share:
            reason = (
                f"most of its words are new ({', '.join(unknown[:5])}); "
                f"only {', '.join(cues)} {'points' if len(cues) == 1 else 'point'} to an objective"
            )
            return ScopeVerdict(False, cues, unknown, share, reason)
        return ScopeVerdict(True, cues, unknown, share)

    # -- training and calibration -------------------------------------------------------------

    def fit(self, texts: Sequence[str], labels: Sequence[str], *, seed: int = 0) -> ScopeGate:
        """Learn the cues from ``texts`` and calibrate ``min_cue_share`` on held-out folds of them."""
        from hybrid.intent.folds import grouped_folds

        texts, labels = list(texts), list(labels)
        shares: list[float] = []
        folds = min(self.folds, min(Counter(labels).values()))
        if folds >= 2:
            for test in grouped_folds(labels, texts, folds, seed):
                held = set(test)
                inner = ScopeGate(self.min_count, self.purity, self.false_refusals, self.folds)
                inner._learn_words(
                    [t for i, t in enumerate(texts) if i not in held],
                    [x for i, x in enumerate(labels) if i not in held],
                )
                for i in test:
                    verdict = inner.judge(texts[i])
                    if verdict.cues:  # a held-out text with no cue is refused whatever the share
                        shares.append(verdict.cue_share)
        self._learn_words(texts, labels)
        self.min_cue_share = calibrate(shares, self.false_refusals, len(texts))
        return self

    def in_scope(self, texts: Sequence[str]) -> list[bool]:
        return [self.judge(text).in_scope for text in texts]

    # -- saving (inside the classifier's JSON file) -------------------------------------------

    def to_dict(self) -> dict:
        return {
            "min_count": self.min_count,
            "purity": self.purity,
            "false_refusals": self.false_refusals,
            "folds": self.folds,
            "min_cue_share": self.min_cue_share,
            "cues": dict(sorted(self.cues.items())),
            "words": sorted(self.words),
        }

    @classmethod
    def from_dict(cls, data: dict) -> ScopeGate:
        return cls(
            min_count=int(data["min_count"]),
            purity=float(data["purity"]),
            false_refusals=float(data["false_refusals"]),
            folds=int(data["folds"]),
            min_cue_share=float(data["min_cue_share"]),
            cues={str(k): str(v) for k, v in data["cues"].items()},
            words=frozenset(str(word) for word in data["words"]),
        )


def calibrate(shares: Sequence[float], false_refusals: float, samples: int) -> float:
    """The largest least share that refuses at most ``false_refusals`` of ``samples`` held-out
    texts, of which ``samples - len(shares)`` had no cue (refused anyway) and the rest these
    cue shares."""
    budget = math.floor(false_refusals * samples) - (samples - len(shares))
    if budget < 0 or not shares:
        return 0.0
    ordered = sorted(shares)
    return ordered[budget] if budget < len(ordered) else ordered[-1]
