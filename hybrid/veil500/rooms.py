"""VEIL-500's rooms: an environment file (objects, positions, states) -> a tellmedave PDDL problem.

The first stage of ``hybrid veil500 import``. An environment file lists objects with a position, a
rotation and some states, but no relations; this module reads it with the corpus's ``Objects.xml``
(what each category of object affords, and its default states) and says, in
``domains/tellmedave``'s terms, what the room's objects are and how they stand:

- items are the graspable objects (``IsGraspable``); holders are the ``IsPlaceableOn`` /
  ``IsPlaceableIn`` objects (``supports``);
- the initial ``on`` / ``in`` facts follow the original simulator's rule (NOTICE.md of the corpus):
  a graspable object is on (or in) the nearest object that can hold it when their planar distance
  is under 25, with the microwave and the sink left out of that rule. Planar means the floor plane,
  x and z (y is the height in these Unity scenes; read as x and y, plates stand in the fridge);
- states come from the file (``True``, or any number but 0, is true; ``False``, ``0`` and ``Low``
  are false), else from the category's defaults in ``Objects.xml``;
- the fixtures (sink and knob, stove, burners and knobs, fridge doors and dispenser, microwave,
  TV buttons and remote) get the static facts that say what they do, from their names.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass, field
from pathlib import Path

from hybrid.errors import InputFileError, Location
from hybrid.intent.corpora import CorpusFormatError

INITIAL_RULE_DISTANCE = 25.0
EXCLUDED_FROM_INITIAL_RULE = {"microwave", "sink"}
ROOM_FOLDERS = {"kitchen": "kitchen", "living_room": "livingRoom"}

# file state name (lower case) -> the tellmedave status it sets
STATUS_OF_STATE = {
    **{
        name: name
        for name in [
            "water",
            "coffee",
            "coke",
            "energydrink",
            "canadadry",
            "icecream",
            "chocolate",
            "vanilla",
            "salt",
            "ramen",
            "egg",
            "spoon",
            "fork",
            "cd",
            "volume",
            "channel1",
            "channel2",
            "channel3",
            "channel4",
            "channel5",
            "channel6",
        ]
    },
    "haschips": "chips",
    "scoopsleft": "scoops_left",
    "isopen": "open",
    "ison": "switched_on",
    "doorisopen": "open",
    "microwaveison": "switched_on",
}
FALSE_VALUES = {"false", "0", "low", "none", "null", ""}

# button name suffix -> the static fact that says what kind of button it is
BUTTON_KINDS = {
    "powerbutton": "power_button",
    "microwavebutton": "power_button",
    "fridgebutton": "power_button",
    "channelupbutton": "channel_up_button",
    "channeldownbutton": "channel_down_button",
    "volumeupbutton": "volume_up_button",
    "volumedownbutton": "volume_down_button",
    "mutebutton": "mute_button",
}
INGREDIENTS = {"ramen": ("ramen", True), "boiledegg": ("egg", True), "salt": ("salt", False)}
CUTLERY = {"fork": "fork", "spoon": "spoon"}


def category(name: str) -> str:
    """An object's category: its name in lower case without the instance number (``Mug_1`` -> ``mug``,
    ``tv_1Remote_1`` -> ``tv_1remote``)."""
    return re.sub(r"_\d+$", "", name).lower()


@dataclass(frozen=True)
class Catalogue:
    """What ``Objects.xml`` says: affordances and default-true states per category."""

    affordances: dict[str, frozenset[str]]
    true_by_default: dict[str, frozenset[str]]

    def has(self, name: str, affordance: str) -> bool:
        return affordance in self.affordances.get(category(name), frozenset())


@dataclass(frozen=True)
class RoomObject:
    name: str  # lower case: the PDDL object
    original: str  # as the environment file spells it
    position: tuple[float, float, float] | None  # None: a placeholder position (-200, -200, -200)
    states: dict[str, bool]  # file state name (lower case) -> value


@dataclass
class Room:
    """One environment, ready to be written as a PDDL problem."""

    name: str  # kitchen1, livingroom10
    room: str  # kitchen, living_room
    number: int
    source: str
    objects: list[RoomObject]
    items: set[str] = field(default_factory=set)
    facts: list[str] = field(default_factory=list)  # initial atoms, "(on kettle sink)"
    relations: list[str] = field(default_factory=list)  # the on/in facts among them

    @property
    def names(self) -> set[str]:
        return {o.name for o in self.objects}

    def pddl(self) -> str:
        things = sorted(self.names - self.items)
        items = sorted(self.items)
        lines = [
            f"; VEIL-500 environment {self.source} as a tellmedave problem (written by `hybrid veil500 import`;",
            "; derived from the corpus: do not redistribute). Goals come from the objectives.",
            f"(define (problem {self.name})",
            "  (:domain tellmedave)",
            "  (:objects " + " ".join(things) + " - thing",
            "            " + " ".join(items) + " - item)",
            "  (:init",
        ]
        lines += [f"    {fact}" for fact in self.facts]
        lines += ["  )", "  (:goal (and)))", ""]
        return "\n".join(lines)


def _text(element: ElementTree.Element, tag: str) -> str:
    return (element.findtext(tag) or "").strip()


def _parse_xml(path: Path) -> ElementTree.Element:
    try:
        return ElementTree.parse(path).getroot()
    except FileNotFoundError:
        raise InputFileError(
            f"corpus file not found: {path}",
            location=Location(str(path)),
            hint="give the VEIL-500 folder that holds data.xml, Objects.xml and Environments/",
        ) from None
    except ElementTree.ParseError as error:
        line, column = error.position
        raise CorpusFormatError(
            f"malformed XML: {error}", location=Location(str(path), line, column + 1)
        ) from None


def read_catalogue(path: Path) -> Catalogue:
    """``Objects.xml``: each ``<object>`` names one or more categories, its affordances and states."""
    root = _parse_xml(path)
    affordances: dict[str, set[str]] = {}
    defaults: dict[str, set[str]] = {}
    for element in root.iter("object"):
        names = [category(_text(n, ".")) for n in element.findall("name")]
        found = {(a.text or "").strip() for a in element.iter("affordance")}
        true_states = {
            _text(s, "stateName").lower()
            for s in element.iter("state")
            if _text(s, "default").lower() not in FALSE_VALUES
        }
        for name in names:
            affordances.setdefault(name, set()).update(found)
            defaults.setdefault(name, set()).update(true_states)
    if not affordances:
        raise CorpusFormatError(
            "no <object> categories in Objects.xml",
            location=Location(str(path)),
            hint="is this VEIL-500's Objects.xml?",
        )
    return Catalogue(
        {k: frozenset(v) for k, v in affordances.items()}, {k: frozenset(v) for k, v in defaults.items()}
    )


def _position(text: str) -> tuple[float, float, float] | None:
    numbers = [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:[eE]-?\d+)?", text)]
    if len(numbers) < 3 or all(value == -200 for value in numbers[:3]):
        return None
    return numbers[0], numbers[1], numbers[2]


def read_environment(path: Path) -> list[RoomObject]:
    root = _parse_xml(path)
    objects, seen = [], set()
    for element in root.findall("object"):
        original = _text(element, "name")
        if not original:
            raise CorpusFormatError(
                "an <object> without a <name>",
                location=Location(str(path)),
                hint="is this a VEIL-500 environment?",
            )
        name = original.lower()
        if name in seen:
            continue
        seen.add(name)
        states = {
            _text(s, "statename").lower(): _text(s, "statevalue").lower() not in FALSE_VALUES
            for s in element.findall("state")
        }
        objects.append(RoomObject(name, original, _position(_text(element, "position")), states))
    if not objects:
        raise CorpusFormatError(
            "no <object> in the environment file",
            location=Location(str(path)),
            hint="is this a VEIL-500 environment?",
        )
    return objects


def build_room(room: str, number: int, path: Path, catalogue: Catalogue) -> Room:
    """The room's objects, their kinds and its initial facts."""
    objects = read_environment(path)
    result = Room(
        f"{ROOM_FOLDERS[room].lower()}{number}", room, number, f"{ROOM_FOLDERS[room]}/{path.name}", objects
    )
    names = result.names
    result.items = {o.name for o in objects if catalogue.has(o.name, "IsGraspable")}
    facts: list[str] = []

    def holds_on(name: str) -> bool:
        return catalogue.has(name, "IsPlaceableOn")

    def holds_in(name: str) -> bool:
        return catalogue.has(name, "IsPlaceableIn")

    # where each graspable object stands: the nearest holder within the distance, on the floor plane
    placed: dict[str, str] = {}
    holders = [
        o
        for o in objects
        if (holds_on(o.name) or holds_in(o.name))
        and o.position is not None
        and category(o.name) not in EXCLUDED_FROM_INITIAL_RULE
    ]
    for item in objects:
        if item.name not in result.items or item.position is None:
            continue
        best: tuple[float, RoomObject] | None = None
        for holder in holders:
            if holder.name == item.name or placed.get(holder.name) == item.name:
                continue
            distance = math.hypot(
                item.position[0] - holder.position[0], item.position[2] - holder.position[2]
            )
            if distance < INITIAL_RULE_DISTANCE and (best is None or distance < best[0]):
                best = (distance, holder)
        if best is not None:
            holder = best[1].name
            placed[item.name] = holder
            relation = "on" if holds_on(holder) else "in"
            result.relations.append(f"({relation} {item.name} {holder})")
    facts += result.relations

    # states: the file's, else the category's defaults
    for o in objects:
        true_states = {s for s, value in o.states.items() if value}
        unset = catalogue.true_by_default.get(category(o.name), frozenset()) - set(o.states)
        for state in sorted(true_states | unset):
            status = STATUS_OF_STATE.get(state)
            if status is not None:
                facts.append(f"(state {o.name} {status})")

    # what holders support
    for o in objects:
        if holds_on(o.name):
            facts.append(f"(supports {o.name} on)")
        if holds_in(o.name):
            facts.append(f"(supports {o.name} in)")
    facts += _fixtures(names, result.items, catalogue)
    result.facts = facts
    return result


def _fixtures(names: set[str], items: set[str], catalogue: Catalogue) -> list[str]:
    """Static facts of the fixtures, known from their names."""
    facts: list[str] = []
    if "sink" in names:
        facts.append("(water_tap sink)")
        if "sinkknob" in names:
            facts += ["(part_of sinkknob sink)", "(turnable sinkknob)", "(controls sinkknob sink)"]
    for name in sorted(names):
        if match := re.fullmatch(r"stovefire_?(\d)", name):
            facts += [f"(heats {name})"] + [f"(part_of {name} stove)"] * ("stove" in names)
            knob = f"stoveknob_{match.group(1)}"
            if knob in names:
                facts += [f"(turnable {knob})", f"(controls {knob} {name})"]
                facts += [f"(part_of {knob} stove)"] * ("stove" in names)
    if "fridge" in names:
        facts += ["(has_door fridge)", "(dispenses_water fridge)"]
        for door in ("fridgeleftdoor", "fridgerightdoor"):
            if door in names:
                facts += [f"(part_of {door} fridge)", f"(openable {door})", f"(closes {door} fridge)"]
    if "microwave" in names:
        facts += ["(has_door microwave)", "(openable microwave)", "(closes microwave microwave)"]
        facts += ["(heats_inside microwave)"]
        if "microwavedoor" in names:
            facts.append("(part_of microwavedoor microwave)")
    for name in sorted(names):
        kind = next((k for k in BUTTON_KINDS if name.endswith(k)), None)
        if kind is None:
            continue
        owner = name[: -len(kind)] or {"microwavebutton": "microwave", "fridgebutton": "fridge"}.get(name, "")
        device = re.sub(r"remote_?\d*$", "", owner) if "remote" in owner else owner
        if owner not in names or device not in names:
            continue
        facts += [
            f"({BUTTON_KINDS[kind]} {name})",
            f"(part_of {name} {owner})",
            f"(controls {name} {device})",
        ]
    for name in sorted(names):
        if catalogue.has(name, "IsSqueezeable") and name in items:
            facts.append(f"(squeezable {name})")
        if name in items and category(name) in INGREDIENTS:
            substance, goes_in = INGREDIENTS[category(name)]
            facts.append(f"(provides {name} {substance})")
            if goes_in:
                facts.append(f"(goes_in {name})")
        if name in items and category(name) in CUTLERY:
            facts.append(f"(cutlery {name} {CUTLERY[category(name)]})")
        if category(name) == "bagofchips":
            facts.append(f"(openable {name})")
    if any(re.fullmatch(r"tv_?\d+", name) for name in names):
        channels = [f"channel{i}" for i in range(1, 7)]
        facts += [
            f"(next_channel {a} {b})" for a, b in zip(channels, channels[1:] + channels[:1], strict=True)
        ]
    return facts
