"""Intention detection: corpora (VEIL-500 from ../shared, the built-in kitchen corpus), features,
classifiers, cross-validation and the `hybrid intent` commands."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from hybrid.errors import InputFileError
from hybrid.intent.corpora import (
    BUILTIN_NAME,
    ENVIRONMENT_VARIABLE,
    CorpusFormatError,
    builtin_corpus,
    environment_number,
    load_corpus,
    parse_builtin,
    parse_veil500,
    read_veil500,
)
from hybrid.intent.features import Vocabulary, tokenize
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
