"""The study's commands: ``hybrid study paper|FILE``, ``hybrid report STUDY``, ``hybrid export
STUDY`` and ``hybrid merge SOURCE ... --into STORE``.

:func:`add_commands` adds them to the ``hybrid`` parser (:mod:`hybrid.cli` calls it); each prints
text or, with ``--json``, one JSON object. Exit codes: 0 done (``study``: every run of the study is
in the store), 2 a bad option or study file (the file and line are named), or a merge of another
study's runs, 3 a store or export that cannot be read (a damaged export's file and line are named),
14 a job lost its fourth worker (killed, or out of memory; what finished is stored), 130 interrupted by Ctrl-C or SIGTERM (what finished is stored, batches in flight are saved; run the
same command again to go on).
"""

from __future__ import annotations

import dataclasses
import json
import signal
import sys
from pathlib import Path

from hybrid.errors import INTERRUPTED, HybridError, UsageError


def _spec_of(args):
    from hybrid.study.spec import load_study, paper_study

    if args.study == "paper":
        spec = paper_study(quick=args.quick, larger=args.larger)
    else:
        if args.larger:
            raise UsageError("--larger is for `hybrid study paper`", hint="list the tasks in the study file")
        spec = load_study(args.study, quick=args.quick)
    changes = {}
    if getattr(args, "trials", None) is not None:
        if args.trials < 1:
            raise UsageError(f"--trials must be at least 1, got {args.trials}")
        changes["trials"] = args.trials
    if getattr(args, "cap", None) is not None:
        if args.cap < 1:
            raise UsageError(f"--cap must be at least 1, got {args.cap}")
        changes["iterations"] = args.cap
    if changes:
        suffix = "".join(f"-{k[0]}{v}" for k, v in sorted(changes.items()))
        spec = dataclasses.replace(spec, name=spec.name + suffix, **changes)
    return spec


def cmd_study(args) -> int:
    from hybrid.study.executors import make_executor
    from hybrid.study.runner import run_study
    from hybrid.study.store import DEFAULT_LEASE, Store, default_store

    spec = _spec_of(args)
    store_path = Path(args.store or default_store(spec))
    if args.checkpoint_every is not None and args.executor != "batched":
        raise UsageError("--checkpoint-every is for --executor batched")
    checkpoints = None
    if args.executor == "batched" and args.checkpoint_every != 0:
        checkpoints = in_flight_folder(store_path)
    every = 600.0 if not args.checkpoint_every else args.checkpoint_every
    if every < 0:
        raise UsageError(f"--checkpoint-every must be at least 0, got {args.checkpoint_every:g}")
    # the executor first: one that cannot start (a Ray cluster that does not answer) leaves no store
    executor = make_executor(
        args.executor, args.workers, args.address, args.batch, args.device, checkpoints, every
    )
    if args.limit is not None and args.limit < 0:
        raise UsageError(f"--limit must be at least 0, got {args.limit}")
    new_store = not store_path.exists()
    store = Store(store_path)
    progress = not args.json and sys.stderr.isatty()
    # off a terminal (a log, nohup), a status line a minute on stderr instead of the bar
    status = None if progress else (lambda line: print(line, file=sys.stderr, flush=True))

    def terminated(signum, frame):  # SIGTERM (kill, a job scheduler) stops the study as Ctrl-C does
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, terminated)
    try:
        outcome = run_study(
            spec,
            store,
            executor,
            progress=progress,
            limit=args.limit,
            status=status,
            shard=_shard(args.shard),
            lease=DEFAULT_LEASE if args.lease is None else args.lease,
        )
    except KeyboardInterrupt:
        saved = getattr(executor, "checkpoints", None)
        inflight = sorted(saved.glob("*.pt")) if saved is not None and saved.is_dir() else []
        print(
            f"hybrid: interrupted; {store.count()} results are stored in {store.path}"
            + (f", and {len(inflight)} batches in flight are saved in {saved}" if inflight else "")
            + ". Run the same command again to go on.",
            file=sys.stderr,
        )
        return INTERRUPTED
    except HybridError:
        if new_store and store.count() == 0:  # a store this call made and never filled: gone again
            store.close()
            for leftover in (
                store_path,
                *(store_path.with_name(store_path.name + end) for end in ("-wal", "-shm")),
            ):
                leftover.unlink(missing_ok=True)
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    data = outcome.to_dict()
    data["configurations"] = len(spec.configurations())
    data["trials"] = spec.trials
    data["tasks"] = list(spec.tasks)
    data["cap"] = spec.iterations
    data["stop"] = spec.stop
    data["shard"] = args.shard
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        share = f"; shard {args.shard}: {outcome.runs} of them" if args.shard else ""
        print(
            f"study {spec.name}: {data['configurations']} configurations x {spec.trials} trials x "
            f"{len(spec.tasks)} tasks = {len(spec.runs())} runs{share} (cap {spec.iterations:,} iterations, "
            f"stop: {spec.stop})"
        )
        print(
            f"  {outcome.already_done} were stored already; this call ran {outcome.ran} in {outcome.seconds:.1f} s "
            f"({outcome.iterations:,} agent-iterations, {outcome.iterations_per_s:,.0f}/s, executor {outcome.executor})"
        )
        if outcome.claimed_elsewhere:
            print(f"  {outcome.claimed_elsewhere} runs were left to the other processes that held them")
        state = "complete" if outcome.complete else "incomplete: run the same command again to go on"
        if not outcome.complete and outcome.others_training:
            state = f"incomplete: {outcome.others_training} runs are being trained by other processes"
        print(f"  store {store.path}: {store.count()} results, {state}")
        print(f"  report: hybrid report {store.path}")
    store.close()
    return 0


def _shard(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    i, _, n = text.partition("/")
    if not (i.isdigit() and n.isdigit()) or not 1 <= int(i) <= int(n):
        raise UsageError(
            f"--shard must be I/N with 1 <= I <= N, got {text!r}", hint="for example --shard 2/3"
        )
    return int(i), int(n)


def in_flight_folder(store: Path) -> Path:
    """Where the batched executor keeps the checkpoints of the batches in flight: beside the store."""
    return store.with_name(store.name + ".inflight")


def _store_path(args) -> Path:
    from hybrid.study.store import default_store

    given = Path(args.study)
    if given.suffix in (".sqlite", ".db") or (given.is_file() and given.suffix != ".toml"):
        return given
    return default_store(_spec_of(args))


def _is_export(study: str) -> bool:
    """A report's STUDY given as an export: a folder of parts, or a .jsonl(.gz) file."""
    if study == "paper" or study.endswith(".toml"):
        return False
    return Path(study).is_dir() or study.endswith((".jsonl", ".jsonl.gz"))


def cmd_report(args) -> int:
    import tempfile

    from hybrid.study.report import write_report
    from hybrid.study.store import Store, merge_into

    with tempfile.TemporaryDirectory(prefix="hybrid-report-") as scratch:
        if _is_export(args.study):  # read into a store of its own, here only for the report
            store = Store(Path(scratch) / "export.sqlite")
            merge_into(store, args.study)
            given = Path(args.study)
            named = given.name if given.is_absolute() else args.study  # not this machine's path
            source = args.study
        else:
            store = Store(_store_path(args), read_only=True)  # the report never writes into its input
            named = store.path.name  # the store by its name, not this machine's path
            source = None
        spec = store.spec()
        out = Path(args.out) if args.out else Path("reports") / (spec.name if spec else store.path.stem)
        # the command as a reader would retype it
        command = (
            f"hybrid report {named}"
            + (f" --task {args.task}" if args.task else "")
            + "".join(f" --within {value}" for value in args.within or ())
            + (f" --out {args.out}" if args.out else "")
        )
        try:
            report = write_report(
                store, out, command=command, task=args.task, within=args.within, source=source
            )
        finally:
            store.close()
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        of = f", {args.task} only" if args.task else ""
        print(f"report of {report['study']} ({report['runs']} runs{of}) in {out}:")
        for name in report["files"]:
            print(f"  {out / name}")
        for claim in report["claims"]:
            readings = claim["readings"]
            print(
                f"  [blocked: {readings['blocked']['verdict']}; pooled: {readings['pooled']['verdict']}] "
                f"{claim['claim']}: {readings['blocked']['statistic']}"
            )
    return 0


def cmd_export(args) -> int:
    from hybrid.study.store import Store, export_parts, export_store, is_parts_folder

    store = Store(_store_path(args), must_exist=True)
    spec = store.spec()
    out = Path(args.out) if args.out else store.path.with_suffix(".jsonl.gz")
    data = {"study": spec.name if spec else None, "store": str(store.path), "out": str(out)}
    if is_parts_folder(out):
        part, runs, held = export_parts(store, out, lean=args.lean)
        data.update(part=str(part) if part else None, runs=runs, already_exported=held)
        data["bytes"] = part.stat().st_size if part else 0
    else:
        data.update(runs=export_store(store, out, lean=args.lean), bytes=out.stat().st_size)
    store.close()
    if args.json:
        print(json.dumps(data, indent=2))
    elif "part" in data and data["part"] is None:
        print(f"{out}: holds all {data['already_exported']} runs of {store.path} already; nothing written")
    else:
        where = data.get("part") or out
        print(f"exported {data['runs']} runs of the study {spec.name} to {where} ({data['bytes']:,} bytes)")
        print(f"  on another machine: hybrid merge {out} --into STORE")
    return 0


def cmd_merge(args) -> int:
    from hybrid.study.store import Store, merge_into

    store = Store(args.into)
    sources = []
    for source in args.sources:
        added, already = merge_into(store, source)
        sources.append({"source": source, "added": added, "already_stored": already})
    spec = store.spec()
    data = {"store": str(store.path), "study": spec.name, "sources": sources, "runs": store.count()}
    data["expected_runs"] = len(spec.runs())
    store.close()
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        for item in sources:
            print(f"{item['source']}: {item['added']} runs added, {item['already_stored']} stored already")
        print(
            f"store {data['store']}: {data['runs']} of the study {spec.name}'s {data['expected_runs']} runs"
        )
    return 0


def add_commands(add, task_arguments) -> None:
    """Add study, report, export and merge through the parser's ``add(name, func, help)``."""
    p = add(
        "study", cmd_study, "run a factorial study (the paper's, or a TOML study file) into a result store"
    )
    p.add_argument("study", help="`paper` (64 configurations x 10 trials x 2 tasks) or a study file (TOML)")
    p.add_argument("--quick", action="store_true", help="one trial, a cap of 3,000 iterations (minutes)")
    p.add_argument("--larger", action="store_true", help="paper: our full-size boil-water and make-ramen")
    p.add_argument("--trials", type=int, help="override the study's trials (seeds 0..N-1)")
    p.add_argument("--cap", type=int, help="override the study's iteration cap")
    p.add_argument("--store", help="the SQLite store (default: studies/<study name>.sqlite)")
    p.add_argument(
        "--executor", choices=["local", "batched", "ray", "inline"], default="local", help="default: local"
    )
    p.add_argument(
        "--batch",
        type=int,
        help="batched, ray: runs trained as one computation (batched: default 40; ray: default 1, a run per task)",
    )
    p.add_argument("--device", default="cpu", help="batched, ray: cpu (default) or cuda (one GPU per group)")
    p.add_argument(
        "--workers", type=int, help="processes (local) or CPUs of a local Ray (default: all cores)"
    )
    p.add_argument("--address", help="a Ray cluster's address (--executor ray; default: a local instance)")
    p.add_argument("--limit", type=int, help="run at most this many of the missing runs, then stop")
    p.add_argument(
        "--lease",
        type=float,
        metavar="SECONDS",
        help="how long a claim on a run outlives this process if it dies (default 60): another "
        "`hybrid study` on the same store takes the run after that",
    )
    p.add_argument(
        "--shard",
        metavar="I/N",
        help="only the I-th of N equal shares of the study's runs (a machine's share; merge the stores after)",
    )
    p.add_argument(
        "--checkpoint-every",
        type=float,
        metavar="SECONDS",
        help="batched: save each batch in flight this often (default 600; 0: never), beside the store, "
        "so that a killed study goes on from there",
    )

    p = add(
        "report", cmd_report, "the paper's tables and figures, an ANOVA and its claims, from a study's store"
    )
    p.add_argument(
        "study",
        help="a store (.sqlite), `paper` / a study file (its default store), or an export "
        "(`hybrid export`'s .jsonl.gz, or a folder of its parts)",
    )
    p.add_argument("--out", help="the report folder (default: reports/<study name>)")
    p.add_argument("--task", help="the runs of this one task only (domain/problem, as the study names it)")
    p.add_argument(
        "--within",
        action="append",
        metavar="[TASK=]STEPS",
        help="success: reaching the goal in at most STEPS steps (default: in the optimal number); "
        "TASK=STEPS for one task alone; repeatable",
    )
    p.add_argument("--quick", action="store_true", help="with `paper` or a study file: its --quick store")
    p.add_argument("--larger", action="store_true", help="with `paper`: the --larger study's store")

    p = add(
        "export",
        cmd_export,
        "write a study's stored runs to one compressed JSON Lines file (to commit, or merge elsewhere)",
    )
    p.add_argument("study", help="a store (.sqlite), or `paper` / a study file (its default store)")
    p.add_argument(
        "--out",
        help="the export file (default: the store's name with .jsonl.gz); a folder: the runs no part "
        "in it holds, as one new part-NNNN.jsonl.gz",
    )
    p.add_argument(
        "--lean",
        action="store_true",
        help="the values along the reference plan of each run's last test episode only (what the report "
        "reads), not of every test episode: about a sixth of the bytes",
    )
    p.add_argument("--quick", action="store_true", help="with `paper` or a study file: its --quick store")
    p.add_argument("--larger", action="store_true", help="with `paper`: the --larger study's store")

    p = add("merge", cmd_merge, "add the runs of exports or other stores of a study to a store")
    p.add_argument(
        "sources",
        nargs="+",
        metavar="SOURCE",
        help="an export (.jsonl.gz, .jsonl), a folder of export parts, or a store (.sqlite)",
    )
    p.add_argument("--into", required=True, help="the store to add them to (created if it does not exist)")
