"""Errors: one root class, :class:`HybridError`, and one subclass per kind of bad input.

Every stage of the pipeline (parse -> ground -> plan / learn -> compare) raises only these for
problems in what the user gave it. The CLI maps each class to a documented exit code (see
``EXIT_CODES`` and docs/cli.md) and prints the message without a traceback. Anything else that
escapes is a bug in hybrid and is reported as such (exit code 1).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Location:
    """Where in a file a problem was found (1-based line and column)."""

    path: str | None = None
    line: int | None = None
    column: int | None = None

    def __str__(self) -> str:
        parts = [self.path or "<string>"]
        if self.line is not None:
            parts.append(str(self.line))
            if self.column is not None:
                parts.append(str(self.column))
        return ":".join(parts)


class HybridError(Exception):
    """Root of every error hybrid raises for bad input.

    ``message`` says what is wrong, ``location`` where (file, line, column, when known) and
    ``hint`` how to fix it.
    """

    exit_code = 1
    kind = "error"

    def __init__(self, message: str, *, location: Location | None = None, hint: str | None = None):
        self.message = message
        self.location = location
        self.hint = hint
        super().__init__(str(self))

    def __str__(self) -> str:
        text = self.message
        if self.location is not None:
            text = f"{self.location}: {text}"
        if self.hint:
            text += f"\n  hint: {self.hint}"
        return text

    def to_dict(self) -> dict:
        loc = self.location or Location()
        return {
            "error": self.kind,
            "message": self.message,
            "path": loc.path,
            "line": loc.line,
            "column": loc.column,
            "hint": self.hint,
            "exit_code": self.exit_code,
        }


class UsageError(HybridError):
    """A command was called wrongly: unknown domain or problem name, bad option value."""

    exit_code = 2
    kind = "usage"


class InputFileError(HybridError):
    """A file the user named cannot be read (missing, a directory, not text)."""

    exit_code = 3
    kind = "input-file"


class PDDLSyntaxError(HybridError):
    """The PDDL text is malformed: unbalanced parentheses, a missing section, a misplaced token."""

    exit_code = 4
    kind = "pddl-syntax"


class PDDLSemanticError(HybridError):
    """Well-formed PDDL that does not make sense: an undefined predicate, type or object, a wrong
    arity, a type mismatch, a problem written for another domain."""

    exit_code = 5
    kind = "pddl-semantic"


class UnsupportedFeatureError(HybridError):
    """Valid PDDL that uses a feature hybrid does not model (numeric fluents, durative actions...)."""

    exit_code = 6
    kind = "unsupported"


class PlanFileError(HybridError):
    """A plan file names an unknown action or object, or has the wrong arity."""

    exit_code = 7
    kind = "plan-file"


class InvalidActionError(HybridError):
    """An environment in strict mode was given an action that is not applicable or not grounded."""

    exit_code = 8
    kind = "invalid-action"


class UnsolvableError(HybridError):
    """The planner proved that no plan reaches the goal."""

    exit_code = 10
    kind = "unsolvable"


class SearchLimitError(HybridError):
    """The planner ran out of its node or time budget before finding or refuting a plan."""

    exit_code = 11
    kind = "search-limit"


class WorkerLostError(HybridError):
    """A study's worker process died again and again (killed, or out of memory) while it trained the
    same runs. What had finished is stored; run the same command again to go on."""

    exit_code = 14
    kind = "worker-lost"


class PDDLWarning(UserWarning):
    """PDDL that hybrid reads although the grammar does not allow it (sections out of order, a
    parent type never declared): what was assumed, where, and how to make the file standard.

    The checker collects these (``Parsed.warnings``, ``LoadReport.warnings``) and
    :func:`hybrid.model.parse.parse_texts` also issues each through :mod:`warnings`, located at
    the PDDL file and line, so Python's default display reads
    ``problem.pddl:2: PDDLWarning: section :goal is out of order...`` followed by that line.
    ``str()`` is the message and hint; the place is in ``location``.
    """

    def __init__(self, message: str, *, location: Location | None = None, hint: str | None = None):
        self.message = message
        self.location = location
        self.hint = hint
        super().__init__(str(self))

    def __str__(self) -> str:
        return self.message + (f"\n  hint: {self.hint}" if self.hint else "")

    def issue(self) -> None:
        """Give this warning to :mod:`warnings`, at its PDDL file and line."""
        loc = self.location or Location()
        warnings.warn_explicit(self, PDDLWarning, loc.path or "<pddl>", loc.line or 0, module="hybrid.pddl")

    def to_dict(self) -> dict:
        loc = self.location or Location()
        return {
            "warning": self.message,
            "path": loc.path,
            "line": loc.line,
            "column": loc.column,
            "hint": self.hint,
        }


PLAN_NOT_VALID = 12  # exit code of replay/demo/compare when a plan does not apply or misses the goal
NOT_UNDERSTOOD = 13  # exit code of `hybrid run` when it cannot tell which objective an instruction asks for
POLICY_CHECK_FAILED = 15  # exit code of `hybrid check` when the policy fails from some checked state
INTERRUPTED = 130  # 128 + SIGINT, the shells' convention


def _meaning(cls: type[HybridError]) -> str:
    return " ".join((cls.__doc__ or "").split())


EXIT_CODES: dict[int, str] = {
    0: "success",
    1: "internal error in hybrid (a bug: please report it with the traceback)",
    **{
        cls.exit_code: _meaning(cls)
        for cls in (
            UsageError,
            InputFileError,
            PDDLSyntaxError,
            PDDLSemanticError,
            UnsupportedFeatureError,
            PlanFileError,
            InvalidActionError,
            UnsolvableError,
            SearchLimitError,
            WorkerLostError,
        )
    },
    PLAN_NOT_VALID: "The plan is not valid: a step does not apply, or it does not reach the goal (replay, demo, compare).",
    NOT_UNDERSTOOD: "The instruction was not understood: no objective is likely enough, or no word is known (run).",
    POLICY_CHECK_FAILED: "The policy check failed: from some checked state the policy does not reach the goal "
    "(with `--require optimal`: not optimally), though its plan from the initial state does (check).",
    INTERRUPTED: "Interrupted (Ctrl-C; `hybrid study`: SIGTERM too). What was computed is kept: run the same "
    "command again to go on.",
}
EXIT_CODES = dict(sorted(EXIT_CODES.items()))  # the classes' codes and the others, in order


def read_text(path: str | Path, what: str) -> str:
    """Read a user's UTF-8 text file (a byte-order mark is dropped), turning every OS-level
    failure into an :class:`InputFileError`; a byte that is not UTF-8 is reported with its line
    and column."""
    p = Path(path)
    try:
        data = p.read_bytes()
        return data.decode("utf-8-sig")
    except FileNotFoundError:
        hint = "check the path" + (
            ", or name a domain under domains/ (see `hybrid domains`)"
            if what in ("domain", "problem")
            else ""
        )
        raise InputFileError(f"{what} file not found", location=Location(str(p)), hint=hint) from None
    except IsADirectoryError:
        raise InputFileError(f"{what} path is a directory, not a file", location=Location(str(p))) from None
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        line_start = data.rfind(b"\n", 0, exc.start) + 1
        column = len(data[line_start : exc.start].decode("utf-8", errors="replace")) + 1
        raise InputFileError(
            f"{what} file is not UTF-8 text: byte 0x{data[exc.start]:02x} at offset {exc.start} "
            "cannot be decoded",
            location=Location(str(p), line, column),
            hint="save the file as UTF-8 (PDDL itself is ASCII; look for accented letters or "
            "typographic quotes, often in comments)",
        ) from None
    except OSError as exc:
        raise InputFileError(f"cannot read {what} file: {exc.strerror}", location=Location(str(p))) from None
