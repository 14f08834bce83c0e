"""Intention detection: corpora (VEIL-500 from ../shared, the built-in kitchen corpus), features,
classifiers, cross-validation and the `hybrid intent` commands."""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from hybrid.errors import InputFileError
from hybrid.intent.corpora import (
    BUILTIN_NAME,
    ENVIRONMENT_VARIABLE,
    Corpus,
    CorpusFormatError,
    Sample,
    builtin_corpus,
    environment_number,
    load_corpus,
    parse_builtin,
    parse_veil500,
    read_veil500,
)
from hybrid.intent.evaluate import (
    accuracy,
    confusion,
    cross_validate,
    macro_f1,
    room_objectives,
    scope_cross_validate,
)
from hybrid.intent.features import Vocabulary, stem, tokenize
from hybrid.intent.folds import grouped_folds, stratified_folds, text_key
from hybrid.intent.models import (
    TEMPERATURES,
    AveragedModels,
    BagOfWordsNetwork,
    CalibratedEnsemble,
    NestedChoice,
    NetworkConfig,
    TfidfCharacters,
    predict,
)
from hybrid.intent.scope import FUNCTION_WORDS, ScopeGate, calibrate
from hybrid.registry import INTENT_MODELS, intent_models
from tests.conftest import DOMAINS, ROOT, VEIL

needs_veil = pytest.mark.skipif(
    not (VEIL / "data.xml").is_file(), reason=f"VEIL-500 not found at {VEIL} (../shared/data/veil500)"
)

SMALL = b"""<root>
<point>
<text>Fill the kettle  | and boil it  | .</text>
<environment>kitchen_scenario_environment_number_9</environment>
<objective> Boiling Water</objective>
<action_sequence>
<action>moveto Kettle</action>
<change_of_alignment/>
<action>keep Kettle On StoveFire_2</action>
</action_sequence>
</point>
<point>
<text>Turn on the TV</text>
<environment>living_room_scenario_environment_number1</environment>
<objective>Prepare Room for Movie Night</objective>
<action_sequence></action_sequence>
</point>
</root>
"""


# -- corpora ------------------------------------------------------------------------------------


def test_veil500_reader_keeps_segments_actions_environments_and_lines():
    corpus = parse_veil500(SMALL, "small.xml")
    first, second = corpus.samples
    assert first.text == "Fill the kettle and boil it ."
    assert first.segments == ("Fill the kettle", "and boil it", ".")
    assert first.objective == "Boiling Water"  # the leading space of the tag text is dropped
    assert first.actions == (("moveto", "Kettle"), ("keep", "Kettle", "On", "StoveFire_2"))
    assert (first.room, first.environment, first.line) == ("kitchen", 9, 2)
    # living_room ...numberK is the file livingRoom{10-K}.xml
    assert (second.room, second.environment, second.line) == ("living_room", 9, 12)
    assert corpus.labels == ("Boiling Water", "Prepare Room for Movie Night")
    assert corpus.environment_split() == ([], [0, 1])


def test_environment_ids():
    assert environment_number("kitchen_scenario_environment_number_10") == ("kitchen", 10)
    assert environment_number("living_room_scenario_environment_number0") == ("living_room", 10)
    assert environment_number("garage_3") is None


def test_malformed_xml_names_file_and_line():
    broken = SMALL.replace(b"</text>\n<environment>kitchen", b"\n<environment>kitchen", 1)
    with pytest.raises(CorpusFormatError, match=r"^small\.xml:\d+:\d+: malformed XML") as info:
        parse_veil500(broken, "small.xml")
    assert info.value.exit_code == 3 and info.value.hint


def test_point_without_objective_names_its_line():
    broken = SMALL.replace(b"<objective>Prepare Room for Movie Night</objective>", b"")
    with pytest.raises(CorpusFormatError, match=r"^small\.xml:12: <point> without <objective>"):
        parse_veil500(broken, "small.xml")


def test_unknown_environment_and_empty_file():
    with pytest.raises(CorpusFormatError, match=r"small\.xml:2: unknown environment id 'garage'"):
        parse_veil500(SMALL.replace(b"kitchen_scenario_environment_number_9", b"garage"), "small.xml")
    with pytest.raises(CorpusFormatError, match="no <point> samples"):
        parse_veil500(b"<root></root>", "empty.xml")


def test_wrong_path(tmp_path):
    with pytest.raises(InputFileError, match="corpus file not found") as info:
        read_veil500(tmp_path / "nowhere.xml")
    assert "--corpus" in info.value.hint
    with pytest.raises(InputFileError, match=r"data\.xml"):
        read_veil500(tmp_path)  # a folder without data.xml


def test_path_environment_variable_and_builtin_notice(tmp_path, monkeypatch):
    (tmp_path / "data.xml").write_bytes(SMALL)
    monkeypatch.setenv(ENVIRONMENT_VARIABLE, str(tmp_path))
    assert load_corpus().name == "VEIL-500" and load_corpus().notice is None
    monkeypatch.delenv(ENVIRONMENT_VARIABLE)
    corpus = load_corpus()
    assert corpus.name == BUILTIN_NAME
    assert "built-in kitchen corpus" in corpus.notice and "--corpus" in corpus.notice
    assert load_corpus(tmp_path / "data.xml").name == "VEIL-500"


def test_builtin_corpus_covers_the_kitchen_objectives():
    corpus = builtin_corpus()
    objectives = tomllib.loads((DOMAINS / "kitchen" / "objectives.toml").read_text())
    wanted = {"boil-water", "make-ramen", "make-affogato", "clean-kitchen", "make-breakfast"}
    assert set(corpus.labels) == wanted <= set(objectives)
    assert min(corpus.counts.values()) >= 25
    assert len(set(corpus.texts)) == len(corpus.texts)  # no instruction twice
    lengths = [len(tokenize(text)) for text in corpus.texts]
    assert min(lengths) <= 2 and max(lengths) >= 15  # telegraphic and long requests
    with pytest.raises(InputFileError, match="environment split"):
        corpus.environment_split()


def test_builtin_corpus_is_package_data():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "data/*.toml" in pyproject["tool"]["setuptools"]["package-data"]["hybrid.intent"]


def test_builtin_format_errors():
    with pytest.raises(CorpusFormatError, match="'boil' needs a list"):
        parse_builtin("[boil]\ninstructions = 'boil water'\n", "k.toml")
    with pytest.raises(CorpusFormatError, match="malformed TOML"):
        parse_builtin("[boil\n", "k.toml")


@needs_veil
def test_veil500_copy():
    corpus = read_veil500(VEIL)
    assert len(corpus.samples) == 448 and len(corpus.labels) == 10
    assert corpus.counts["Boiling Water"] == 57 and corpus.counts["Prepare Room for Party"] == 30
    train, test = corpus.environment_split()
    assert (len(train), len(test)) == (360, 88)
    assert all(sample.actions for sample in corpus.samples[:20])


# -- features -----------------------------------------------------------------------------------


def test_tokenize():
    assert tokenize("Fill the Kettle, | then boil it's water  for 10minutes.") == [
        "fill",
        "the",
        "kettle",
        "then",
        "boil",
        "it's",
        "water",
        "for",
        "10minutes",
    ]


def test_binary_bag_of_words_over_the_training_vocabulary():
    vocabulary = Vocabulary.fit(["boil the water", "boil boil the kettle", "make ramen"])
    assert vocabulary.words == ("boil", "kettle", "make", "ramen", "the", "water")
    matrix = vocabulary.transform(["boil boil the unknown", "zebra"])
    assert matrix.dtype == np.float32
    assert matrix.tolist() == [[1, 0, 0, 0, 1, 0], [0, 0, 0, 0, 0, 0]]  # binary, new words ignored
    assert vocabulary.known("The zebra boils the kettle") == ["the", "kettle"]
    assert Vocabulary.fit(["a b", "a c"], min_count=2).words == ("a",)


# -- models -------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def kitchen():
    return builtin_corpus()


@pytest.fixture(scope="module")
def fitted(kitchen):
    """Each model, trained once on the built-in corpus (the networks for at most 80 epochs: fast)."""
    from baselines.intent import Perceptron

    models = {name: factory() for name, factory in INTENT_MODELS.items()}
    models["mlp"] = BagOfWordsNetwork(NetworkConfig(max_epochs=80))
    models["perceptron"] = Perceptron(NetworkConfig(hidden=0, max_epochs=80))
    return {name: model.fit(kitchen.texts, kitchen.objectives, seed=0) for name, model in models.items()}


@pytest.mark.parametrize("name", list(INTENT_MODELS))
def test_every_model_fits_and_gives_probabilities(name, kitchen, fitted):
    model = fitted[name]
    assert model.labels == kitchen.labels
    probabilities = model.predict_proba(["boil some water", "make me ramen", "zzz"])
    assert probabilities.shape == (3, len(kitchen.labels))
    assert np.allclose(probabilities.sum(axis=1), 1.0) and (probabilities >= 0).all()
    training = accuracy(kitchen.objectives, predict(model, kitchen.texts))
    assert training >= (0.2 if name == "majority" else 0.8), training


@pytest.mark.parametrize("name", ["mlp", "perceptron", "keyword", "tfidf"])
def test_models_understand_unseen_requests(name, fitted):
    model = fitted[name]
    requests = {
        "please boil the water in the kettle": "boil-water",
        "cook ramen noodles": "make-ramen",
        "pour the coffee over the ice cream": "make-affogato",
        "throw the rubbish in the bin": "clean-kitchen",
        "cereal and milk for breakfast": "make-breakfast",
    }
    assert predict(model, list(requests)) == list(requests.values())


def test_stem():
    words = ["boiling", "filled", "dishes", "boxes", "cups", "plates", "glass", "is", "bus"]
    assert [stem(word) for word in words] == [
        "boil",
        "fill",
        "dish",
        "box",
        "cup",
        "plate",
        "glass",
        "is",
        "bus",
    ]


@pytest.mark.parametrize(
    "options",
    [
        {"word_range": (1, 2)},
        {"word_range": (1, 2), "stems": True},
        {"classifier": "logistic", "C": 10.0},
        {"char_range": (3, 6), "analyzer": "char", "class_weight": "balanced"},
        {"latent": 20, "latent_weight": 0.5},
    ],
)
def test_tfidf_variants_fit_and_understand_unseen_requests(kitchen, options):
    model = TfidfCharacters(**options).fit(kitchen.texts, kitchen.objectives, seed=0)
    assert model.labels == kitchen.labels
    probabilities = model.predict_proba(["cook ramen noodles", "throw the rubbish in the bin"])
    assert np.allclose(probabilities.sum(axis=1), 1.0)
    assert predict(model, ["cook ramen noodles", "throw the rubbish in the bin"]) == [
        "make-ramen",
        "clean-kitchen",
    ]
    with_words = TfidfCharacters(word_range=(1, 1)).fit(["boil water", "make ramen"], ["a", "b"])
    names = with_words.pipeline[0].transformer_list[1][1].get_feature_names_out().tolist()
    assert names == ["boil", "make", "ramen", "water"]  # the word features are the tokeniser's words
    with pytest.raises(ValueError, match="unknown classifier"):
        TfidfCharacters(classifier="forest").fit(["a b", "c d"], ["x", "y"])


def test_latent_features_are_seeded_and_sit_beside_the_characters(kitchen):
    def fit(seed: int) -> TfidfCharacters:
        return TfidfCharacters(latent=10, latent_weight=2.0).fit(kitchen.texts, kitchen.objectives, seed=seed)

    model = fit(3)
    assert np.array_equal(model.predict_proba(["boil water"]), fit(3).predict_proba(["boil water"]))
    characters, latent = (part for _, part in model.pipeline[0].transformer_list)
    vectors = latent.transform(["boil the water", "make ramen"])
    assert vectors.shape == (2, 10)
    assert np.allclose(np.linalg.norm(vectors, axis=1), 2.0)  # normalised, then weighted
    assert model.pipeline[0].transform(["boil water"]).shape[1] == len(characters.vocabulary_) + 10


def test_averaged_models_mean_their_members_probabilities(kitchen):
    members = [lambda: TfidfCharacters(), lambda: INTENT_MODELS["keyword"]()]
    averaged = AveragedModels(members, weights=[3.0, 1.0]).fit(kitchen.texts, kitchen.objectives, seed=1)
    tfidf, keyword = averaged.members
    texts = ["boil some water", "cereal and milk"]
    expected = (3 * tfidf.predict_proba(texts) + keyword.predict_proba(texts)) / 4
    assert np.allclose(averaged.predict_proba(texts), expected) and averaged.labels == kitchen.labels


def test_nested_choice_picks_on_the_training_texts_alone(kitchen):
    """The candidate with the best inner grouped-CV accuracy is chosen and refitted on all the
    texts given; the majority floor never wins against a real model; the same seed, the same choice."""
    candidates = {"majority": INTENT_MODELS["majority"], "tfidf": INTENT_MODELS["tfidf"]}
    choice = NestedChoice(candidates, folds=4).fit(kitchen.texts, kitchen.objectives, seed=0)
    assert choice.chosen == "tfidf" and set(choice.inner_accuracy) == {"majority", "tfidf"}
    assert choice.inner_accuracy["tfidf"] > 0.9 > 0.3 > choice.inner_accuracy["majority"]
    assert predict(choice, ["cook ramen noodles"]) == ["make-ramen"] and choice.labels == kitchen.labels
    again = NestedChoice(candidates, folds=4).fit(kitchen.texts, kitchen.objectives, seed=0)
    assert again.inner_accuracy == choice.inner_accuracy
    tie = NestedChoice({"first": INTENT_MODELS["tfidf"], "second": INTENT_MODELS["tfidf"]}, folds=3)
    assert tie.fit(kitchen.texts, kitchen.objectives, seed=0).chosen == "first"  # ties: the first named


def test_calibrated_ensemble_fits_its_temperatures_and_weights_on_the_training_texts(kitchen):
    """Each member's temperature is one of the grid's, the weights a point of the simplex grid,
    chosen by inner grouped-CV log-loss: the majority floor gets no weight beside a real model; a
    single member pooled at weight 1 ranks as the member does; the same seed, the same fit."""
    from hybrid.intent.models import weight_grid

    members = {"tfidf": INTENT_MODELS["tfidf"], "majority": INTENT_MODELS["majority"]}
    pooled = CalibratedEnsemble(members, folds=4).fit(kitchen.texts, kitchen.objectives, seed=0)
    assert all(t in TEMPERATURES for t in pooled.temperatures) and len(pooled.temperatures) == 2
    assert pooled.weights in weight_grid(2) and pooled.weights[0] > pooled.weights[1]
    assert np.isfinite(pooled.inner_log_loss) and pooled.labels == kitchen.labels
    texts = ["boil some water", "cook ramen noodles", "wipe the counters"]
    probabilities = pooled.predict_proba(texts)
    assert np.allclose(probabilities.sum(axis=1), 1.0)
    assert predict(pooled, texts) == ["boil-water", "make-ramen", "clean-kitchen"]
    again = CalibratedEnsemble(members, folds=4).fit(kitchen.texts, kitchen.objectives, seed=0)
    assert again.weights == pooled.weights and np.array_equal(again.predict_proba(texts), probabilities)
    alone = CalibratedEnsemble({"tfidf": INTENT_MODELS["tfidf"]}, folds=4).fit(
        kitchen.texts, kitchen.objectives, seed=0
    )
    assert alone.weights == (1.0,)
    member = alone.members[0].predict_proba(texts)
    assert np.array_equal(np.argsort(alone.predict_proba(texts), axis=1), np.argsort(member, axis=1))
    assert len(weight_grid(3)) == 66 and all(abs(sum(w) - 1) < 1e-9 for w in weight_grid(3))


def test_mlp_is_the_papers_network(fitted):
    import torch

    model = fitted["mlp"]
    layers = [type(layer) for layer in model.network]
    assert layers == [torch.nn.Linear, torch.nn.ReLU, torch.nn.Dropout, torch.nn.Linear]
    assert model.network[0].out_features == 50 and model.network[2].p == 0.2
    assert model.config.validation_fraction == 0.05
    assert 1 <= model.history["best_epoch"] <= model.history["epochs"] <= model.config.max_epochs


def test_mlp_same_seed_same_network_and_global_state_untouched(kitchen):
    import torch

    config = NetworkConfig(max_epochs=15)
    before = torch.random.get_rng_state()
    first = BagOfWordsNetwork(config).fit(kitchen.texts, kitchen.objectives, seed=3)
    assert torch.equal(torch.random.get_rng_state(), before)
    second = BagOfWordsNetwork(config).fit(kitchen.texts, kitchen.objectives, seed=3)
    other = BagOfWordsNetwork(config).fit(kitchen.texts, kitchen.objectives, seed=4)
    texts = ["boil water", "clean up"]
    assert np.array_equal(first.predict_proba(texts), second.predict_proba(texts))
    assert not np.array_equal(first.predict_proba(texts), other.predict_proba(texts))


def test_perceptron_has_no_hidden_layer(fitted):
    import torch

    model = fitted["perceptron"]
    assert [type(layer) for layer in model.network] == [torch.nn.Dropout, torch.nn.Linear]


def test_majority_and_keyword_baselines():
    from baselines.intent import KeywordBaseline, MajorityClass

    texts = ["boil water", "boil the kettle", "boil it", "make ramen", "ramen now"]
    labels = ["boil", "boil", "boil", "ramen", "ramen"]
    assert predict(MajorityClass().fit(texts, labels), ["make ramen"]) == ["boil"]
    keyword = KeywordBaseline().fit(texts, labels)
    assert set(keyword.keywords) == {"boil", "ramen"}  # words in >= 2 samples, pointing one way
    assert predict(keyword, ["ramen please", "boil", "nothing known"]) == ["ramen", "boil", "boil"]


def test_classifier_saves_weights_only_and_loads(kitchen, fitted, tmp_path):
    model = fitted["mlp"]
    weights, meta = model.save(tmp_path / "clf.pt", {"corpus": kitchen.name})
    data = json.loads(meta.read_text())
    assert data["labels"] == list(kitchen.labels) and data["vocabulary"] == list(model.vocabulary.words)
    assert data["corpus"] == kitchen.name
    import torch

    assert set(torch.load(weights, weights_only=True)) == set(model.network.state_dict())
    loaded = BagOfWordsNetwork.load(weights)
    texts = ["boil water please", "tidy the kitchen"]
    assert np.allclose(loaded.predict_proba(texts), model.predict_proba(texts))
    assert BagOfWordsNetwork.load(meta).labels == model.labels
    with pytest.raises(InputFileError, match="classifier not found"):
        BagOfWordsNetwork.load(tmp_path / "missing.pt")
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(InputFileError, match="not a hybrid intent classifier"):
        BagOfWordsNetwork.load(tmp_path / "bad.json")


# -- cross-validation ---------------------------------------------------------------------------


def test_stratified_folds_partition_and_balance(kitchen):
    folds = stratified_folds(kitchen.objectives, 5, seed=0)
    assert sorted(i for fold in folds for i in fold) == list(range(len(kitchen.samples)))
    for label in kitchen.labels:
        per_fold = [sum(kitchen.objectives[i] == label for i in fold) for fold in folds]
        assert max(per_fold) - min(per_fold) <= 1
    assert max(map(len, folds)) - min(map(len, folds)) <= 1
    assert folds == stratified_folds(kitchen.objectives, 5, seed=0)
    assert folds != stratified_folds(kitchen.objectives, 5, seed=1)


def test_grouped_folds_keep_each_text_in_one_fold(kitchen):
    texts = [*kitchen.texts, *kitchen.texts[:30], "Boil  the WATER!", "boil the water"]
    labels = [*kitchen.objectives, *kitchen.objectives[:30], "boil-water", "boil-water"]
    folds = grouped_folds(labels, texts, 5, seed=3)
    assert sorted(i for fold in folds for i in fold) == list(range(len(texts)))
    keys = [{text_key(texts[i]) for i in fold} for fold in folds]
    assert all(not (a & b) for j, a in enumerate(keys) for b in keys[j + 1 :])
    assert text_key("Boil  the WATER!") == text_key("boil the water")
    for label in set(labels):  # stratified: each objective spread evenly, within a group's size
        per_fold = [sum(labels[i] == label for i in fold) for fold in folds]
        assert max(per_fold) - min(per_fold) <= 3, (label, per_fold)
    assert folds == grouped_folds(labels, texts, 5, seed=3) != grouped_folds(labels, texts, 5, seed=4)


@needs_veil
def test_veil500_grouped_folds_hold_no_text_in_training_and_test():
    corpus = read_veil500(VEIL)
    keys = [text_key(text) for text in corpus.texts]
    assert len(keys) - len(set(keys)) >= 100  # 83 texts more than once, as written; more once normalised

    def shared(folds: list[list[int]]) -> int:
        """Test samples whose text is in their training folds too."""
        count = 0
        for fold in folds:
            rest = {keys[i] for i in range(len(keys)) if i not in set(fold)}
            count += sum(keys[i] in rest for i in fold)
        return count

    assert shared(stratified_folds(corpus.objectives, 5, 0)) > 100  # the issue counted 167
    grouped = grouped_folds(corpus.objectives, corpus.texts, 5, 0)
    assert shared(grouped) == 0
    assert all(set(corpus.labels) == {corpus.objectives[i] for i in fold} for fold in grouped)


# -- the scope gate -----------------------------------------------------------------------------


def test_scope_gate_cues_function_words_typos_and_saving(kitchen):
    gate = ScopeGate().fit(kitchen.texts, kitchen.objectives, seed=0)
    assert {"kettle", "ramen", "cereal"} <= set(gate.cues) and not set(gate.cues) & FUNCTION_WORDS
    assert gate.cues["ramen"] == "make-ramen"
    weather = gate.judge("what is the weather tomorrow")
    assert not weather.in_scope and weather.cues == [] and weather.unknown == ["weather", "tomorrow"]
    assert "no word of it points to one" in weather.reason
    typo = gate.judge("plz fil the kettel")
    assert typo.in_scope and "kettle" in typo.cues  # one swap away from a cue
    assert not gate.judge("will it rain").in_scope  # "will" is no typo of "fill": four letters
    assert gate.in_scope(["make brekfast", "make ramn"]) == [True, False]  # "ramn": four letters
    again = ScopeGate.from_dict(json.loads(json.dumps(gate.to_dict())))
    assert again == gate


def test_scope_gate_calibration_counts_no_cue_refusals_first():
    # 100 held-out texts, 1 % may be refused: one without a cue spends the budget, so the least
    # share refuses none of the others
    assert calibrate([0.5] * 99, 0.01, 100) == 0.5
    assert calibrate([0.5] * 97, 0.01, 100) == 0.0
    assert calibrate([0.2, 0.3, *[0.9] * 98], 0.01, 100) == 0.3  # refuses the 0.2 one only
    assert calibrate([0.2, 0.3, *[0.9] * 98], 0.02, 100) == 0.9
    gate = ScopeGate(min_cue_share=0.6)
    gate._learn_words(["boil the kettle", "boil water", "make ramen", "ramen noodles"], ["b", "b", "r", "r"])
    verdict = gate.judge("boil the sea and sky")
    assert not verdict.in_scope and verdict.cue_share == pytest.approx(1 / 3)
    assert "most of its words are new" in verdict.reason


def test_scope_gate_keeps_held_out_kitchen_requests(kitchen):
    scores = scope_cross_validate(kitchen, INTENT_MODELS["keyword"], folds=5, seed=0)
    assert scores.samples == 140 and scores.refused_by_gate <= 0.02
    assert scores.accuracy_refusals_wrong >= scores.accuracy - scores.refused


@needs_veil
def test_scope_gate_keeps_held_out_veil500_instructions():
    scores = scope_cross_validate(read_veil500(VEIL), INTENT_MODELS["keyword"], folds=5, seed=0)
    assert scores.refused_by_gate <= 0.03


def test_metrics():
    truth, guess = ["a", "a", "b", "c"], ["a", "b", "b", "b"]
    assert accuracy(truth, guess) == 0.5
    # F1: a 2/3, b 2/4, c 0
    assert macro_f1(truth, guess, ["a", "b", "c"]) == pytest.approx((2 / 3 + 0.5 + 0) / 3)
    assert confusion(truth, guess, ["a", "b", "c"]).tolist() == [[1, 1, 0], [0, 1, 0], [0, 1, 0]]


def test_cross_validation_summary(kitchen):
    keyword, majority = cross_validate(kitchen, intent_models(["keyword", "majority"]), folds=5, seed=0)
    assert len(keyword.test) == 5 and keyword.confusion.sum() == len(kitchen.samples)
    summary = majority.summary()
    assert summary["test_mean"] == pytest.approx(0.2, abs=0.03)  # five balanced objectives
    assert summary["validation_mean"] is None  # no early-stopping split
    assert keyword.summary()["test_mean"] > 0.6
    assert all(true != guess for true, guess, _ in keyword.confused_pairs())


def test_predict_within_the_allowed_objectives(fitted):
    model = fitted["tfidf"]
    texts = ["please boil the water in the kettle"] * 3
    allowed = [None, {"make-ramen", "make-breakfast"}, {"no-such-objective"}]
    assert predict(model, texts, allowed) == ["boil-water", "make-ramen", "boil-water"]
    assert predict(model, texts) == ["boil-water"] * 3


def test_cross_validation_within_the_room():
    """Each answer among its room's objectives: a room holds what its training samples carry, the
    answer is never worse than the free one (the true objective is among those offered), and the
    room tells apart the texts that two rooms share ("tidy up the mess" cleans either room)."""
    words = {"boil": "boil the kettle", "movie": "start the film", "tidy": "tidy up the mess"}
    rooms = {
        "kitchen": {"boil": "boil", "clean-kitchen": "tidy"},
        "living": {"movie": "movie", "clean-room": "tidy"},
    }
    fillers = ["now", "please", "quickly", "then", "soon", "today"]
    samples = [
        Sample(f"{words[kind]} {filler}", objective, room=room)
        for room, objectives in rooms.items()
        for objective, kind in objectives.items()
        for filler in fillers
    ]
    corpus = Corpus("rooms", "<test>", tuple(samples))
    assert room_objectives(corpus, range(len(samples))) == {
        "kitchen": frozenset({"boil", "clean-kitchen"}),
        "living": frozenset({"movie", "clean-room"}),
    }
    (scores,) = cross_validate(corpus, intent_models(["tfidf"]), folds=3, seed=0)
    assert all(r >= t for r, t in zip(scores.test_within_room, scores.test, strict=True))
    assert np.mean(scores.test) <= 0.75 < np.mean(scores.test_within_room) == 1.0
    (no_rooms,) = cross_validate(builtin_corpus(), intent_models(["keyword"]), folds=5, seed=0)
    assert no_rooms.test_within_room == no_rooms.test  # the built-in corpus has no rooms


@pytest.mark.slow
@needs_veil
def test_veil500_targets():
    """The paper's target on the paper's footing, the MLP at least 89.6 % on ungrouped folds; and,
    on folds grouped by text, the TF-IDF model's floor (seed 0: 87.9 %, 88.1 % within the room)."""
    veil = read_veil500(VEIL)
    (mlp,) = cross_validate(veil, intent_models(["mlp"]), grouped=False)
    assert mlp.summary()["test_mean"] >= 0.896
    (tfidf,) = cross_validate(veil, intent_models(["tfidf"]))
    assert tfidf.summary()["test_mean"] >= 0.87
    assert all(r >= t for r, t in zip(tfidf.test_within_room, tfidf.test, strict=True))


@pytest.mark.slow
@needs_veil
@pytest.mark.xfail(
    strict=True,
    reason="the issue's 93 % on grouped folds is not met (TF-IDF 89.9 % within the room; no candidate of "
    "bench_intent --variants above it, docs/intent.md)",
)
def test_veil500_grouped_target():
    """The issue's target for the stronger model: at least 93 % on folds grouped by text, the
    median over five fold seeds, answers within the instruction's room."""
    veil = read_veil500(VEIL)
    values = [
        cross_validate(veil, intent_models(["tfidf"]), seed=seed)[0].summary()["test_within_room_mean"]
        for seed in range(5)
    ]
    assert float(np.median(values)) >= 0.93


# -- the commands -------------------------------------------------------------------------------


def _run(capsys, *args) -> tuple[int, str, str]:
    from hybrid.cli import main

    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_intent_cv_json_on_the_builtin_corpus(capsys, tmp_path, monkeypatch):
    monkeypatch.delenv(ENVIRONMENT_VARIABLE, raising=False)
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(capsys, "intent", "cv", "--json", "--models", "majority", "--seeds", "3")
    assert code == 0, err
    data = json.loads(out)
    assert not list(tmp_path.iterdir()) and data["figure"] is None  # no figure unless asked
    assert data["grouping"] == "by text" and set(data["ungrouped"]) == {"majority"}
    spread = data["test_over_seeds"]["majority"]["grouped"]
    assert len(spread["values"]) == 3 and spread["q1"] <= spread["median"] <= spread["q3"]
    figure = tmp_path / "fig.png"
    code, out, err = _run(
        capsys,
        "intent",
        "cv",
        "--json",
        "--models",
        "keyword,majority",
        "--folds",
        "3",
        "--figure",
        str(figure),
    )
    assert code == 0, err
    data = json.loads(out)
    assert "built-in kitchen corpus" in err  # the notice
    assert data["unit"] == "fraction" and data["folds"] == 3 and data["corpus"] == BUILTIN_NAME
    assert set(data["models"]) == {"keyword", "majority"} and data["best"] == "keyword"
    assert 0 <= data["models"]["keyword"]["test_mean"] <= 1 and data["models"]["keyword"]["test_std"] >= 0
    assert data["environment_split"] is None  # the built-in corpus has no environments
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_intent_cv_text_with_the_environment_split(capsys, tmp_path):
    corpus = tmp_path / "data.xml"
    points = [
        f"<point><text>{text}</text><environment>kitchen_scenario_environment_number_{env}</environment>"
        f"<objective>{label}</objective></point>"
        for env in range(1, 11)
        for text, label in (("boil the water", "Boiling Water"), ("make ramen", "Making Ramen"))
    ]
    corpus.write_text("<root>" + "".join(points) + "</root>")
    code, out, err = _run(capsys, "intent", "cv", "--corpus", str(corpus), "--models", "keyword")
    assert code == 2 and "only 2 distinct texts" in err  # grouped folds need a text per fold
    points = [
        point.replace("the water", f"the water {i}").replace("ramen<", f"ramen {i}<")
        for i, point in enumerate(points)
    ]
    corpus.write_text("<root>" + "".join(points) + "</root>")
    code, out, err = _run(capsys, "intent", "cv", "--corpus", str(corpus), "--models", "keyword")
    assert code == 0, err
    assert "VEIL-500: 20 samples (20 distinct texts), 2 objectives" in out
    assert "cross-validation grouped by text" in out and "the paper's test accuracy" in out
    assert "train on environments 1-8 (16), test on 9 and 10 (4)" in out
    assert "keyword     100.0 ±  0.0" in out
    lines = [line.strip() for line in out.splitlines()]
    header, keyword = (next(line for line in lines if line.startswith(word)) for word in ("model", "keyword"))
    assert header.rstrip().endswith("within the room")  # the grouped test within the room, as --json has
    assert (
        keyword.rstrip().endswith("100.0 ±  0.0") and "objectives of the instruction's room: kitchen" in out
    )
    code, out, err = _run(capsys, "intent", "cv", "--corpus", str(corpus), "--models", "keyword", "--json")
    data = json.loads(out)
    within = data["models"]["keyword"]["test_within_room_mean"]
    assert data["test_over_seeds"]["keyword"]["grouped_within_room"]["values"] == [within]


def test_intent_train_refuses_an_unwritable_path_before_training(capsys, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    for out in (blocker / "clf.pt", tmp_path):
        code, stdout, err = _run(capsys, "intent", "train", "--out", str(out), "--json")
        assert code == 3 and json.loads(stdout)["error"] == "input-file", err
        assert "cannot write the classifier" in err and "Traceback" not in err
        assert "trained" not in err + stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_intent_command_errors(capsys, tmp_path):
    code, out, err = _run(capsys, "intent", "cv", "--models", "nope", "--json")
    assert code == 2 and json.loads(out)["error"] == "usage" and "choose from mlp" in err
    code, _, err = _run(capsys, "intent", "cv", "--corpus", str(tmp_path / "none.xml"))
    assert code == 3 and "corpus file not found" in err and "Traceback" not in err
    (tmp_path / "bad.xml").write_text("<root><point>\n</root>")
    code, _, err = _run(capsys, "intent", "train", "--corpus", str(tmp_path / "bad.xml"))
    assert code == 3 and "bad.xml:2:" in err and "malformed XML" in err


def test_intent_train_saves_a_default_classifier(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("HYBRID_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv(ENVIRONMENT_VARIABLE, raising=False)
    from hybrid.intent.models import default_classifier_path

    code, out, err = _run(capsys, "intent", "train", "--model", "perceptron", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["weights"] == str(default_classifier_path(BUILTIN_NAME, "perceptron"))
    assert data["corpus"] == BUILTIN_NAME and data["train_accuracy"] > 0.9
    model = BagOfWordsNetwork.load(data["weights"])
    assert model.labels == builtin_corpus().labels
    monkeypatch.setenv("HYBRID_CACHE_DIR", "off")
    code, _, err = _run(capsys, "intent", "train")
    assert code == 2 and "--out" in err


@pytest.mark.parametrize("name", ["intent.json", "intent-variants.json"])
def test_bench_results_hold_no_corpus_text(name):
    """bench/results/intent.json and intent-variants.json may be committed: aggregate numbers and
    objective names only."""
    results = ROOT / "bench" / "results" / name
    if not results.is_file():
        pytest.skip(f"bench/results/{name} not written yet (bench/bench_intent.py)")
    text = results.read_text(encoding="utf-8").lower()
    if (VEIL / "data.xml").is_file():
        corpus = read_veil500(VEIL)
        segments = {s.lower() for sample in corpus.samples for s in sample.segments if len(s) > 25}
        assert not [s for s in segments if s in text]
    assert '"text"' not in text and '"segments"' not in text
