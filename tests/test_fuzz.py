"""Property: mutated PDDL either loads or raises a HybridError, never anything else."""

from __future__ import annotations

import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hybrid.errors import HybridError
from hybrid.model.ground import ground
from hybrid.model.parse import parse_texts

from .conftest import project_paths

SOURCES = [
    project_paths("gripper", "balls-2"),
    project_paths("courier", "two-parcels"),
    project_paths("blocksworld", "sussman"),
    project_paths("kitchen", "boil-water"),
]
TEXTS = [(d.read_text(), p.read_text()) for d, p in SOURCES]
TOKEN = re.compile(r"\(|\)|[^\s()]+")
ALPHABET = "()?-: \nabcxyz=0123"


@st.composite
def mutated(draw):
    domain, problem = draw(st.sampled_from(TEXTS))
    which = draw(st.sampled_from(["domain", "problem"]))
    text = domain if which == "domain" else problem
    tokens = [(m.start(), m.end()) for m in TOKEN.finditer(text)]
    vocabulary = sorted({text[a:b] for a, b in tokens} | {"(", ")", "and", "not", "forall", "when", "-"})
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(
            st.sampled_from(
                [
                    "delete-char",
                    "insert-char",
                    "delete-token",
                    "replace-token",
                    "duplicate-token",
                    "swap-tokens",
                ]
            )
        )
        tokens = [(m.start(), m.end()) for m in TOKEN.finditer(text)]
        if not tokens:
            break
        a, b = tokens[draw(st.integers(0, len(tokens) - 1))]
        if kind == "delete-char":
            i = draw(st.integers(0, max(0, len(text) - 1)))
            text = text[:i] + text[i + 1 :]
        elif kind == "insert-char":
            i = draw(st.integers(0, len(text)))
            text = text[:i] + draw(st.sampled_from(ALPHABET)) + text[i:]
        elif kind == "delete-token":
            text = text[:a] + text[b:]
        elif kind == "replace-token":
            text = text[:a] + draw(st.sampled_from(vocabulary)) + text[b:]
        elif kind == "duplicate-token":
            text = text[:b] + " " + text[a:b] + text[b:]
        else:
            c, d = tokens[draw(st.integers(0, len(tokens) - 1))]
            if (a, b) != (c, d):
                (a, b), (c, d) = sorted([(a, b), (c, d)])
                text = text[:a] + text[c:d] + text[b:c] + text[a:b] + text[d:]
    return (text, problem) if which == "domain" else (domain, text)


@settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(mutated())
def test_mutated_pddl_raises_only_hybrid_errors(pair):
    domain, problem = pair
    try:
        task = ground(parse_texts(domain, problem, "domain.pddl", "problem.pddl").lifted)
    except HybridError as error:
        assert error.exit_code > 1
        assert str(error)
        return
    assert task.atoms is not None


@pytest.mark.slow
@settings(max_examples=3000, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_pddl_raises_only_hybrid_errors_long(pair):
    test_mutated_pddl_raises_only_hybrid_errors.hypothesis.inner_test(pair)
