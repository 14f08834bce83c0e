// hybrid view: the page's script. It asks the server's JSON answers (/api/...) and draws them as
// HTML and SVG; nothing is fetched from anywhere else. States travel as decimal strings.
"use strict";

const $ = (id) => document.getElementById(id);
const NS = "http://www.w3.org/2000/svg";
const COLOURS = { optimal: "#2f9e44", longer: "#e8a317", fails: "#d9381e", goal: "#3b6fd8", "dead end": "#555" };

const view = {
  domain: null, problem: null, source: "optimal", task: null,
  start: null, path: [], current: null, history: [], episode: null, check: null,
  listing: null, tab: "step",
  // each click or choice takes a new ticket; an answer that comes back for an older ticket is
  // dropped, so a slow answer to an earlier choice never draws over a later one
  ticket: 0,
};

// the page is "ready" (body's data-ready = 1) once the latest click or choice has drawn its answer
function current(ticket) {
  return ticket === view.ticket;
}

function escapeText(text) {
  return String(text).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" })[c]);
}

let pending = 0;
async function ask(name, params = {}) {
  const query = new URLSearchParams(params).toString();
  pending += 1;
  $("busy").hidden = false;
  try {
    const response = await fetch(`/api/${name}?${query}`);
    const data = await response.json();
    if (!response.ok) {
      throw new Error(data.message + (data.hint ? `\n  hint: ${data.hint}` : ""));
    }
    $("error").hidden = true;
    return data;
  } catch (error) {
    $("error").textContent = String(error.message || error);
    $("error").hidden = false;
    throw error;
  } finally {
    pending -= 1;
    $("busy").hidden = pending === 0;
  }
}

function context(extra = {}) {
  return { domain: view.domain, problem: view.problem, source: view.source, ...extra };
}

function svg(width, height, inner) {
  return `<svg xmlns="${NS}" width="${width}" height="${height}" viewBox="0 0 ${width} ${height}">${inner}</svg>`;
}

function fill(select, items, chosen) {
  select.innerHTML = items.map(([value, label]) =>
    `<option value="${escapeText(value)}"${value === chosen ? " selected" : ""}>${escapeText(label)}</option>`).join("");
}

// -- choosing what to look at --------------------------------------------------------------------
async function loadListing() {
  view.listing = await ask("listing");
  const withProblems = view.listing.domains.filter((d) => d.problems.length);
  fill($("domain"), withProblems.map((d) => [d.name, d.name]), "kitchen");
  fill($("curve-run"), view.listing.runs.filter((r) => r.kind !== "relational").map((r) => [r.id, `${r.id} (${r.task})`]));
  fill($("report"), view.listing.reports.map((r) => [r, r]));
  await chooseDomain();
}

async function chooseDomain() {
  view.domain = $("domain").value;
  const entry = view.listing.domains.find((d) => d.name === view.domain);
  fill($("problem"), entry.problems.map((p) => [p, p]), entry.problems.includes("boil-water-paper") ? "boil-water-paper" : entry.problems[0]);
  await chooseProblem();
}

async function chooseProblem() {
  const ticket = view.ticket;
  view.problem = $("problem").value;
  const answer = await ask("sources", { domain: view.domain, problem: view.problem });
  if (!current(ticket)) return;
  fill($("source"), answer.sources.map((s) => [s.id, s.label]), answer.sources[0].id);
  await chooseSource();
}

async function chooseSource() {
  const ticket = view.ticket;
  view.source = $("source").value;
  view.check = null;
  if (view.source.startsWith("run:")) {
    $("curve-run").value = view.source.slice(4);
  }
  // the task, and the first step and episode from its initial state, asked at once
  const [task, step, episode] = await Promise.all([ask("task", context()), ask("step", context()), ask("episode", context())]);
  if (!current(ticket)) return;
  view.task = task;
  begin(task.initial_state, step, episode);
  if (view.tab === "check") await showCheck();
  if (view.tab === "curve") await showCurve();
}

// -- stepping --------------------------------------------------------------------------------------
async function startFrom(state) {
  const ticket = view.ticket;
  const [step, episode] = await Promise.all([
    ask("step", context({ start: state })),
    ask("episode", context({ start: state })),
  ]);
  if (!current(ticket)) return;
  begin(state, step, episode);
}

function begin(state, step, episode) {
  view.start = state;
  view.path = [];
  view.history = [];
  view.episode = episode;
  showEpisode();
  showStep(step);
}

async function goTo(path) {
  const ticket = view.ticket;
  const step = await ask("step", context({ start: view.start, path: path.join(",") }));
  if (!current(ticket)) return;
  view.path = path;
  view.history = view.history.slice(0, path.length);
  showStep(step);
}

function stepPossible() {
  const c = view.current;
  return c && !c.goal && c.chosen.action !== null && view.path.length < 500;
}

async function stepOnce() {
  if (!stepPossible()) return false;
  await goTo([...view.path, view.current.chosen.index]);
  return true;
}

async function play() {
  const ticket = view.ticket;
  const seen = new Set([view.current.state]);
  while (stepPossible() && current(ticket)) {
    await stepOnce();
    if (seen.has(view.current.state)) break; // a greedy policy in a state it has seen repeats itself
    seen.add(view.current.state);
  }
}

function showStep(step) {
  view.current = step;
  view.history[view.path.length] = { v: step.v_star, local: step.max_q ? step.max_q.local : null, global: step.max_q ? step.max_q.global : null };
  const chosen = step.chosen;
  $("where").textContent = `step ${view.path.length} of this episode` + (step.goal ? ": the goal holds" : "");
  $("chosen-action").textContent = step.goal ? "(none: the goal holds)" : (chosen.action ?? "no action");
  const badge = $("chosen-judged");
  badge.textContent = chosen.judged;
  badge.className = "badge " + (chosen.judged === "optimal" || chosen.judged === "goal" ? chosen.judged : "bad");
  if (chosen.vector) {
    const groups = view.task.groups;
    const used = step.q_groups ? step.q_groups.filter((g) => g.used).length
      : (chosen.action || "()").replace(/[()]/g, "").trim().split(/\s+/).length;
    const parts = chosen.vector.slice(0, used).map((v, g) => `${groups.names[g]} = ${groups.vocabulary[g][v] ?? v}`);
    $("chosen-groups").textContent = "as a factored action: " + parts.join(", ");
  } else {
    $("chosen-groups").textContent = "";
  }
  $("optimal-next").textContent = step.goal ? "none: the goal holds" : (step.optimal_next.join(", ") || "none (a dead end)");
  const togo = step.cost_to_go === null ? "unknown" : step.cost_to_go;
  let values = `optimal cost to go: ${togo}`;
  values += step.v_star === null ? " · V*: the task is too large to enumerate"
    : ` · V* = ${step.v_star.toFixed(4)} (reward ${step.reward}, γ ${step.gamma})`;
  if (step.max_q) values += ` · max Q: local ${step.max_q.local.toFixed(4)}, global ${step.max_q.global.toFixed(4)}`;
  if (step.estimate !== null && step.estimate !== undefined) values += ` · the network's estimate of the cost to go: ${step.estimate.toFixed(3)}`;
  $("values").textContent = values;
  $("trail").innerHTML = view.path.map((op) => `<li>${escapeText(op >= 0 ? view.task.operators[op] : "(names no operator)")}</li>`).join("");
  $("back").disabled = view.path.length === 0;
  $("step").disabled = !stepPossible();
  $("play").disabled = !stepPossible();
  drawBits(step);
  drawTensor(step);
  drawQBars(step);
  drawFig8();
  markCurrent();
}

function showEpisode() {
  const e = view.episode;
  const ending = { goal: "reaches the goal", cycle: "comes back to a state it has been in (a cycle)",
    stuck: "chooses an action that does not apply, and would repeat it", "no action": "has no action here", cap: "runs into the step cap" }[e.ending];
  $("episode-ending").textContent = `From this start the policy takes ${e.actions.length} step${e.actions.length === 1 ? "" : "s"} and ${ending}.`;
  $("verdict").textContent = e.verdict_text;
}

// -- drawings --------------------------------------------------------------------------------------
function drawBits(step) {
  const goalAtoms = new Set(view.task.goal.flatMap((g) => g.holds));
  $("bits").innerHTML = `<div class="bits">` + view.task.atoms.map((atom, i) =>
    `<span class="bit${step.bits[i] ? " on" : ""}${goalAtoms.has(atom) ? " goal" : ""}" title="bit ${i}${goalAtoms.has(atom) ? ", a goal atom" : ""}">${step.bits[i]} ${escapeText(atom)}</span>`).join("") +
    `</div><p class="note">${step.true_atoms.length} of ${view.task.atoms.length} atoms true; outlined: the goal's atoms.</p>`;
}

function drawTensor(step) {
  const t = view.task.tensor;
  if (!t || !step.tensor) {
    $("tensor").innerHTML = `<p class="note">${escapeText(view.task.tensor_reason || "no tensor view")}</p>`;
    return;
  }
  const cell = 14;
  const figures = t.predicates.map((name, k) => {
    const [rows, cols] = t.axes[k];
    const left = 14 + 6.5 * Math.max(...rows.map((r) => r.length));
    const top = 14 + 6.5 * Math.max(...cols.map((c) => c.length));
    let inner = "";
    rows.forEach((r, i) => {
      inner += `<text x="${left - 4}" y="${top + i * cell + 11}" font-size="10" text-anchor="end">${escapeText(r)}</text>`;
      cols.forEach((c, j) => {
        const on = step.tensor[k][i][j];
        inner += `<rect x="${left + j * cell}" y="${top + i * cell}" width="${cell - 1}" height="${cell - 1}" fill="${on ? "#2e4f9e" : "#eef0f4"}"><title>(${escapeText([name, r, c].filter((x) => x !== "-").join(" "))}) = ${on}</title></rect>`;
      });
    });
    cols.forEach((c, j) => {
      inner += `<text transform="translate(${left + j * cell + 10},${top - 4}) rotate(-90)" font-size="10">${escapeText(c)}</text>`;
    });
    return `<figure><figcaption>${escapeText(name)}</figcaption>${svg(left + cols.length * cell + 4, top + rows.length * cell + 4, inner)}</figure>`;
  });
  $("tensor").innerHTML = figures.join("") +
    `<p class="note">predicate × argument 1 × argument 2 (shape ${t.shape.join(" × ")}), as in the paper's Fig. 9.</p>`;
}

function drawQBars(step) {
  const o = step.operator_scores;
  $("qbars-title").textContent = o ? (o.title || "The general policy's score of each applicable operator") : "Q values of each action group";
  if (o) {
    // a general policy or a policy file: one score per applicable operator
    step = { ...step, q_groups: [{ group: `${o.score} of each applicable operator (${o.rule || "the least is chosen"})`, labels: o.labels, values: o.values, chosen: o.chosen, used: true }] };
  }
  if (!step.q_groups) {
    $("qbars").innerHTML = `<p class="note">${view.source.startsWith("run:") ? "" : "Q values come with a run: pick a run as the policy. "}This source has no Q values.</p>`;
    return;
  }
  const all = step.q_groups.flatMap((g) => g.values);
  const low = Math.min(0, ...all), high = Math.max(0, ...all);
  const span = high - low || 1;
  const width = 220, row = 18;
  const labelWidth = Math.min(260, 12 + 6.5 * Math.max(...step.q_groups.flatMap((g) => g.labels.map((l) => l.length))));
  $("qbars").innerHTML = step.q_groups.map((group) => {
    let inner = "";
    const zero = labelWidth + ((0 - low) / span) * width;
    group.values.forEach((v, i) => {
      const x0 = labelWidth + ((Math.min(v, 0) - low) / span) * width;
      const w = Math.max(1, (Math.abs(v) / span) * width);
      const chosen = group.chosen === i;
      inner += `<text class="qlabel" x="${labelWidth - 6}" y="${i * row + 13}" font-size="11" text-anchor="end"${chosen ? ' font-weight="700"' : ""}>${escapeText(group.labels[i])}</text>`;
      inner += `<rect x="${x0}" y="${i * row + 3}" width="${w}" height="${row - 6}" fill="${chosen ? "#e8590c" : "#7b93c9"}"><title>${escapeText(group.labels[i])}: ${v}</title></rect>`;
      inner += `<text x="${labelWidth + width + 6}" y="${i * row + 13}" font-size="10">${v.toFixed(3)}</text>`;
    });
    inner += `<line x1="${zero}" x2="${zero}" y1="0" y2="${group.values.length * row}" stroke="#333" stroke-width="0.5"/>`;
    const note = group.used ? "" : " (not used by the chosen schema)";
    return `<div class="group${group.used ? "" : " unused"}"><h3>${escapeText(group.group)}${note}</h3>${svg(labelWidth + width + 50, group.values.length * row + 4, inner)}</div>`;
  }).join("") + (step.operator_scores ? "" : `<p class="note">Orange: the value the greedy policy picks in each group (schema first, then each argument group the schema uses).</p>`);
}

function lineChart(series, width, height, xLabel, yLabel) {
  // series: [{name, colour, points: [[x, y], ...], dashed}]
  const points = series.flatMap((s) => s.points).filter((p) => p[1] !== null && p[1] !== undefined);
  if (!points.length) return `<p class="note">nothing to draw yet</p>`;
  const xs = points.map((p) => p[0]), ys = points.map((p) => p[1]);
  const x0 = Math.min(...xs), x1 = Math.max(...xs, x0 + 1);
  let y0 = Math.min(...ys), y1 = Math.max(...ys);
  if (y1 - y0 < 1e-9) { y0 -= 0.5; y1 += 0.5; }
  const m = { l: 50, r: 200, t: 10, b: 34 };
  const X = (x) => m.l + ((x - x0) / (x1 - x0)) * (width - m.l - m.r);
  const Y = (y) => height - m.b - ((y - y0) / (y1 - y0)) * (height - m.t - m.b);
  let inner = `<line x1="${m.l}" y1="${height - m.b}" x2="${width - m.r}" y2="${height - m.b}" stroke="#333"/>` +
    `<line x1="${m.l}" y1="${m.t}" x2="${m.l}" y2="${height - m.b}" stroke="#333"/>`;
  for (const v of [y0, (y0 + y1) / 2, y1]) inner += `<text x="${m.l - 4}" y="${Y(v) + 4}" font-size="10" text-anchor="end">${v.toFixed(2)}</text>`;
  for (const v of [x0, Math.round((x0 + x1) / 2), x1]) inner += `<text x="${X(v)}" y="${height - m.b + 14}" font-size="10" text-anchor="middle">${v}</text>`;
  inner += `<text x="${(m.l + width - m.r) / 2}" y="${height - 4}" font-size="11" text-anchor="middle">${escapeText(xLabel)}</text>`;
  inner += `<text transform="translate(12,${(height - m.b) / 2}) rotate(-90)" font-size="11" text-anchor="middle">${escapeText(yLabel)}</text>`;
  series.forEach((s, k) => {
    const ps = s.points.filter((p) => p[1] !== null && p[1] !== undefined);
    if (!ps.length) return;
    const d = ps.map((p, i) => `${i ? "L" : "M"}${X(p[0]).toFixed(1)},${Y(p[1]).toFixed(1)}`).join("");
    inner += `<path d="${d}" fill="none" stroke="${s.colour}" stroke-width="1.8"${s.dashed ? ' stroke-dasharray="5,3"' : ""}/>`;
    if (s.dots !== false) ps.forEach((p) => { inner += `<circle cx="${X(p[0])}" cy="${Y(p[1])}" r="2.5" fill="${s.colour}"/>`; });
    inner += `<rect x="${width - m.r + 10}" y="${m.t + k * 16}" width="12" height="3" fill="${s.colour}"/><text x="${width - m.r + 26}" y="${m.t + k * 16 + 5}" font-size="11">${escapeText(s.name)}</text>`;
  });
  return svg(width, height, inner);
}

function drawFig8() {
  const h = view.history;
  const series = [{ name: "V* (exact)", colour: "#2f9e44", points: h.map((p, i) => [i, p ? p.v : null]) }];
  if (h.some((p) => p && p.local !== null)) {
    series.push({ name: "max Q, local", colour: "#e8590c", points: h.map((p, i) => [i, p ? p.local : null]) });
    series.push({ name: "max Q, global", colour: "#7b93c9", dashed: true, points: h.map((p, i) => [i, p ? p.global : null]) });
  }
  $("fig8").innerHTML = lineChart(series, 420, 200, "step of the episode", "value");
}

// -- the policy check --------------------------------------------------------------------------------
async function showCheck() {
  const ticket = view.ticket;
  const c = view.check || (await ask("check", context()));
  if (!current(ticket)) return;
  view.check = c;
  const share = (x) => (100 * x).toFixed(1) + "%";
  $("check-summary").textContent = `${c.policy}: from ${c.states} ${c.sampled ? "sampled" : "reachable"} start states, ` +
    `${share(c.reaches_goal)} reach the goal, ${share(c.optimal)} optimally ` +
    `(${c.counts.optimal} optimal, ${c.counts.longer} longer, ${c.counts.fails} fail)` +
    (c.dead_ends ? `; ${c.dead_ends} dead ends` : "") + ". Click a state to start the Step view there.";
  if (c.graph) {
    drawGraph(c.graph);
    $("by-distance").innerHTML = "";
    $("listed").innerHTML = "";
  } else {
    $("graph").innerHTML = `<p class="note">${escapeText(c.graph_reason)}: the outcomes by distance to the goal, and the first start states that are not optimal.</p>`;
    drawByDistance(c.by_distance);
    $("listed").innerHTML = c.listed.map((s) =>
      `<li data-state="${s.state}">${escapeText(s.outcome)} at distance ${s.distance}: ${escapeText(s.atoms.join(" "))}</li>`).join("");
    for (const li of $("listed").querySelectorAll("li")) li.onclick = userAction(() => startFromGraph(li.dataset.state));
  }
}

function drawGraph(graph) {
  const layers = Math.max(...graph.nodes.map((n) => n.x)) + 1;
  const rows = Math.max(...graph.nodes.map((n) => n.y)) + 1;
  const dx = Math.max(28, Math.min(90, 1100 / Math.max(1, layers)));
  const dy = Math.max(7, Math.min(22, 700 / Math.max(1, rows)));
  const pos = graph.nodes.map((n) => [40 + (n.x < 0 ? layers : n.x) * dx, 24 + n.y * dy]);
  let inner = "";
  for (const [a, b] of graph.edges) {
    inner += `<line x1="${pos[a][0]}" y1="${pos[a][1]}" x2="${pos[b][0]}" y2="${pos[b][1]}" stroke="#9aa3b5" stroke-opacity="0.25"/>`;
  }
  for (let d = 0; d < layers; d++) inner += `<text x="${40 + d * dx}" y="12" font-size="10" text-anchor="middle">${d}</text>`;
  graph.nodes.forEach((n, i) => {
    const initial = n.state === graph.initial;
    inner += `<circle class="node" data-state="${n.state}" data-outcome="${escapeText(n.outcome)}" cx="${pos[i][0]}" cy="${pos[i][1]}" r="${initial ? 6 : 4.5}" fill="${COLOURS[n.outcome]}" stroke="${initial ? "#000" : "none"}"><title>${escapeText(n.outcome)}, ${n.distance ?? "no"} steps to the goal${initial ? " (the initial state)" : ""}: ${escapeText(n.atoms)}</title></circle>`;
  });
  const width = 80 + layers * dx, height = 40 + rows * dy;
  $("graph").innerHTML = svg(width, height, inner) + `<p class="note">Columns: optimal steps to the goal. Outlined: the initial state.</p>`;
  for (const circle of $("graph").querySelectorAll("circle.node")) circle.onclick = userAction(() => startFromGraph(circle.dataset.state));
  markCurrent();
}

function drawByDistance(layers) {
  const width = 640, row = 18, label = 90;
  const most = Math.max(...layers.map((l) => l.optimal + l.longer + l.fails), 1);
  let inner = "";
  layers.forEach((l, i) => {
    let x = label;
    inner += `<text x="${label - 6}" y="${i * row + 13}" font-size="11" text-anchor="end">${l.distance} steps</text>`;
    for (const kind of ["optimal", "longer", "fails"]) {
      const w = (l[kind] / most) * (width - label - 60);
      if (w > 0) inner += `<rect x="${x}" y="${i * row + 3}" width="${w}" height="${row - 6}" fill="${COLOURS[kind]}"><title>${kind}: ${l[kind]}</title></rect>`;
      x += w;
    }
    inner += `<text x="${x + 4}" y="${i * row + 13}" font-size="10">${l.optimal + l.longer + l.fails}</text>`;
  });
  $("by-distance").innerHTML = svg(width, layers.length * row + 6, inner);
}

function markCurrent() {
  if (!view.current) return;
  for (const circle of document.querySelectorAll("#graph circle.node")) {
    const here = circle.dataset.state === view.current.state;
    circle.setAttribute("stroke", here ? "#000" : (circle.dataset.state === view.task.initial_state ? "#000" : "none"));
    circle.setAttribute("stroke-width", here ? "3" : "1");
  }
}

async function startFromGraph(state) {
  switchTab("step");
  await startFrom(state);
}

// -- the learning curve and the study report -------------------------------------------------------------
async function showCurve() {
  const run = $("curve-run").value;
  if (!run) {
    $("curve-summary").textContent = "No run folders here: start `hybrid view --runs DIR` on the folders `hybrid train --out` writes.";
    $("curve-return").innerHTML = $("curve-length").innerHTML = "";
    return;
  }
  const ticket = view.ticket;
  const c = await ask("curve", { run });
  if (!current(ticket)) return;
  const optimalShare = c.policy_optimal === null || c.policy_optimal === undefined ? "" : `; its policy check (by hybrid train): optimal from ${(100 * c.policy_optimal).toFixed(1)}% of ${c.policy_states} start states`;
  const pddlName = c.pddl_name ? ` (in its PDDL: ${c.pddl_name})` : "";
  $("curve-summary").textContent = `${c.run} on ${c.task}${pddlName}: ${c.iterations ?? "?"} iterations, stopped: ${c.stopped ?? "?"}${optimalShare}; optimum ${c.optimal_length} steps.`;
  $("curve-return").innerHTML = lineChart([
    { name: "training episodes", colour: "#9aa3b5", dots: false, points: c.train.map((r) => [r[0], r[1]]) },
    { name: "greedy test episodes", colour: "#e8590c", points: c.test.map((r) => [r[0], r[1]]) },
    { name: "optimal plan's return", colour: "#2f9e44", dashed: true, dots: false,
      points: c.reference_return === null ? [] : [[0, c.reference_return], [Math.max(1, ...c.train.map((r) => r[0]), ...c.test.map((r) => r[0])), c.reference_return]] },
  ], 760, 240, "iteration", "return");
  $("curve-length").innerHTML = lineChart([
    { name: "test episode length", colour: "#e8590c", points: c.test.map((r) => [r[0], r[2]]) },
    { name: "optimal length", colour: "#2f9e44", dashed: true, dots: false,
      points: [[0, c.optimal_length], [Math.max(1, ...c.test.map((r) => r[0])), c.optimal_length]] },
  ], 760, 220, "iteration", "steps");
}

async function showReport() {
  const id = $("report").value;
  if (!id) {
    $("report-body").innerHTML = `<p class="note">No report folders here: start <code>hybrid view --reports DIR</code>.</p>`;
    return;
  }
  const ticket = view.ticket;
  const r = await ask("report", { id });
  if (!current(ticket)) return;
  const base = `/report-file?id=${encodeURIComponent(id)}&name=`;
  $("report-figures").innerHTML = r.figures.map((f) => `<img alt="${escapeText(f)}" title="${escapeText(f)}" src="${base}${encodeURIComponent(f)}">`).join("");
  $("report-body").innerHTML = r.html; // escaped by the server's markdown reader
}

// -- tabs and wiring ------------------------------------------------------------------------------
function switchTab(tab) {
  view.tab = tab;
  for (const button of document.querySelectorAll("button.tab")) button.classList.toggle("active", button.dataset.tab === tab);
  for (const panel of document.querySelectorAll(".panel")) panel.hidden = panel.id !== `panel-${tab}`;
}

async function openTab(tab) {
  switchTab(tab);
  if (tab === "check") await showCheck();
  if (tab === "curve") await showCurve();
  if (tab === "report") await showReport();
}

function userAction(action) {
  // a click or a choice: a new ticket, the page not ready until this action (if still the latest)
  // has drawn what it asked for; an error is on the page already
  return () => {
    const ticket = ++view.ticket;
    document.body.dataset.ready = "0";
    return action()
      .catch(() => {})
      .finally(() => {
        if (current(ticket)) document.body.dataset.ready = "1";
      });
  };
}

window.addEventListener("DOMContentLoaded", () => {
  $("domain").onchange = userAction(chooseDomain);
  $("problem").onchange = userAction(chooseProblem);
  $("source").onchange = userAction(chooseSource);
  $("restart").onclick = userAction(() => startFrom(view.start));
  $("back").onclick = userAction(() => goTo(view.path.slice(0, -1)));
  $("step").onclick = userAction(stepOnce);
  $("play").onclick = userAction(play);
  $("curve-run").onchange = userAction(showCurve);
  $("report").onchange = userAction(showReport);
  for (const button of document.querySelectorAll("button.tab")) button.onclick = userAction(() => openTab(button.dataset.tab));
  userAction(loadListing)();
});
