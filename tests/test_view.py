"""hybrid view: the server's JSON answers against the library's own results, the command line, and
the page in a real browser (Debian's chromium driven by playwright; skipped with the reason where
either is missing)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from hybrid.view.data import Catalog
from hybrid.view.server import ViewServer

ROOT = Path(__file__).resolve().parent.parent
TASK = {"domain": "kitchen", "problem": "boil-water-paper"}
RUN = "runs/bw"
GENERAL = "runs/general"
POLICIES = ["runs/linear.pt", "runs/maskable.zip"]  # policy files beside the runs (TorchScript, SB3)
GENERAL_FAST = {"steps": 100, "layers": 4, "width": 32, "learning_rate": 5e-3}


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    """A tiny trained run of boil-water-paper (300 iterations, the paper's options otherwise), and
    a general policy of blocksworld trained on the domain's three problems."""
    from hybrid.domains import resolve
    from hybrid.general import train_general
    from hybrid.learn import TrainConfig, train
    from hybrid.model import load_task

    root = tmp_path_factory.mktemp("view") / "runs"
    task = load_task(*resolve("kitchen", "boil-water-paper"))
    train(task, TrainConfig(iterations=300, stop="none", demonstrations=3, seed=0), out=root / "bw")
    blocks = ROOT / "domains" / "blocksworld"  # and a general policy of blocksworld (about 2 s CPU)
    problems = sorted((blocks / "problems").glob("*.pddl"))
    train_general(blocks / "domain.pddl", problems, seed=0, out=root / "general", **GENERAL_FAST)
    _policy_files(task, root)
    return root


def _policy_files(task, root: Path) -> None:
    """Two policy files beside the runs, for hybrid.validate's adapters: a MaskablePPO trained 256
    steps on the flat wrapper (its .zip) and a seeded random linear TorchScript module."""
    import torch
    from sb3_contrib import MaskablePPO
    from sb3_contrib.common.wrappers import ActionMasker

    from hybrid.env import FlatActionWrapper, HybridEnv

    torch.set_num_threads(1)
    env = ActionMasker(
        FlatActionWrapper(HybridEnv(task, max_steps=50)), lambda e: e.unwrapped.operator_mask()
    )
    model = MaskablePPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=2, seed=0, device="cpu")
    model.learn(256)
    model.save(str(root / "maskable.zip"))
    layer = torch.nn.Linear(len(task.atoms), len(task.operators))
    generator = torch.Generator().manual_seed(0)
    with torch.no_grad():
        layer.weight.copy_(torch.randn(layer.weight.shape, generator=generator))
        layer.bias.zero_()
    torch.jit.script(layer).save(str(root / "linear.pt"))


@pytest.fixture(scope="module")
def server(runs):
    view = ViewServer(Catalog((runs,), (ROOT / "docs" / "study",))).start()
    yield view
    view.stop()


def get(server: ViewServer, name: str, **params) -> dict:
    from urllib.parse import urlencode

    with urllib.request.urlopen(f"{server.url}api/{name}?{urlencode(params)}", timeout=60) as answer:
        return json.loads(answer.read())


def get_error(server: ViewServer, path: str) -> tuple[int, dict]:
    with pytest.raises(urllib.error.HTTPError) as caught:
        urllib.request.urlopen(f"{server.url}{path}", timeout=60)
    return caught.value.code, json.loads(caught.value.read())


@pytest.fixture(scope="module")
def run_parts(runs):
    from hybrid.learn.dqn import load_run

    return load_run(runs / "bw")  # task, config, agent, env


# -- the JSON answers ------------------------------------------------------------------------------
def test_listing_and_sources(server):
    listing = get(server, "listing")
    kitchen = next(d for d in listing["domains"] if d["name"] == "kitchen")
    assert "boil-water-paper" in kitchen["problems"]
    assert [(r["id"], r["kind"]) for r in listing["runs"]] == [(RUN, "dqn"), (GENERAL, "relational")]
    assert listing["runs"][0]["task"] == "kitchen/boil-water-paper"
    assert "study/boil-water-paper" in listing["reports"]
    assert listing["policies"] == POLICIES
    sources = [s["id"] for s in get(server, "sources", **TASK)["sources"]]
    assert sources == [
        f"run:{RUN}",
        *(f"policy:{p}" for p in POLICIES),
        "plan:boil-water.paper.plan",
        "optimal",
    ]
    # another problem of the domain: the run, the policy files (other atoms) and the plan file are not offered there
    assert [
        s["id"] for s in get(server, "sources", domain="kitchen", problem="make-ramen-paper")["sources"]
    ] == ["optimal"]


@pytest.fixture
def dropped_in_run(runs, tmp_path, monkeypatch):
    """The boil-water-paper run as if trained on a dropped-in copy of its problem, renamed
    (kitchen-copy/renamed, whose PDDL still names itself kitchen/boil-water-paper), on
    $HYBRID_DOMAINS as `hybrid domains` finds it; removed afterwards."""
    folder = tmp_path / "domains" / "kitchen-copy"
    (folder / "problems").mkdir(parents=True)
    shutil.copy(ROOT / "domains" / "kitchen" / "domain.pddl", folder / "domain.pddl")
    shutil.copy(
        ROOT / "domains" / "kitchen" / "problems" / "boil-water-paper.pddl",
        folder / "problems" / "renamed.pddl",
    )
    monkeypatch.setenv("HYBRID_DOMAINS", str(tmp_path / "domains"))
    copy = runs / "dropped"
    shutil.copytree(runs / "bw", copy)
    config = json.loads((copy / "config.json").read_text())
    config["source"] = {
        "domain": str(folder / "domain.pddl"),
        "problem": str(folder / "problems" / "renamed.pddl"),
    }
    (copy / "config.json").write_text(json.dumps(config))
    try:
        yield "runs/dropped"
    finally:
        shutil.rmtree(copy)


def test_the_listing_names_a_runs_task_as_hybrid_domains_lists_it(server, dropped_in_run, capsys):
    from hybrid.cli import main

    assert main(["domains", "--json"]) == 0
    listed = {
        f"{d['domain']}/{p['problem']}" for d in json.loads(capsys.readouterr().out) for p in d["problems"]
    }
    runs = {r["id"]: r for r in get(server, "listing")["runs"]}
    assert runs[dropped_in_run]["task"] == "kitchen-copy/renamed" in listed
    assert runs[dropped_in_run]["pddl_name"] == "kitchen/boil-water-paper"  # its PDDL's own name, beside
    assert runs[RUN]["task"] == "kitchen/boil-water-paper" in listed and runs[RUN]["pddl_name"] is None
    assert get(server, "curve", run=dropped_in_run)["task"] == "kitchen-copy/renamed"


def test_optimal_steps_follow_the_planner_and_v_star_is_the_runs_exact_values(server, runs):
    """Stepping the planner's choice reaches the goal in the optimal number of steps, every
    choice optimal, and V* at each state is the exact value hybrid train recorded along its
    reference plan (the same plan: both take the first optimal operator)."""
    saved = json.loads((runs / "bw" / "config.json").read_text())
    path, seen = [], []
    for _ in range(20):
        step = get(server, "step", **TASK, source="optimal", path=",".join(map(str, path)))
        seen.append(step)
        if step["goal"]:
            break
        assert step["chosen"]["judged"] == "optimal"
        assert step["chosen"]["operator"] in step["optimal_next"]
        path.append(step["chosen"]["index"])
    assert seen[-1]["goal"] and len(path) == saved["optimal_length"] == seen[0]["cost_to_go"]
    assert [s["cost_to_go"] for s in seen] == list(range(len(path), -1, -1))
    if [seen_step["chosen"]["operator"] for seen_step in seen[:-1]] == saved["reference_plan"]:
        assert [s["v_star"] for s in seen[:-1]] == pytest.approx(saved["exact_values"], abs=1e-4)
    assert seen[-1]["v_star"] == 0.0


def test_a_runs_step_shows_its_q_values_by_group_and_its_greedy_choice(server, run_parts):
    task, _config, agent, _env = run_parts
    step = get(server, "step", **TASK, source=f"run:{RUN}")
    groups = step["q_groups"]
    assert [g["group"] for g in groups] == list(agent.groups.names)
    assert [g["labels"] for g in groups] == [list(v) or ["-"] for v in agent.groups.vocabulary]
    vector = step["chosen"]["vector"]
    used = [g for g in groups if g["used"]]
    assert len(used) == 1 + agent.groups.schema_arity[vector[0]]
    for g, group in enumerate(used):  # the paper's greedy choice: each group's argmax (no mask)
        assert (
            group["chosen"] == vector[g] == max(range(len(group["values"])), key=group["values"].__getitem__)
        )
    every = [v for g in groups for v in g["values"]]
    assert step["max_q"]["global"] == pytest.approx(max(every), abs=1e-4)
    assert step["max_q"]["local"] == pytest.approx(max(groups[0]["values"]), abs=1e-4)
    assert step["chosen"]["action"] == agent.groups.describe(vector)
    assert sum(step["bits"]) == len(step["true_atoms"]) == len(task.describe(task.initial_state))


def test_the_episode_and_its_verdict_are_hybrid_checks(server, run_parts):
    """The rollout from the initial state is the run's greedy episode, and the verdict the
    comparator's on it, as `hybrid check RUNDIR` computes them."""
    from hybrid.compare import compare
    from hybrid.learn.dqn import greedy_episode

    task, _config, agent, env = run_parts
    episode = get(server, "episode", **TASK, source=f"run:{RUN}")
    expected = greedy_episode(env, agent)
    assert episode["actions"] == expected.actions
    assert episode["verdict"] == json.loads(json.dumps(compare(task, expected.plan_steps(task)).to_dict()))
    assert episode["ending"] in ("goal", "cycle", "stuck", "no action", "cap")
    assert (episode["ending"] == "goal") == expected.success


def test_the_check_graph_is_hybrid_validates_and_learns_check(server, run_parts):
    from hybrid.learn.check import check_policy as learn_check
    from hybrid.validate import AgentPolicy, check_policy

    task, _config, agent, _env = run_parts
    check = get(server, "check", **TASK, source=f"run:{RUN}")
    expected = check_policy(task, AgentPolicy(agent))
    assert check["states"] == expected.states == 118
    assert check["optimal"] == pytest.approx(expected.cost_optimal)
    assert check["reaches_goal"] == pytest.approx(expected.reaches_goal)
    assert check["optimal"] == pytest.approx(learn_check(task, agent).optimal)
    nodes = check["graph"]["nodes"]
    assert len(nodes) == 120
    counts = {
        kind: sum(n["outcome"] == kind for n in nodes) for kind in ("optimal", "longer", "fails", "goal")
    }
    assert counts["goal"] == 2
    assert {k: counts[k] for k in ("optimal", "longer", "fails")} == check["counts"]
    assert sum(check["counts"].values()) == 118
    assert all(n["x"] == n["distance"] for n in nodes)


@pytest.mark.parametrize("name", POLICIES)
def test_a_policy_file_steps_and_is_checked_as_hybrid_validate_does(server, runs, run_parts, name):
    """An SB3 model or a TorchScript module beside the runs: its choice in each state of its rollout
    is hybrid.validate's decision there, its scores are the adapter's on the applicable operators,
    and the page's check is hybrid.validate.check_policy of the loaded file."""
    from hybrid.sim import simulator_of
    from hybrid.validate import check_policy, decide, load_policy, policy_environment

    task = run_parts[0]
    policy = load_policy(runs.parent / name, task)
    env = policy_environment(task, policy.space)
    source = f"policy:{name}"
    episode = get(server, "episode", **TASK, source=source)
    state = task.initial_state
    for k in range(min(4, len(episode["path"]))):
        step = get(server, "step", **TASK, source=source, path=",".join(map(str, episode["path"][:k])))
        assert step["state"] == str(state)
        _, operator, scores = decide(policy, env, state)
        assert step["chosen"]["index"] == operator and episode["path"][k] == operator
        applicable = [op.name for op in task.operators if op.applicable(state)]
        shown = step["operator_scores"]
        assert shown["labels"] == applicable and shown["score"] == policy.score
        assert shown["values"][applicable.index(task.operators[operator].name)] == pytest.approx(
            float(np.prod(scores[operator])), abs=1e-4
        )
        state = simulator_of(task).successor(state, operator)
    check = get(server, "check", **TASK, source=source)
    expected = check_policy(task, policy)
    assert check["states"] == expected.states == 118
    assert check["optimal"] == pytest.approx(expected.cost_optimal)
    assert check["reaches_goal"] == pytest.approx(expected.reaches_goal)
    assert check["counts"]["optimal"] == sum(per.outcome == "optimal" for per in expected.per_state)


def test_a_general_policy_is_offered_on_its_domain_and_steps_as_it_chooses(server, runs):
    """The relational policy of issue 25: offered on every problem of its domain, its choice and
    its scores of each applicable operator as GeneralPolicy gives them, its rollout and check."""
    from hybrid.general import GeneralPolicy
    from hybrid.validate import check_policy

    policy = GeneralPolicy.load(runs / "general")
    blocks = {"domain": "blocksworld", "problem": "sussman"}
    sources = [s["id"] for s in get(server, "sources", **blocks)["sources"]]
    assert sources[0] == f"run:{GENERAL}" and f"run:{RUN}" not in sources
    assert f"run:{GENERAL}" not in [s["id"] for s in get(server, "sources", **TASK)["sources"]]
    view = Catalog().task_view(**blocks)
    task = view.task
    step = get(server, "step", **blocks, source=f"run:{GENERAL}")
    chosen = policy.choose(task, task.initial_state)
    assert step["chosen"]["operator"] == task.operators[chosen].name
    scores = step["operator_scores"]
    applicable = [op.name for op in task.operators if op.applicable(task.initial_state)]
    assert sorted(scores["labels"]) == sorted(applicable)
    assert scores["labels"][scores["chosen"]] == step["chosen"]["operator"]
    assert scores["values"][scores["chosen"]] == min(scores["values"])
    assert step["estimate"] == pytest.approx(float(policy.values(task, [task.initial_state])[0]), abs=1e-4)
    episode = get(server, "episode", **blocks, source=f"run:{GENERAL}")
    rollout = policy.rollout(task)
    assert episode["actions"] == [task.operators[op].name for op in rollout.plan]
    assert (episode["ending"] == "goal") == rollout.solved
    check = get(server, "check", **blocks, source=f"run:{GENERAL}")
    expected = check_policy(task, lambda state: policy.choose(task, state))
    assert check["optimal"] == pytest.approx(expected.cost_optimal) and check["states"] == expected.states
    status, answer = get_error(
        server, f"api/step?domain=kitchen&problem=boil-water-paper&source=run:{GENERAL}"
    )
    assert status == 400 and "not of the domain the policy was trained on" in answer["message"]


def test_a_plan_file_is_followed_and_judged_as_hybrid_compare_judges_it(server):
    from hybrid.compare import compare
    from hybrid.domains import resolve
    from hybrid.model import load_task
    from hybrid.plans import read_plan

    task = load_task(*resolve("kitchen", "boil-water-paper"))
    plan = read_plan(ROOT / "domains" / "kitchen" / "plans" / "boil-water.paper.plan", task)
    step = get(server, "step", **TASK, source="plan:boil-water.paper.plan")
    assert step["chosen"]["operator"] == "(move_to sink)" and step["q_groups"] is None
    episode = get(server, "episode", **TASK, source="plan:boil-water.paper.plan")
    assert episode["actions"] == [s.name for s in plan] and episode["ending"] == "goal"
    assert episode["verdict"] == json.loads(json.dumps(compare(task, plan).to_dict()))
    assert episode["verdict"]["optimal"] is False  # the paper's sequence turns the sink knob twice


def test_a_task_over_the_graph_limit_gets_counts_by_distance_and_a_list():
    """The large-task paths on a small task, by lowering the limits: over ``graph_limit`` states
    the check is counted by distance and its failures listed; over ``max_states`` the start
    states are hybrid check's seeded sample, distances A*'s, and V* is not known."""
    from hybrid.validate import start_states

    no_graph = Catalog(graph_limit=50)
    check = no_graph.check(**TASK, source="plan:boil-water.paper.plan")
    assert check["graph"] is None and "120 reachable states" in check["graph_reason"]
    assert sum(sum(layer[k] for k in ("optimal", "longer", "fails")) for layer in check["by_distance"]) == 118
    assert [layer["distance"] for layer in check["by_distance"]] == sorted(
        {layer["distance"] for layer in check["by_distance"]}
    )
    assert len(check["listed"]) == min(50, check["counts"]["longer"] + check["counts"]["fails"])
    assert all(item["outcome"] != "optimal" for item in check["listed"])

    sampled = Catalog(max_states=100, sample=30)
    view = sampled.task_view(**TASK)
    check = sampled.check(**TASK, source="optimal")
    expected = start_states(view.task, max_states=100, sample=30)
    assert check["sampled"] and check["states"] == len(expected.states) == 30 and check["optimal"] == 1.0
    assert check["graph"] is None and "more than 100 reachable states" in check["graph_reason"]
    step = sampled.step(**TASK, source="optimal", start=None, path=None)
    assert step["v_star"] is None and step["cost_to_go"] == 7 and step["chosen"]["judged"] == "optimal"


def test_curve_and_report(server, runs):
    curve = get(server, "curve", run=RUN)
    lines = (runs / "bw" / "metrics.jsonl").read_text().splitlines()
    assert len(curve["train"]) + len(curve["test"]) == len(lines)
    assert curve["optimal_length"] == 7
    report = get(server, "report", id="study/boil-water-paper")
    assert "<table>" in report["html"] and "fig8_values.png" in report["figures"]
    with urllib.request.urlopen(
        f"{server.url}report-file?id=study/boil-water-paper&name=fig8_values.png"
    ) as answer:
        assert answer.read(4) == b"\x89PNG"


@pytest.mark.parametrize(
    ("path", "says"),
    [
        ("api/step?domain=kitchen&problem=boil-water-paper&start=abc", "not a decimal number"),
        ("api/step?domain=kitchen&problem=boil-water-paper&source=magic", "unknown source"),
        ("api/step?domain=kitchen&problem=boil-water-paper&path=999", "has 8"),
        ("api/curve?run=elsewhere", "no run 'elsewhere'"),
        ("report-file?id=study/boil-water-paper&name=../report.json", "no such figure"),
        ("api/nothing", "no answer named"),
    ],
)
def test_bad_requests_say_what_is_wrong(server, path, says):
    status, answer = get_error(server, path)
    assert status == 400 and says in answer["message"]


def test_a_request_for_another_host_name_is_refused(server):
    """A page elsewhere that reaches the port under a name of its own (DNS rebinding) gets nothing."""
    request = urllib.request.Request(
        f"{server.url}api/listing", headers={"Host": f"evil.example:{server.port}"}
    )
    with pytest.raises(urllib.error.HTTPError) as caught:
        urllib.request.urlopen(request, timeout=30)
    assert caught.value.code == 403


def test_a_run_trained_while_the_server_runs_is_offered(server, runs):
    shutil.copytree(runs / "bw", runs / "later")
    try:
        assert [r["id"] for r in get(server, "listing")["runs"]] == [RUN, GENERAL, "runs/later"]
        assert get(server, "step", **TASK, source="run:runs/later")["q_groups"] is not None
    finally:
        shutil.rmtree(runs / "later")


# -- the command ------------------------------------------------------------------------------------
def _interruptible() -> None:
    # Ctrl-C as a terminal sends it: a shell's background job (as CI may be) inherits SIGINT ignored
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _hybrid(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "hybrid.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        preexec_fn=_interruptible,
    )


def test_the_command_prints_one_json_line_serves_and_ends_quietly_on_ctrl_c(runs):
    process = _hybrid("view", "--json", "--runs", str(runs))
    try:
        line = json.loads(process.stdout.readline())
        assert line["url"] == f"http://127.0.0.1:{line['port']}/" and line["runs"] == [RUN, GENERAL]
        with urllib.request.urlopen(line["url"], timeout=30) as answer:
            assert b"hybrid view" in answer.read()
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 0 and out == "" and err == ""


def test_sigterm_ends_the_command_quietly_too(runs):
    process = _hybrid("view", "--runs", str(runs))
    try:
        line = process.stdout.readline()
        assert line.startswith("hybrid view: http://127.0.0.1:") and "2 runs" in line
        process.terminate()
        out, err = process.communicate(timeout=30)
    finally:
        process.kill()
    assert process.returncode == 0 and out == "" and err == ""


def test_the_command_refuses_a_bad_port_and_a_busy_one(server):
    process = _hybrid("view", "--port", "70000")
    _, err = process.communicate(timeout=30)
    assert process.returncode == 2 and "--port must be between 0 and 65535" in err
    process = _hybrid("view", "--port", str(server.port), "--json")
    out, _ = process.communicate(timeout=30)
    assert (
        process.returncode == 2 and f"port {server.port} on 127.0.0.1 is in use" in json.loads(out)["message"]
    )


# -- the page in a browser ---------------------------------------------------------------------------
def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return None


@pytest.fixture(scope="module")
def browser():
    executable = os.environ.get("HYBRID_CHROMIUM") or _chromium()
    if executable is None:
        pytest.skip("no chromium here (Debian: apt-get install chromium; .ci/run installs it where apt can)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (it is in the dev extra)")
    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=executable, args=["--no-sandbox"])
        yield launched
        launched.close()


def _settled(page) -> None:
    """Wait until the page has drawn the answer to the latest click or choice (its ready flag: an
    answer to an earlier one that comes back later is dropped, not drawn)."""
    page.wait_for_function("document.body.dataset.ready === '1' && document.getElementById('busy').hidden")


@pytest.fixture
def page(browser, server):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(server.url)
    _settled(page)
    yield page
    page.close()
    assert errors == []


def test_the_page_steps_through_a_runs_policy(page, server):
    page.select_option("#domain", "kitchen")
    page.select_option("#problem", "boil-water-paper")
    page.select_option("#source", f"run:{RUN}")
    _settled(page)
    episode = get(server, "episode", **TASK, source=f"run:{RUN}")
    assert page.inner_text("#verdict") == episode["verdict_text"]
    steps = min(3, len(episode["actions"]))
    for k in range(steps):
        assert page.inner_text("#chosen-action") == episode["actions"][k]
        page.click("#step")
        _settled(page)
    assert page.locator("#trail li").all_inner_texts() == episode["actions"][:steps]
    assert page.inner_text("#where").startswith(f"step {steps} ")
    step = get(server, "step", **TASK, source=f"run:{RUN}", path=",".join(map(str, episode["path"][:steps])))
    assert page.inner_text("#chosen-judged") == step["chosen"]["judged"]
    labels = page.locator("#qbars svg text.qlabel").all_text_contents()
    assert labels == [label for group in step["q_groups"] for label in group["labels"]]
    assert "move_to" in labels and "kettle" in labels
    assert page.locator("#bits .bit.on").count() == len(step["true_atoms"])
    page.click("#back")
    _settled(page)
    assert page.locator("#trail li").count() == steps - 1


def test_the_policy_check_graph_starts_the_step_view_where_clicked(page):
    page.select_option("#source", f"run:{RUN}")
    _settled(page)
    page.click("button[data-tab=check]")
    page.wait_for_selector("#graph circle.node")
    assert page.locator("#graph circle.node").count() == 120
    assert "118 reachable start states" in page.inner_text("#check-summary")
    node = page.locator(
        "#graph circle.node[data-outcome=fails], #graph circle.node[data-outcome=longer]"
    ).first
    state = node.get_attribute("data-state")
    node.click()
    _settled(page)
    assert page.is_visible("#panel-step") and page.inner_text("#where").startswith("step 0 ")
    assert page.evaluate("view.start") == state


def test_the_learning_curve_and_the_study_report_tabs(page, server):
    page.select_option("#source", f"run:{RUN}")
    _settled(page)
    page.click("button[data-tab=curve]")
    page.wait_for_selector("#curve-return svg path")
    _settled(page)
    curve = get(server, "curve", run=RUN)
    assert page.inner_text("#curve-summary").startswith(f"{RUN} on kitchen/boil-water-paper: 300 iterations")
    assert page.locator("#curve-return svg circle").count() == len(curve["test"])  # one dot per test episode
    page.click("button[data-tab=report]")
    page.select_option("#report", "study/boil-water-paper")
    page.wait_for_selector("#report-body table")
    _settled(page)
    assert "Table 4: the fastest configurations" in page.inner_text("#report-body")
    figures = page.locator("#report-figures img")
    assert figures.count() == len(get(server, "report", id="study/boil-water-paper")["figures"])
    page.wait_for_function("[...document.querySelectorAll('#report-figures img')].every(i => i.complete)")
    assert page.evaluate(
        "[...document.querySelectorAll('#report-figures img')].every(i => i.naturalWidth > 0)"
    )


def test_the_page_names_a_dropped_in_runs_task_as_hybrid_domains_does(page, dropped_in_run):
    page.reload()
    _settled(page)
    labels = page.locator("#curve-run option").all_inner_texts()
    assert (
        f"{dropped_in_run} (kitchen-copy/renamed)" in labels and f"{RUN} (kitchen/boil-water-paper)" in labels
    )
    page.click("button[data-tab=curve]")
    page.select_option("#curve-run", dropped_in_run)
    page.wait_for_selector("#curve-return svg path")
    _settled(page)
    assert page.inner_text("#curve-summary").startswith(
        f"{dropped_in_run} on kitchen-copy/renamed (in its PDDL: kitchen/boil-water-paper): 300 iterations"
    )


def test_the_page_steps_through_a_policy_file_and_shows_its_probabilities(page, server):
    source = "policy:runs/maskable.zip"
    page.select_option("#domain", "kitchen")
    page.select_option("#problem", "boil-water-paper")
    page.select_option("#source", source)
    _settled(page)
    step = get(server, "step", **TASK, source=source)
    assert page.inner_text("#chosen-action") == step["chosen"]["action"]
    assert (
        page.inner_text("#qbars-title")
        == "MaskablePPO maskable.zip: its probability of each applicable operator"
    )
    assert page.locator("#qbars svg text.qlabel").all_text_contents() == step["operator_scores"]["labels"]
    page.click("#step")
    _settled(page)
    assert page.locator("#trail li").all_inner_texts() == [step["chosen"]["action"]]


def test_the_page_shows_a_general_policys_scores(page, server):
    page.select_option("#domain", "blocksworld")
    _settled(page)
    page.select_option("#problem", "sussman")
    _settled(page)
    assert page.locator("#source").input_value() == f"run:{GENERAL}"
    step = get(server, "step", domain="blocksworld", problem="sussman", source=f"run:{GENERAL}")
    assert page.inner_text("#chosen-action") == step["chosen"]["action"]
    assert page.locator("#qbars svg text.qlabel").all_text_contents() == step["operator_scores"]["labels"]
    assert "estimate of the cost to go" in page.inner_text("#values")
    page.click("#play")
    _settled(page)
    episode = get(server, "episode", domain="blocksworld", problem="sussman", source=f"run:{GENERAL}")
    assert page.locator("#trail li").all_inner_texts() == episode["actions"]


class _SlowCatalog(Catalog):
    """The view's catalog with each step of one source answered 2 s late (the other answers as
    they come): an earlier choice's answer that reaches the page after a later choice's."""

    slow_source = "policy:runs/maskable.zip"

    def step(self, domain, problem, source, start, path):
        import time

        if source == self.slow_source:
            time.sleep(2.0)
        return super().step(domain, problem, source, start, path)


def test_the_page_draws_the_latest_choice_when_an_earlier_answer_comes_later(browser, runs):
    slow = ViewServer(_SlowCatalog((runs,), (ROOT / "docs" / "study",))).start()
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    try:
        page.goto(slow.url)
        _settled(page)
        page.select_option("#source", _SlowCatalog.slow_source)  # its step answers 2 s late
        page.select_option("#source", "optimal")  # asked at once after it, answered first
        _settled(page)
        step = get(slow, "step", **TASK, source="optimal")
        assert page.evaluate("view.source") == "optimal"
        assert page.inner_text("#chosen-action") == step["chosen"]["action"]
        assert page.inner_text("#qbars-title") == "Q values of each action group"
        page.wait_for_timeout(2500)  # the slow answer has come back by now, and is dropped
        assert page.inner_text("#qbars-title") == "Q values of each action group"
        assert page.evaluate("document.body.dataset.ready") == "1"
    finally:
        page.close()
        slow.stop()


def test_an_ensemble_folder_is_listed_and_steps_as_a_general_policy(runs, tmp_path):
    """`hybrid train --ensemble K`'s folder: listed as a general policy of its domain, and its
    step is the ensemble's mean-value choice."""
    from hybrid.general import GeneralPolicy, PolicyEnsemble
    from hybrid.view.data import GeneralView, _is_general, _run_summary

    member = GeneralPolicy.load(runs / "general")
    folder = PolicyEnsemble([member, member]).save(tmp_path / "ens")
    assert _is_general(folder) and not _is_general(runs / "bw")
    summary = _run_summary(folder)
    assert summary["kind"] == "relational" and "blocksworld, an ensemble of 2" in summary["task"]
    view = Catalog().task_view(domain="blocksworld", problem="sussman")
    task = view.task
    choose = GeneralView(folder).chooser(task)
    assert choose(task.initial_state).operator == member.choose(task, task.initial_state)
