"""Intention corpora: labelled instructions, the first stage of the pipeline (instruction -> objective).

Two sources, one shape (:class:`Corpus` of :class:`Sample`):

- VEIL-500 (the Tell-Me-Dave corpus, Misra et al. 2014), read from a copy the user names: its
  ``data.xml`` (or the folder holding it), given as ``--corpus PATH`` or ``$HYBRID_VEIL500``. hybrid
  ships none of it: the corpus belongs to Cornell University and carries no redistribution licence.
- hybrid's own corpus for the kitchen domain's objectives (``hybrid/intent/data/kitchen.toml``),
  used when no corpus is given; :func:`load_corpus` then says so in ``Corpus.notice``.

A path that cannot be read raises :class:`~hybrid.errors.InputFileError`; a file that is not the
corpus it claims to be raises :class:`CorpusFormatError` (the same exit code, 3) with its line.
"""

from __future__ import annotations

import os
import re
import tomllib
import xml.parsers.expat
from collections import Counter
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from hybrid.errors import InputFileError, Location

ENVIRONMENT_VARIABLE = "HYBRID_VEIL500"
BUILTIN_NAME = "kitchen (built-in)"
# VEIL-500's README: "tested on environment 9 and 10 of the kitchen and living room", trained on the rest
TEST_ENVIRONMENTS = (9, 10)

_KITCHEN = re.compile(r"kitchen_scenario_environment_number_?(\d+)$")
_LIVING_ROOM = re.compile(r"living_room_scenario_environment_number_?(\d+)$")


class CorpusFormatError(InputFileError):
    """A corpus file that is not in the format it should be: malformed XML, a <point> without its
    text or objective, a built-in corpus table without instructions."""

    kind = "corpus-format"


@dataclass(frozen=True)
class Sample:
    """One labelled instruction.

    ``segments`` are the text's chunks (VEIL-500 splits them with `` | ``), ``actions`` the
    annotated action sequence as tuples of words (empty for the built-in corpus); ``room`` and
    ``environment`` say which scene it was given in (VEIL-500's environment file number, 1..10).
    """

    text: str
    objective: str
    segments: tuple[str, ...] = ()
    actions: tuple[tuple[str, ...], ...] = ()
    room: str | None = None
    environment: int | None = None
    line: int | None = None


@dataclass(frozen=True)
class Corpus:
    """Samples in file order, where they came from, and a notice for the user (or None)."""

    name: str
    source: str
    samples: tuple[Sample, ...]
    notice: str | None = None
    counts: dict[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "counts", dict(Counter(sample.objective for sample in self.samples)))

    @property
    def labels(self) -> tuple[str, ...]:
        """The objectives, sorted (the classifiers' class order)."""
        return tuple(sorted(self.counts))

    @property
    def texts(self) -> list[str]:
        return [sample.text for sample in self.samples]

    @property
    def objectives(self) -> list[str]:
        return [sample.objective for sample in self.samples]

    def environment_split(self) -> tuple[list[int], list[int]]:
        """VEIL-500's own split: sample indices trained on (environments 1-8 of each room) and tested
        on (environments 9 and 10). A corpus without environments has no such split."""
        if any(sample.environment is None for sample in self.samples):
            raise InputFileError(
                f"corpus {self.name} has no environment ids, so it has no environment split",
                hint="the environment split needs VEIL-500 (--corpus PATH or $HYBRID_VEIL500)",
            )
        train = [i for i, s in enumerate(self.samples) if s.environment not in TEST_ENVIRONMENTS]
        test = [i for i, s in enumerate(self.samples) if s.environment in TEST_ENVIRONMENTS]
        return train, test


def environment_number(environment_id: str) -> tuple[str, int] | None:
    """VEIL-500's environment id -> (room, the number of its file under Environments/).

    ``kitchen_scenario_environment_number_N`` is ``kitchen/kitchenN.xml``;
    ``living_room_scenario_environment_numberK`` is ``livingRoom/livingRoom{10-K}.xml``.
    """
    text = environment_id.strip()
    if match := _KITCHEN.match(text):
        return "kitchen", int(match.group(1))
    if match := _LIVING_ROOM.match(text):
        return "living_room", 10 - int(match.group(1))
    return None


def load_corpus(path: str | Path | None = None) -> Corpus:
    """The corpus the user asked for: ``path``, else ``$HYBRID_VEIL500``, else the built-in one
    (with a notice saying so)."""
    if path is None:
        path = os.environ.get(ENVIRONMENT_VARIABLE) or None
    if path is None:
        corpus = builtin_corpus()
        notice = (
            f"no corpus given (--corpus PATH or ${ENVIRONMENT_VARIABLE}): using hybrid's built-in kitchen corpus "
            f"({len(corpus.samples)} instructions, {len(corpus.labels)} objectives)"
        )
        return Corpus(corpus.name, corpus.source, corpus.samples, notice)
    return read_veil500(path)


def read_veil500(path: str | Path) -> Corpus:
    """VEIL-500's data.xml, or a folder that holds it."""
    p = Path(path)
    if p.is_dir():
        p = p / "data.xml"
    hint = "give VEIL-500's data.xml or its folder (--corpus PATH or $HYBRID_VEIL500)"
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise InputFileError(f"corpus file not found: {p}", location=Location(str(p)), hint=hint) from None
    except OSError as error:
        raise InputFileError(
            f"cannot read corpus file {p}: {error.strerror or error}", location=Location(str(p)), hint=hint
        ) from None
    return parse_veil500(data, str(p))


def parse_veil500(data: bytes | str, source: str = "<string>") -> Corpus:
    """VEIL-500's XML text -> Corpus; each sample remembers the line of its <point>."""
    reader = _VeilReader(source)
    parser = xml.parsers.expat.ParserCreate()
    parser.StartElementHandler = lambda name, _attrs: reader.start(name, parser.CurrentLineNumber)
    parser.EndElementHandler = lambda name: reader.end(name, parser.CurrentLineNumber)
    parser.CharacterDataHandler = reader.characters
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as error:
        raise CorpusFormatError(
            f"malformed XML: {xml.parsers.expat.ErrorString(error.code)}",
            location=Location(source, error.lineno, error.offset + 1),
            hint="VEIL-500's data.xml is <root> with one <point> (text, environment, objective, action_sequence) per sample",
        ) from None
    if not reader.samples:
        raise CorpusFormatError(
            "no <point> samples in the corpus file",
            location=Location(source),
            hint="is this VEIL-500's data.xml?",
        )
    return Corpus("VEIL-500", source, tuple(reader.samples))


class _VeilReader:
    """expat callbacks that collect one Sample per <point>."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.samples: list[Sample] = []
        self.point: dict[str, str] | None = None
        self.point_line = 0
        self.actions: list[tuple[str, ...]] = []
        self.text: list[str] = []

    def start(self, name: str, line: int) -> None:
        self.text = []
        if name == "point":
            self.point, self.point_line, self.actions = {}, line, []

    def characters(self, data: str) -> None:
        self.text.append(data)

    def end(self, name: str, line: int) -> None:
        value = "".join(self.text).strip()
        self.text = []
        if self.point is None:
            return
        if name in ("text", "environment", "objective"):
            self.point[name] = value
        elif name == "action" and value:
            self.actions.append(tuple(value.split()))
        elif name == "point":
            self.samples.append(self._sample())
            self.point = None

    def _sample(self) -> Sample:
        point = self.point or {}
        location = Location(self.source, self.point_line)
        for tag in ("text", "objective"):
            if not point.get(tag):
                raise CorpusFormatError(
                    f"<point> without <{tag}>",
                    location=location,
                    hint="each <point> needs a non-empty <text> and <objective>",
                )
        room, number = None, None
        if environment := point.get("environment"):
            parsed = environment_number(environment)
            if parsed is None:
                raise CorpusFormatError(
                    f"unknown environment id {environment!r}",
                    location=location,
                    hint="VEIL-500 ids look like kitchen_scenario_environment_number_3 or "
                    "living_room_scenario_environment_number4",
                )
            room, number = parsed
        text = point["text"]
        segments = tuple(part.strip() for part in text.split("|") if part.strip())
        return Sample(
            text=" ".join(segments),
            objective=point["objective"],
            segments=segments,
            actions=tuple(self.actions),
            room=room,
            environment=number,
            line=self.point_line,
        )


def builtin_corpus() -> Corpus:
    """hybrid's own kitchen corpus (hybrid/intent/data/kitchen.toml)."""
    resource = resources.files("hybrid.intent").joinpath("data/kitchen.toml")
    return parse_builtin(resource.read_text(encoding="utf-8"), "hybrid/intent/data/kitchen.toml")


def parse_builtin(text: str, source: str) -> Corpus:
    """A TOML corpus: one table per objective with a list of ``instructions``."""
    try:
        tables = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise CorpusFormatError(f"malformed TOML: {error}", location=Location(source)) from None
    samples = []
    for objective, table in tables.items():
        instructions = table.get("instructions") if isinstance(table, dict) else None
        if not isinstance(instructions, list) or not all(
            isinstance(x, str) and x.strip() for x in instructions
        ):
            raise CorpusFormatError(
                f"objective {objective!r} needs a list of non-empty `instructions` strings",
                location=Location(source),
            )
        samples.extend(
            Sample(text=x.strip(), objective=objective, segments=(x.strip(),)) for x in instructions
        )
    if not samples:
        raise CorpusFormatError("the corpus has no objectives", location=Location(source))
    return Corpus(BUILTIN_NAME, source, tuple(samples))
