"""Find domains and problems by name: ``kitchen boil-water`` -> the two PDDL files.

A domain is a folder holding ``domain.pddl`` and ``problems/*.pddl``. Folders are searched in
``$HYBRID_DOMAINS`` (``:``-separated), then ``./domains``, then the ``domains/`` folder of this
checkout. Dropping such a folder into any of them is all it takes to add a domain.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from hybrid.errors import InputFileError, Location, UsageError

PACKAGE_DOMAINS = Path(__file__).resolve().parent.parent / "domains"


def search_path() -> list[Path]:
    folders: list[Path] = []
    for entry in os.environ.get("HYBRID_DOMAINS", "").split(os.pathsep):
        if entry:
            folders.append(Path(entry))
    folders.append(Path.cwd() / "domains")
    folders.append(PACKAGE_DOMAINS)
    unique: list[Path] = []
    for folder in folders:
        resolved = folder.resolve()
        if resolved.is_dir() and resolved not in unique:
            unique.append(resolved)
    return unique


@dataclass(frozen=True)
class DomainEntry:
    name: str
    folder: Path

    @property
    def domain_file(self) -> Path:
        return self.folder / "domain.pddl"

    def problems(self) -> dict[str, Path]:
        folder = self.folder / "problems"
        if not folder.is_dir():
            return {}
        return {p.stem: p for p in sorted(folder.glob("*.pddl"))}


def available_domains() -> dict[str, DomainEntry]:
    """Every domain folder on the search path (the first one found wins for a name)."""
    found: dict[str, DomainEntry] = {}
    for root in search_path():
        for folder in sorted(root.iterdir()):
            if (folder / "domain.pddl").is_file() and folder.name not in found:
                found[folder.name] = DomainEntry(folder.name, folder)
    return found


def find_domain(name: str) -> DomainEntry:
    domains = available_domains()
    if name not in domains:
        known = ", ".join(sorted(domains)) or "none"
        raise UsageError(
            f"no domain named {name!r} (and no such file)",
            hint=f"known domains: {known}; or pass a path to a domain.pddl",
        )
    return domains[name]


def resolve(domain: str | Path, problem: str | Path) -> tuple[Path, Path]:
    """Paths of a domain and a problem given as files or as names under a domains folder."""
    domain_path = Path(domain)
    entry: DomainEntry | None = None
    if domain_path.is_dir() and (domain_path / "domain.pddl").is_file():
        entry = DomainEntry(domain_path.name, domain_path)
        domain_path = entry.domain_file
    elif domain_path.is_dir():
        raise InputFileError(
            "this folder has no domain.pddl",
            location=Location(str(domain_path)),
            hint="pass the domain file, or a folder holding domain.pddl and problems/",
        )
    elif not domain_path.is_file():
        if domain_path.suffix == ".pddl" or os.sep in str(domain):
            raise InputFileError(
                "domain file not found",
                location=Location(str(domain)),
                hint="check the path, or name a domain under domains/ (see `hybrid domains`)",
            )
        entry = find_domain(str(domain))
        domain_path = entry.domain_file
    problem_path = Path(problem)
    if problem_path.is_file():
        return domain_path, problem_path
    if problem_path.is_dir():
        raise InputFileError("the problem path is a folder, not a file", location=Location(str(problem_path)))
    if problem_path.suffix == ".pddl" or os.sep in str(problem):
        raise InputFileError(
            "problem file not found",
            location=Location(str(problem)),
            hint="check the path, or name a problem of the domain (see `hybrid domains`)",
        )
    if entry is None:
        entry = DomainEntry(domain_path.parent.name, domain_path.parent)
    problems = entry.problems()
    if str(problem) not in problems:
        known = ", ".join(problems) or "none"
        raise UsageError(
            f"domain {entry.name!r} has no problem named {str(problem)!r}", hint=f"its problems: {known}"
        )
    return domain_path, problems[str(problem)]


def listed_name(domain_path: Path, problem_path: Path) -> str:
    """DOMAIN/PROBLEM as ``hybrid domains`` lists them and the commands take them: the domain's
    folder (or file stem) and the problem's file stem. Two problem files may carry one name in
    their PDDL (pddlgym's doors problems are all ``(problem doors)``); these names tell them apart."""
    domain_path, problem_path = Path(domain_path), Path(problem_path)
    domain = domain_path.parent.name if domain_path.name == "domain.pddl" else domain_path.stem
    return f"{domain}/{problem_path.stem}"
