"""The view's benchmark: how fast `hybrid view` loads its page and answers a step, on the kitchen.

`hybrid view --json` runs as its own process (the command a class starts), on a folder with one
run of boil-water-paper trained here (or ``--run DIR``); headless chromium (Debian's, through
playwright) loads the page. Measured, side by side in one run:

* page load, cold: the first load of a fresh server until the page is drawn (the run's agent
  loaded, torch imported, the task explored, its first step and episode answered), and warm: the
  same page loaded again (``--repeats`` times, the median);
* a step's answer: the JSON round trip of ``/api/step`` for the run's policy at each state of its
  episode, and in the page a click on Step until the new step is drawn (medians);
* the other answers once warm (episode with the comparator's verdict, the policy check, the
  learning curve, a study report), and the server process's CPU seconds for the whole session.

Targets (issue 26): a page loads in under 1 s and a step answers in under 100 ms.

    nice -n 10 .venv/bin/python -m bench.bench_view                   # measure (about a minute)
    .venv/bin/python -m bench.bench_view --screenshots docs/img       # and the docs' screenshots
                                                                      # (with a general policy's)
    .venv/bin/python -m bench.bench_view --summary                    # the docs section from the JSON

Writes bench/results/view.json and the "view" section of docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from urllib.parse import urlencode

from bench.common import ROOT, write_docs
from hybrid.study.job import cpu_description

RESULTS = ROOT / "bench" / "results" / "view.json"
TARGETS = {"page_load_s_under": 1.0, "step_ms_under": 100.0}
TASK = {"domain": "kitchen", "problem": "boil-water-paper"}
TRAINING = ["--iterations", "3000", "--stop", "none", "--mask", "applicable", "--demonstrations", "20"]


def process_cpu(pid: int) -> float:
    """CPU seconds (user + system) of a running process, from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def descendants_cpu(root: int) -> float:
    """CPU seconds of every running descendant of process ``root`` (the browser's processes)."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            parents[int(entry.name)] = int(fields[1])
    total = 0.0
    for pid in parents:
        ancestor = parents.get(pid)
        while ancestor not in (None, 0, 1) and ancestor != root:
            ancestor = parents.get(ancestor)
        if ancestor == root:
            try:
                total += process_cpu(pid)
            except OSError:
                continue
    return total


def both_cpu(server_pid: int) -> tuple[float, float]:
    """(the server's CPU seconds, the browser's): the browser is what this process started."""
    return process_cpu(server_pid), descendants_cpu(os.getpid()) - process_cpu(server_pid)


def train_run(folder: Path) -> Path:
    """A run of boil-water-paper in ``folder``/bw, with `hybrid train` (about 10 s)."""
    out = folder / "bw"
    command = [
        sys.executable,
        "-m",
        "hybrid.cli",
        "train",
        *TASK.values(),
        *TRAINING,
        "--out",
        str(out),
        "--json",
    ]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    return out


def train_general_policy(folder: Path) -> Path:
    """A general policy of blocksworld in ``folder``/general, for the screenshots (about 2 s)."""
    from hybrid.general import train_general

    blocks = ROOT / "domains" / "blocksworld"
    problems = sorted((blocks / "problems").glob("*.pddl"))
    options = {"steps": 100, "layers": 4, "width": 32, "learning_rate": 5e-3}
    return train_general(blocks / "domain.pddl", problems, seed=0, out=folder / "general", **options)


def ask_ms(url: str, name: str, **params) -> tuple[float, dict]:
    started = time.perf_counter()
    with urllib.request.urlopen(f"{url}api/{name}?{urlencode(params)}", timeout=300) as answer:
        data = json.loads(answer.read())
    return 1000 * (time.perf_counter() - started), data


def settled(page) -> None:
    page.wait_for_function(
        "document.body.dataset.ready === '1' && document.getElementById('busy').hidden", timeout=300_000
    )


def measure(runs: Path, repeats: int, screenshots: Path | None) -> dict:
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("bench_view: no chromium (Debian: apt-get install chromium)")
    server = subprocess.Popen(
        [sys.executable, "-m", "hybrid.cli", "view", "--json", "--runs", str(runs)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        url = json.loads(server.stdout.readline())["url"]
        run_id = f"{runs.name}/bw"
        source = {**TASK, "source": f"run:{run_id}"}
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            started = time.perf_counter()
            page.goto(url)
            settled(page)
            cold = time.perf_counter() - started
            warm = []
            cpu_before = both_cpu(server.pid)
            for _ in range(repeats):
                started = time.perf_counter()
                page.reload()
                settled(page)
                warm.append(time.perf_counter() - started)
            cpu_after = both_cpu(server.pid)
            load_cpu = [
                (after - before) / repeats for before, after in zip(cpu_before, cpu_after, strict=True)
            ]
            # a step's answer: the JSON round trip at each state of the run's episode, then clicks
            _, episode = ask_ms(url, "episode", **source)
            path = episode["path"]
            round_trips = []
            for _ in range(max(1, repeats // 2)):
                for k in range(len(path) + 1):
                    ms, _ = ask_ms(url, "step", **source, path=",".join(map(str, path[:k])))
                    round_trips.append(ms)
            clicks = []
            cpu_before = both_cpu(server.pid)
            for _ in range(max(1, repeats // 4)):
                page.click("#restart")
                settled(page)
                for _ in range(len(path)):
                    if page.is_disabled("#step"):
                        break
                    started = time.perf_counter()
                    page.click("#step")
                    settled(page)
                    clicks.append(1000 * (time.perf_counter() - started))
            cpu_after = both_cpu(server.pid)
            click_cpu = [
                (after - before) / max(1, len(clicks))
                for before, after in zip(cpu_before, cpu_after, strict=True)
            ]
            if screenshots is not None:
                page.click("#restart")
                settled(page)
                for _ in range(min(3, len(path))):
                    page.click("#step")
                    settled(page)
                page.screenshot(path=str(screenshots / "view-step.png"), full_page=True)
            others = {}
            for name, params in (
                ("episode", source),
                ("check", source),
                ("curve", {"run": run_id}),
                ("report", {"id": "study/boil-water-paper"}),
            ):
                first, _ = ask_ms(url, name, **params)
                again, _ = ask_ms(url, name, **params)
                others[name] = {"first_ms": round(first, 1), "again_ms": round(again, 1)}
            if screenshots is not None:
                for tab, wait_for, file in (
                    ("check", "#graph circle.node", "view-check.png"),
                    ("curve", "#curve-return svg", "view-curve.png"),
                    ("report", "#report-body table", "view-report.png"),
                ):
                    page.click(f"button[data-tab={tab}]")
                    page.wait_for_selector(wait_for)
                    settled(page)
                    page.screenshot(path=str(screenshots / file), full_page=tab != "report")
                if (runs / "general").is_dir():  # issue 25's general policy on a blocksworld problem
                    page.click("button[data-tab=step]")
                    page.select_option("#domain", "blocksworld")
                    settled(page)
                    page.select_option("#problem", "sussman")
                    settled(page)
                    page.select_option("#source", f"run:{runs.name}/general")
                    settled(page)
                    page.click("#step")
                    settled(page)
                    page.screenshot(path=str(screenshots / "view-general.png"), full_page=True)
            browser.close()
        cpu = process_cpu(server.pid)
    finally:
        server.send_signal(signal.SIGTERM)
        server.wait(timeout=30)
    return {
        "page_load_cold_s": round(cold, 3),
        "page_load_warm_s": round(statistics.median(warm), 3),
        "page_load_warm_all_s": [round(w, 3) for w in warm],
        "page_load_warm_cpu_ms": {
            "server": round(1000 * load_cpu[0], 1),
            "browser": round(1000 * load_cpu[1], 1),
        },
        "step_round_trip_ms": round(statistics.median(round_trips), 2),
        "step_round_trip_max_ms": round(max(round_trips), 2),
        "step_round_trips": len(round_trips),
        "step_click_to_drawn_ms": round(statistics.median(clicks), 1) if clicks else None,
        "step_clicks": len(clicks),
        "step_click_cpu_ms": {
            "server": round(1000 * click_cpu[0], 1),
            "browser": round(1000 * click_cpu[1], 1),
        },
        "episode_steps": len(path),
        "episode_ending": episode["ending"],
        "other_answers": others,
        "server_cpu_s": round(cpu, 2),
    }


def markdown(data: dict) -> str:
    r = data["results"]
    met_load = r["page_load_warm_s"] < TARGETS["page_load_s_under"]
    met_step = r["step_round_trip_ms"] < TARGETS["step_ms_under"]
    load_cpu, click_cpu = r["page_load_warm_cpu_ms"], r["step_click_cpu_ms"]
    others = ", ".join(
        f"{name} {v['first_ms']:,.0f} ms first, {v['again_ms']:,.0f} ms again"
        for name, v in r["other_answers"].items()
    )
    return "\n".join(
        [
            f"Command: `{data['command']}` ({data['date']}; {data['machine']}; load average {data['load_average_before']} "
            f"before the run: other work shared the cores). `hybrid view --json` as its own process on one run of "
            f"kitchen/boil-water-paper (`hybrid train kitchen boil-water-paper {' '.join(TRAINING)}`), the page in "
            f"headless chromium {data['chromium']} through playwright; wall-clock times, medians; raw figures in "
            f"`bench/results/view.json`.",
            "",
            "| what | time | target |",
            "|---|---|---|",
            f"| page load, warm (median of {len(r['page_load_warm_all_s'])} reloads) | {1000 * r['page_load_warm_s']:,.0f} ms "
            f"| under 1 s: {'met' if met_load else 'not met'} |",
            f"| CPU of one warm page load: server, browser (chromium and playwright's driver) | {load_cpu['server']:,.0f} ms, {load_cpu['browser']:,.0f} ms | |",
            f"| page load, cold (a fresh server: torch, the run's agent, the task explored) | {r['page_load_cold_s']:.2f} s | |",
            f"| a step's answer, `/api/step` round trip (median of {r['step_round_trips']}; max "
            f"{r['step_round_trip_max_ms']:.1f} ms) | {r['step_round_trip_ms']:.1f} ms | under 100 ms: {'met' if met_step else 'not met'} |",
            f"| a click on Step until the step is drawn (median of {r['step_clicks']}) | {r['step_click_to_drawn_ms']:.0f} ms | |",
            f"| CPU of one click on Step: server, browser | {click_cpu['server']:,.0f} ms, {click_cpu['browser']:,.0f} ms | |",
            "",
            f"The other answers, first and again (kept once computed): {others}. The server process used "
            f"{r['server_cpu_s']:.1f} CPU seconds over the whole session.",
        ]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run", help="a run folder of boil-water-paper to use instead of training one")
    parser.add_argument("--repeats", type=int, default=10, help="page reloads (and a share of it for steps)")
    parser.add_argument("--screenshots", help="also write view-*.png screenshots into this folder")
    parser.add_argument("--summary", action="store_true", help="write the docs section from the JSON only")
    args = parser.parse_args()
    if args.summary:
        write_docs(markdown(json.loads(RESULTS.read_text())), section="view")
        return
    load = round(os.getloadavg()[0], 1)
    niceness = os.nice(0)  # the command line as it ran: a page's wall time depends on its share of the cores
    with tempfile.TemporaryDirectory() as scratch:
        runs = Path(scratch) / "runs"
        runs.mkdir()
        if args.run:
            shutil.copytree(args.run, runs / "bw")
        else:
            train_run(runs)
        screenshots = Path(args.screenshots) if args.screenshots else None
        if screenshots is not None:
            screenshots.mkdir(parents=True, exist_ok=True)
            train_general_policy(runs)
        results = measure(runs, args.repeats, screenshots)
    version = subprocess.run(
        [shutil.which("chromium") or "chromium", "--version"], capture_output=True, text=True
    ).stdout.split()
    data = {
        "command": (f"nice -n {niceness} " if niceness else "") + ".venv/bin/python -m bench.bench_view",
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"{cpu_description()}, Python {platform.python_version()}",
        "chromium": version[1] if len(version) > 1 else "?",
        "load_average_before": load,
        "targets": TARGETS,
        "results": results,
    }
    RESULTS.write_text(json.dumps(data, indent=2) + "\n")
    write_docs(markdown(data), section="view", heading="Web view: page load and a step's answer")
    print(markdown(data))


if __name__ == "__main__":
    main()
