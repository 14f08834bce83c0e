"""The ``hybrid generate`` command: seeded problems of a domain and size, written as PDDL files.

``hybrid generate DOMAIN --size N --count K --seed S --out DIR`` writes K problems of size N (what the
size counts depends on the domain: blocks, balls, cars...) into DIR, drawn from one generator seeded
with S, so the same command writes the same files. The domain file is the one under domains/DOMAIN/;
the problems are the training and test sets of the general policies (:mod:`hybrid.general.generators`).
"""

from __future__ import annotations

import json


def cmd_generate(args) -> int:
    from hybrid.general.generators import (
        GENERATORS,
        check_size,
        domain_file,
        generate_problems,
        write_problems,
    )

    check_size(args.domain, args.size)  # an unknown domain or a bad size: a UsageError, before any file
    like = args.counts_like
    problems = generate_problems(args.domain, args.size, args.count, args.seed, counts_like=like)
    paths = write_problems(args.domain, args.size, args.count, args.seed, args.out, counts_like=like)
    domain = domain_file(args.domain)
    if args.json:
        data = {
            "domain": args.domain,
            "domain_file": str(domain),
            "size": args.size,
            "size_meaning": GENERATORS[args.domain].size_meaning,
            "count": args.count,
            "seed": args.seed,
            "counts_like": like,
            "problems": [
                {"name": problem.name, "path": str(path), "optimal_length": problem.optimal_length}
                for problem, path in zip(problems, paths, strict=True)
            ],
        }
        print(json.dumps(data, indent=2))
    else:
        meaning = GENERATORS[args.domain].size_meaning
        print(
            f"wrote {len(paths)} {args.domain} problems of {args.size} {meaning} (seed {args.seed}) to {args.out}"
        )
        print(f"domain file: {domain}")
    return 0


def add_commands(add, task_arguments) -> None:
    """Add ``generate`` through the parser's ``add(name, func, help)`` (:mod:`hybrid.cli`)."""
    p = add("generate", cmd_generate, "write seeded random problems of a domain and size as PDDL files")
    p.add_argument(
        "domain",
        metavar="DOMAIN",
        help="blocksworld, gripper, ferry, miconic, visitall, logistics or childsnack",
    )
    p.add_argument(
        "--size",
        type=int,
        required=True,
        help="the problem size: blocks, balls, cars, passengers, grid side, packages or children",
    )
    p.add_argument("--count", type=int, default=1, help="how many problems (default 1)")
    p.add_argument("--seed", type=int, default=0, help="the generator's seed (default 0)")
    p.add_argument(
        "--counts-like",
        type=int,
        default=None,
        metavar="M",
        help="draw each problem's other counts (ferry locations, miconic floors, logistics cities and "
        "airplanes, childsnack trays and tables) between their values at --size and at size M: small "
        "problems with the structure of size-M ones (default: the values at --size)",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="the folder to write the problems into")
