"""The pipeline: instruction -> objective -> goal -> agent -> plan -> verdict, and `hybrid run`."""

from __future__ import annotations

import json

import numpy as np
import pytest

import hybrid.pipeline as pipeline
from hybrid.cli import main
from hybrid.compare import compare
from hybrid.intent.corpora import builtin_corpus
from hybrid.intent.models import BagOfWordsNetwork, FrozenNetwork, NetworkConfig, default_classifier_path
from hybrid.learn import TrainConfig
from hybrid.objectives import find_objective, task_for_objective
from hybrid.planning.planner import astar
from tests.conftest import ROOT, VEIL

TINY = TrainConfig(iterations=200)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh cache folder, holding a quickly trained default classifier."""
    monkeypatch.setenv("HYBRID_CACHE_DIR", str(tmp_path / "cache"))
    corpus = builtin_corpus()
    network = BagOfWordsNetwork(NetworkConfig(max_epochs=80)).fit(corpus.texts, corpus.objectives, seed=0)
    from hybrid.intent.models import default_classifier_path

    network.save(default_classifier_path())
    return tmp_path / "cache"


def _run(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_frozen_network_predicts_as_the_torch_one(tmp_path):
    corpus = builtin_corpus()
    network = BagOfWordsNetwork(NetworkConfig(max_epochs=20)).fit(corpus.texts, corpus.objectives, seed=1)
    frozen = FrozenNetwork.from_network(network)
    frozen.save(tmp_path / "clf.npz")
    loaded = FrozenNetwork.load(tmp_path / "clf.npz")
    texts = ["boil water", "make me ramen", "unknown words only"]
    assert np.allclose(loaded.predict_proba(texts), network.predict_proba(texts), atol=1e-5)
    assert loaded.labels == network.labels and loaded.vocabulary == network.vocabulary


def test_default_classifier_is_trained_once_and_frozen(tmp_path, monkeypatch):
    monkeypatch.setenv("HYBRID_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(
        "hybrid.intent.models.NetworkConfig", lambda: NetworkConfig(max_epochs=20)
    )  # the default network, trained briefly
    messages = []
    first = pipeline.load_classifier(notify=messages.append)
    assert len(messages) == 1 and "training the default intention classifier" in messages[0]
    assert (tmp_path / "intent" / "kitchen-built-in-mlp.pt").is_file()
    assert (tmp_path / "intent" / "kitchen-built-in-mlp.npz").is_file()
    second = pipeline.load_classifier(notify=messages.append)
    assert len(messages) == 1  # loaded, not trained again
    assert np.allclose(first.predict_proba(["boil"]), second.predict_proba(["boil"]))


def test_objective_names_and_veil500_labels():
    assert pipeline.objective_for("kitchen", "make-ramen").name == "make-ramen"
    assert pipeline.objective_for("kitchen", "Boiling Water").name == "boil-water"  # the first with it
    with pytest.raises(pipeline.UsageError, match="no objective of domain 'kitchen'"):
        pipeline.objective_for("kitchen", "Prepare Room for Party")


def test_the_objective_is_chosen_among_the_domains_labels():
    corpus = builtin_corpus()
    network = BagOfWordsNetwork(NetworkConfig(max_epochs=20)).fit(corpus.texts, corpus.objectives, seed=0)
    free = pipeline.classify(network, "boil some water")
    assert free.objective == free.scores[0][0]
    others = {label for label in network.labels if label != free.objective}
    narrowed = pipeline.classify(network, "boil some water", others)
    assert narrowed.objective in others and narrowed.objective == next(
        s for s, _ in narrowed.scores if s in others
    )
    assert narrowed.scores == free.scores  # every label's score is still reported
    assert (
        pipeline.classify(network, "boil some water", {"Watching TV"}).objective == free.objective
    )  # none: all open
    veil_labels = ["Boiling Water", "Making Ramen", "Watching TV", "Prepare Room for Party"]
    assert pipeline.domain_labels("kitchen", veil_labels) == {"Boiling Water", "Making Ramen"}
    assert pipeline.domain_labels("kitchen", network.labels) == set(network.labels)


def test_learned_plan_used_when_it_reaches_the_goal(cache, monkeypatch):
    task = task_for_objective(find_objective("kitchen", "boil-water"))
    optimal = list(astar(task).plan)
    names = [task.operators[i].name for i in optimal]
    monkeypatch.setattr(pipeline, "learned_episode", lambda *a: (names, optimal, {"cached": True}))
    result = pipeline.run_pipeline("fill the kettle and boil the water", config=TINY)
    assert (result.objective, result.source, result.fallback) == ("boil-water", "learned", None)
    assert result.plan == names and result.verdict["optimal"] and result.confidence >= 0.5
    assert "(state kettle water)" in result.goal


def test_fallback_to_the_planner_and_agent_cache(cache, monkeypatch):
    result = pipeline.run_pipeline("please boil some water", config=TINY)
    assert result.objective == "boil-water" and result.agent["cached"] is False
    task = task_for_objective(find_objective("kitchen", "boil-water"))
    verdict = compare(task, (result.learned_plan and [_step(task, n) for n in result.learned_plan]) or [])
    if result.source == "planner":
        assert result.fallback in (
            "the learned plan is not valid",
            "the learned plan does not reach the goal",
        )
        assert not (verdict.valid and verdict.reaches_goal)
    else:
        assert verdict.valid and verdict.reaches_goal
    final = compare(task, [_step(task, n) for n in result.plan])
    assert final.valid and final.reaches_goal  # whatever the source, the plan given works

    def no_training(*args, **kwargs):
        raise AssertionError("the cached agent should answer")

    monkeypatch.setattr("hybrid.learn.train", no_training)
    again = pipeline.run_pipeline("boil the kettle", config=TINY)
    assert again.agent["cached"] is True and again.learned_plan == result.learned_plan
    other = pipeline.agent_key(find_objective("kitchen", "boil-water"), TrainConfig(iterations=201))
    assert other != pipeline.agent_key(find_objective("kitchen", "boil-water"), TINY)


def _step(task, name):
    from hybrid.plans import parse_plan_text

    return parse_plan_text(name + "\n", task)[0]


def test_run_json_and_low_confidence(cache, capsys):
    code, out, _ = _run(capsys, "run", "zzz qqq", "--json")
    data = json.loads(out)
    assert code == pipeline.LOW_CONFIDENCE == 13
    from hybrid.errors import EXIT_CODES

    assert "not understood" in EXIT_CODES[13]  # listed by `hybrid exit-codes`
    assert data["understood"] is False and data["known_words"] == [] and len(data["closest"]) == 3
    code, out, _ = _run(capsys, "run", "zzz qqq")
    assert code == 13 and "could not tell" in out and "no word of it" in out
    assert "The closest objectives:" in out


def out_of_scope_requests() -> list[str]:
    """The held-in list (tests/data/out_of_scope.txt): written for this test, never trained on."""
    lines = (ROOT / "tests" / "data" / "out_of_scope.txt").read_text(encoding="utf-8").splitlines()
    return [line.strip() for line in lines if line.strip() and not line.startswith("#")]


def test_out_of_scope_requests_are_refused(tmp_path, monkeypatch):
    """At least 95 of the 100 requests (weather, music, travel, small talk, gibberish) refused by
    the default classifier (trained on the built-in corpus, its scope gate calibrated on it)."""
    monkeypatch.setenv("HYBRID_CACHE_DIR", str(tmp_path))
    model = pipeline.load_classifier()
    requests = out_of_scope_requests()
    assert len(requests) == len(set(requests)) == 100
    refused = [text for text in requests if not pipeline.classify(model, text).confident()]
    assert len(refused) >= 95, sorted(set(requests) - set(refused))
    corpus = builtin_corpus()  # and the corpus's own requests are not refused by the gate
    assert sum(pipeline.classify(model, text).in_scope for text in corpus.texts) >= 0.99 * len(corpus.texts)


def test_a_classifier_saved_without_a_gate(cache, tmp_path, capsys):
    """The default classifier of an older hybrid gets its gate (the built-in corpus's); another
    classifier without one is used without it, with a notice."""
    meta = json.loads(default_classifier_path().with_suffix(".json").read_text())
    assert "scope" not in meta  # the fixture saves none
    messages: list[str] = []
    model = pipeline.load_classifier(notify=messages.append)
    assert model.scope is not None and not messages
    assert "scope" in json.loads(default_classifier_path().with_suffix(".json").read_text())
    corpus = builtin_corpus()
    other = tmp_path / "other.pt"
    BagOfWordsNetwork(NetworkConfig(max_epochs=5)).fit(corpus.texts, corpus.objectives, seed=0).save(other)
    model = pipeline.load_classifier(other, notify=messages.append)
    assert model.scope is None and "holds no scope gate" in messages[0]
    assert pipeline.classify(model, "what is the weather tomorrow").scope is None


def test_run_refuses_out_of_scope_with_exit_13(cache, capsys):
    code, out, _ = _run(capsys, "run", "what is the weather tomorrow", "--json")
    data = json.loads(out)
    assert code == 13 and data["understood"] is False and data["in_scope"] is False
    assert data["known_words"] and data["cues"] == [] and "weather" in data["scope_reason"]
    code, out, _ = _run(capsys, "run", "play some jazz music")
    assert code == 13 and "it is not about any of kitchen's objectives" in out and "jazz" in out


def test_run_story_and_json_keys(cache, capsys):
    code, out, err = _run(capsys, "run", "make me a bowl of ramen", "--iterations", "200", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert {"objective", "confidence", "plan", "source", "verdict"} <= set(data)
    assert data["objective"] == "make-ramen" and data["source"] in ("learned", "planner") and data["plan"]
    code, out, err = _run(capsys, "run", "make me a bowl of ramen", "--iterations", "200")
    assert code == 0, err
    assert "that is make-ramen" in out and "An agent trained for it before answers" in out
    if data["source"] == "planner":
        assert (
            "Its plan cannot be used: the learned plan" in out and "the planner's optimal plan instead" in out
        )
        failure = data["verdict"]["first_failure"]
        if failure:
            assert f"step {failure['step']} {failure['action']} does not apply" in out
    else:
        assert "Its plan reaches the goal" in out
    code, _, err = _run(capsys, "run", "boil water", "--threshold", "2")
    assert code == 2 and "--threshold" in err


@pytest.mark.skipif(
    not (VEIL / "data.xml").is_file(), reason=f"VEIL-500 not found at {VEIL} (../shared/data/veil500)"
)
def test_a_veil500_classifier_names_kitchen_objectives_through_their_veil500_keys(cache, capsys, monkeypatch):
    weights = cache / "veil.pt"
    code, _, err = _run(capsys, "intent", "train", "--corpus", str(VEIL), "--out", str(weights))
    assert code == 0, err
    monkeypatch.setattr(pipeline, "learned_episode", lambda *a: ([], [], {"cached": True}))
    result = pipeline.run_pipeline(
        "take the kettle, fill it with water from the sink and boil it on the stove", classifier=weights
    )
    assert result.understood and result.objective == "boil-water" and result.closest[0][0] == "Boiling Water"
    assert result.source == "planner" and result.fallback == "the learned plan does not reach the goal"


def test_a_domain_without_objectives_or_a_classifier_of_another_domain_is_said_so(cache, capsys):
    """`hybrid run --domain D` where D has no objectives.toml: exit 2 naming the cause, not an
    instruction "not understood"; where the classifier's best reading is another domain's objective
    (the built-in kitchen classifier on tellmedave), the story says so beside exit 13."""
    code, out, err = _run(capsys, "run", "boil some water", "--domain", "blocksworld")
    assert code == 2 and "domain 'blocksworld' has no objectives" in err and "Traceback" not in err
    assert "kitchen, tellmedave" in err
    code, out, _ = _run(capsys, "run", "boil some water", "--domain", "tellmedave")
    assert code == 13
    assert "boil-water, the classifier's best reading, is no objective of tellmedave" in out
    with pytest.raises(pipeline.UsageError, match="knows none of tellmedave's objectives"):
        pipeline.refuse_foreign_classifier("tellmedave", "other.pt")
