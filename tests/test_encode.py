"""State vectors, the paper's tensor view and factored action groups."""

from __future__ import annotations

import random

import numpy as np
import pytest

from hybrid.model import load_task
from hybrid.model.encode import (
    ActionGroups,
    TensorView,
    pack_states,
    packed_to_vectors,
    state_to_vector,
    unpack_states,
    vector_to_state,
)
from hybrid.model.task import parse_atom
from hybrid.sim import simulator_of

from .conftest import project_paths, project_problems


@pytest.mark.parametrize(("domain", "problem"), project_problems())
def test_vectors_round_trip(domain, problem):
    task = load_task(*project_paths(domain, problem))
    states = simulator_of(task).random_walk(random.Random(3), 60)
    for state in states:
        vector = state_to_vector(state, len(task.atoms))
        assert vector.dtype == np.int8 and vector.shape == (len(task.atoms),)
        assert vector_to_state(vector) == state
        assert task.state_from_atoms(task.describe(state)) == state
    packed = pack_states(states, simulator_of(task).n_words)
    assert unpack_states(packed) == states
    assert (
        packed_to_vectors(packed, len(task.atoms))
        == np.stack([state_to_vector(s, len(task.atoms)) for s in states])
    ).all()


@pytest.mark.parametrize(("domain", "problem"), project_problems())
def test_every_operator_has_a_group_vector(domain, problem):
    task = load_task(*project_paths(domain, problem))
    groups = ActionGroups.of(task)
    assert len(groups.sizes) == 1 + max(len(s.parameters) for s in task.schemas)
    for index, op in enumerate(task.operators):
        vector = groups.encode(index)
        assert all(0 <= v < size for v, size in zip(vector, groups.sizes, strict=True))
        assert groups.decode(vector) == index
        assert groups.describe(vector) == op.name


def test_tensor_view_of_boil_water(boil_water):
    view = TensorView.of(boil_water)
    assert view.predicates == ("near", "on", "in", "grasping", "state")
    state = boil_water.initial_state
    tensor = view.tensor(state)
    assert tensor.shape == view.shape and tensor.sum() == 1
    k = view.predicates.index("on")
    i = view.axes[k][0].index("kettle")
    j = view.axes[k][1].index("sink")
    assert tensor[k, i, j] == 1
    for state in simulator_of(boil_water).random_walk(random.Random(0), 40):
        assert view.state(view.tensor(state)) == state


def test_tensor_view_needs_binary_predicates(tmp_path):
    domain, problem = project_paths("gripper", "balls-2")
    task = load_task(domain, problem)
    assert TensorView.of(task).shape[0] == 4  # at-robby, at, free, carry
    d = tmp_path / "d.pddl"
    d.write_text(
        "(define (domain t) (:predicates (r ?a ?b ?c) (s)) "
        "(:action go :parameters (?x ?y ?z) :precondition (s) :effect (r ?x ?y ?z)))"
    )
    p = tmp_path / "p.pddl"
    p.write_text("(define (problem q) (:domain t) (:objects a) (:init (s)) (:goal (r a a a)))")
    with pytest.raises(ValueError, match="at most two arguments; r take more"):
        TensorView.of(load_task(d, p))


def test_parse_atom():
    assert str(parse_atom("(On Kettle Sink)")) == "(on kettle sink)"
    with pytest.raises(ValueError, match="not an atom"):
        parse_atom("()")
