"""``hybrid veil500 import CORPUS OUTDIR``: the 20 rooms as PDDL problems, the 448 sequences as plans.

Reads the user's VEIL-500 folder (``data.xml`` through :mod:`hybrid.intent.corpora`, ``Objects.xml``
and ``Environments/`` through :mod:`hybrid.veil500.rooms`) and writes a folder that is a hybrid
domain folder of its own (nothing of it is ever committed: it is derived from the corpus):

    OUTDIR/domain.pddl            a copy of domains/tellmedave/domain.pddl
    OUTDIR/problems/<room>.pddl   kitchen1..10, livingroom1..10
    OUTDIR/plans/<NNN>.plan       point NNN of data.xml in our action names
    OUTDIR/index.json             every point: objective, room, and each step as the corpus wrote
                                  it beside our action (or why it has none)

:func:`translate` is the action mapping (docs/veil500.md has it as a table): ``keep Kettle On
StoveFire_2`` -> ``(keep kettle stovefire_2 on)``, ``press Tv_1PowerButton`` -> ``(press_button
tv_1powerbutton)``, ``add IceCreamScoop Mug_1`` -> ``(add_scoop spoon_1 mug_1)``, ``pour Mug_1`` ->
``(pour_out mug_1)``; ``wait`` has no action of ours (nothing changes) and is left out.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from hybrid.domains import PACKAGE_DOMAINS
from hybrid.errors import InputFileError, Location
from hybrid.intent.corpora import Sample, read_veil500
from hybrid.veil500.rooms import BUTTON_KINDS, ROOM_FOLDERS, Room, build_room, category, read_catalogue

DOMAIN_FILE = PACKAGE_DOMAINS / "tellmedave" / "domain.pddl"
INDEX = "index.json"
ROOM_NUMBERS = range(1, 11)
CORPUS_HINT = (
    "give the VEIL-500 folder: data.xml, Objects.xml and Environments/kitchen, Environments/livingRoom"
)

PRESS_SCHEMAS = {
    "power_button": "press_button",
    "channel_up_button": "press_channel_up",
    "channel_down_button": "press_channel_down",
    "volume_up_button": "press_volume_up",
    "volume_down_button": "press_volume_down",
    "mute_button": "press_volume_down",
}
RELATIONS = {"on": "on", "in": "in", "inside": "in"}
SAME_NAME = {
    "moveto": "move_to",
    "grasp": "grasp",
    "release": "release",
    "turn": "turn",
    "open": "open",
    "close": "close",
}
TWO_OBJECTS = {
    "pour": "pour",
    "add": "add",
    "scoop": "scoop",
    "squeeze": "squeeze",
    "place": "place",
    "insert": "insert",
}


@dataclass(frozen=True)
class Step:
    """One annotated action: the corpus's words, our action (None: none), and why not."""

    corpus: str
    action: str | None
    note: str | None = None


def translate(words: tuple[str, ...], room: Room) -> Step:
    """A corpus action (its words) in our action names, in this room."""
    text = " ".join(words)
    verb, args = words[0].lower(), [w.lower() for w in words[1:]]
    if verb == "wait":
        return Step(text, None, "wait: no action of ours (nothing changes)")
    if verb == "keep":
        if len(args) != 3:
            return Step(text, None, "keep needs an object, a relation and a place")
        if args[1] not in RELATIONS:
            return Step(text, None, f"keep relation {words[2]!r}: ours are on and in")
        args = [args[0], args[2], RELATIONS[args[1]]]
        objects = args[:2]
        schema = "keep"
    elif verb == "press" and len(args) == 1:
        kind = next((BUTTON_KINDS[k] for k in BUTTON_KINDS if args[0].endswith(k)), None)
        if kind is None:
            return Step(text, None, f"press {words[1]}: not a button")
        schema, objects = PRESS_SCHEMAS[kind], args
    elif verb == "pour" and len(args) == 1:
        schema, objects = "pour_out", args
    elif verb == "add" and len(args) == 2 and args[0] == "icecreamscoop":
        spoons = sorted(name for name in room.items if category(name) == "spoon")
        if not spoons:
            return Step(text, None, f"add IceCreamScoop: no spoon in {room.name}")
        schema, args = "add_scoop", [spoons[0], args[1]]
        objects = args
    elif verb in SAME_NAME and len(args) == 1:
        schema, objects = SAME_NAME[verb], args
    elif verb in TWO_OBJECTS and len(args) == 2:
        schema, objects = TWO_OBJECTS[verb], args
    else:
        return Step(text, None, f"unknown action {verb!r} with {len(args)} argument(s)")
    missing = [name for name in objects if name not in room.names]
    if missing:
        return Step(text, None, f"no object {missing[0]} in {room.name}")
    return Step(text, f"({' '.join([schema, *args])})")


@dataclass(frozen=True)
class ImportedSample:
    id: int  # 1-based, data.xml order
    line: int | None
    objective: str
    room: str  # the problem: kitchen3
    text: str
    steps: tuple[Step, ...]

    @property
    def plan_file(self) -> str:
        return f"plans/{self.id:03d}.plan"


@dataclass(frozen=True)
class Imported:
    """What an import wrote (also read back from OUTDIR/index.json)."""

    folder: Path
    corpus: str
    rooms: dict[str, dict]  # name -> {source, objects, items, relations}
    samples: tuple[ImportedSample, ...]

    def summary(self) -> dict:
        steps = [s for sample in self.samples for s in sample.steps]
        dropped = [s for s in steps if s.action is None]
        return {
            "folder": str(self.folder),
            "corpus": self.corpus,
            "rooms": len(self.rooms),
            "samples": len(self.samples),
            "actions": len(steps),
            "translated": len(steps) - len(dropped),
            "waits": sum(1 for s in dropped if s.corpus.lower().startswith("wait")),
            "untranslated": sum(1 for s in dropped if not s.corpus.lower().startswith("wait")),
        }


def _check_corpus(folder: Path) -> None:
    if not folder.is_dir():
        raise InputFileError(
            f"no such corpus folder: {folder}", location=Location(str(folder)), hint=CORPUS_HINT
        )
    for part in ("data.xml", "Objects.xml", "Environments/kitchen", "Environments/livingRoom"):
        if not (folder / part).exists():
            raise InputFileError(
                f"the corpus folder has no {part}: it is not VEIL-500, or only part of it",
                location=Location(str(folder / part)),
                hint=CORPUS_HINT,
            )
    for room, sub in ROOM_FOLDERS.items():
        missing = [
            f"{sub}{n}.xml"
            for n in ROOM_NUMBERS
            if not (folder / "Environments" / sub / f"{sub}{n}.xml").is_file()
        ]
        if missing:
            raise InputFileError(
                f"the corpus folder lacks {len(missing)} {room} environment file(s): {', '.join(missing)}",
                location=Location(str(folder / "Environments" / sub)),
                hint=CORPUS_HINT,
            )


def load_rooms(corpus: str | Path) -> dict[str, Room]:
    """The 20 rooms of a VEIL-500 folder, by problem name."""
    folder = Path(corpus)
    _check_corpus(folder)
    catalogue = read_catalogue(folder / "Objects.xml")
    rooms = {}
    for room, sub in ROOM_FOLDERS.items():
        for number in ROOM_NUMBERS:
            built = build_room(room, number, folder / "Environments" / sub / f"{sub}{number}.xml", catalogue)
            rooms[built.name] = built
    return rooms


def room_name(sample: Sample) -> str:
    return f"{ROOM_FOLDERS[sample.room].lower()}{sample.environment}"


def import_corpus(corpus: str | Path, outdir: str | Path) -> Imported:
    """Read the corpus and write OUTDIR (see the module docstring)."""
    folder, out = Path(corpus), Path(outdir)
    rooms = load_rooms(folder)
    data = read_veil500(folder / "data.xml")
    samples = []
    for number, sample in enumerate(data.samples, start=1):
        if sample.room is None or sample.environment is None:
            raise InputFileError(
                f"point {number} of data.xml names no environment",
                location=Location(data.source, sample.line),
                hint="every VEIL-500 point names the room it was given in",
            )
        room = rooms[room_name(sample)]
        steps = tuple(translate(words, room) for words in sample.actions)
        samples.append(ImportedSample(number, sample.line, sample.objective, room.name, sample.text, steps))
    if out.exists() and not out.is_dir():
        raise InputFileError(
            f"{out} exists and is not a folder", location=Location(str(out)), hint="name a folder"
        )
    try:
        (out / "problems").mkdir(parents=True, exist_ok=True)
        (out / "plans").mkdir(exist_ok=True)
        (out / "domain.pddl").write_text(DOMAIN_FILE.read_text(encoding="utf-8"), encoding="utf-8")
        for room in rooms.values():
            (out / "problems" / f"{room.name}.pddl").write_text(room.pddl(), encoding="utf-8")
        for sample in samples:
            (out / sample.plan_file).write_text(_plan_text(sample, data.source), encoding="utf-8")
        imported = Imported(
            out,
            str(folder),
            {
                r.name: {
                    "source": r.source,
                    "objects": len(r.objects),
                    "items": len(r.items),
                    "relations": r.relations,
                }
                for r in rooms.values()
            },
            tuple(samples),
        )
        (out / INDEX).write_text(json.dumps(_index(imported), indent=1) + "\n", encoding="utf-8")
    except OSError as error:
        raise InputFileError(
            f"cannot write the import to {out}: {error.strerror or error}",
            location=Location(str(out)),
            hint="name a folder you can write to",
        ) from None
    return imported


def _plan_text(sample: ImportedSample, source: str) -> str:
    lines = [
        f"; VEIL-500 point {sample.id} ({Path(source).name} line {sample.line}): {sample.objective.strip()}, "
        f"problems/{sample.room}.pddl",
        *(f"; {line}".rstrip() for line in sample.text.splitlines() or [""]),
        "; derived from the corpus by `hybrid veil500 import`: do not redistribute",
    ]
    for step in sample.steps:
        lines.append(step.action if step.action else f"; not translated: {step.corpus} ({step.note})")
    return "\n".join(lines) + "\n"


def _index(imported: Imported) -> dict:
    return {
        "corpus": imported.corpus,
        "rooms": imported.rooms,
        "samples": [
            {
                "id": s.id,
                "line": s.line,
                "objective": s.objective.strip(),
                "room": s.room,
                "text": s.text,
                "plan": s.plan_file,
                "steps": [asdict(step) for step in s.steps],
            }
            for s in imported.samples
        ],
    }


def read_import(outdir: str | Path) -> Imported:
    """An import folder back, from its index.json."""
    out = Path(outdir)
    path = out / INDEX
    hint = "give a folder written by `hybrid veil500 import CORPUS OUTDIR`"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        samples = tuple(
            ImportedSample(
                s["id"],
                s["line"],
                s["objective"],
                s["room"],
                s["text"],
                tuple(Step(**step) for step in s["steps"]),
            )
            for s in data["samples"]
        )
        rooms = data["rooms"]
    except FileNotFoundError:
        raise InputFileError(
            f"{out} is not a VEIL-500 import: it has no {INDEX}", location=Location(str(path)), hint=hint
        ) from None
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise InputFileError(
            f"cannot read {path}: {error}", location=Location(str(path)), hint=hint
        ) from None
    for name in rooms:
        if not (out / "problems" / f"{name}.pddl").is_file():
            raise InputFileError(
                f"the import lacks problems/{name}.pddl", location=Location(str(out / "problems")), hint=hint
            )
    return Imported(out, data.get("corpus", ""), rooms, samples)
