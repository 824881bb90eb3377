// Gridworld mode: demonstrate, learn live (server-sent events), compare, animate, export.
"use strict";
import { api, download, fmt, sessionId, status } from "./api.js";
import { drawAgent, drawArrows, drawColorbar, drawHeat, drawMacrocells, drawPath, scaleFor } from "./maps.js";
import { drawMarginChart, drawMixtureChart } from "./charts.js";

const KEYS = { ArrowUp: 0, w: 0, W: 0, ArrowRight: 1, d: 1, D: 1, ArrowDown: 2, s: 2, S: 2, ArrowLeft: 3, a: 3, A: 3 };
const $ = (id) => document.getElementById(id);
const g = { world: null, run: null, source: null, queue: Promise.resolve(), base: null, animation: null };

// ------------------------------------------------------------------ world
function macrocellOptions(size, selected) {
  const select = $("cfg-macro");
  select.innerHTML = "";
  for (let m = 1; m <= size; m++) {
    if (size % m || (size / m) ** 2 > 256 || m === size) continue;
    const option = new Option(`${m} (${(size / m) ** 2} features)`, m);
    option.selected = m === selected;
    select.add(option);
  }
  if (!selected) select.value = String({ 8: 2, 16: 4, 32: 4, 64: 8 }[size] || select.options[0].value);
}

function setWorld(world) {
  g.world = world;
  $("demo-count").textContent = `${world.n_trajectories} trajectories, ${world.n_transitions} steps`;
  $("slip-text").textContent = world.slip;
  drawWorld();
}

/** The world map: true reward, macrocells, recent trajectories and the one in progress. */
function drawWorld() {
  const w = g.world, canvas = $("map-world");
  const scale = scaleFor(w.true_rewards, "reward");
  drawHeat(canvas, w.size, w.true_rewards, scale);
  drawMacrocells(canvas, w.size, w.macrocell);
  const context = canvas.getContext("2d");
  for (const states of w.recent_trajectories) drawPath(context, w.size, canvas.width, states, "rgba(17,24,39,0.35)", 1.5);
  if (w.current) {
    drawPath(context, w.size, canvas.width, w.current.states, "#111827", 3);
    const s = w.current.states.at(-1);
    drawAgent(context, w.size, canvas.width, s % w.size, Math.floor(s / w.size), "#16a34a");
  }
  drawColorbar($("bar-world"), scale, "reward");
  g.base = null;
}

async function refresh() { setWorld(await api("/api/grid")); }

function enqueue(task) {
  g.queue = g.queue.then(task).catch(() => {});
  return g.queue;
}

function startAt(state) {
  return enqueue(async () => {
    const answer = await api("/api/grid/demo/start", state === null ? {} : { state });
    g.world.current = { states: [answer.state], actions: [] };
    status(`demonstrating from cell ${answer.state}: use the arrow keys or WASD`);
    drawWorld();
  });
}

function move(action) {
  return enqueue(async () => {
    if (!g.world.current) { status("click a cell (or press Space) to start a trajectory", true); return; }
    const answer = await api("/api/grid/demo/step", { action });
    g.world.current.states.push(answer.state);
    g.world.current.actions.push(answer.action);
    g.world.n_transitions += 1;
    $("demo-count").textContent = `${g.world.n_trajectories} trajectories (+1 in progress, ${answer.steps} steps)`;
    drawWorld();
  });
}

function keep() { return enqueue(async () => { setWorld(await api("/api/grid/demo/finish", {})); status("trajectory kept"); }); }

function onKey(event) {
  if (window.playground.tab !== "grid" || ["INPUT", "SELECT", "TEXTAREA"].includes(event.target.tagName)) return;
  if (event.key in KEYS) { event.preventDefault(); move(KEYS[event.key]); }
  else if (event.key === " ") { event.preventDefault(); startAt(null); }
  else if (event.key === "Enter") { event.preventDefault(); keep(); }
  else if (event.key === "Escape") enqueue(async () => setWorld(await api("/api/grid/demo/discard", {})));
}

function onClick(event) {
  const w = g.world, canvas = $("map-world"), box = canvas.getBoundingClientRect();
  const c = Math.floor(((event.clientX - box.left) / box.width) * w.size);
  const r = Math.floor(((event.clientY - box.top) / box.height) * w.size);
  if (c < 0 || r < 0 || c >= w.size || r >= w.size) return;
  canvas.focus();
  if ($("reward-paint").checked) {
    const per = w.size / w.macrocell, cell = Math.floor(r / w.macrocell) * per + Math.floor(c / w.macrocell);
    enqueue(async () => setWorld(await api("/api/grid/reward", { mode: "cell", cell, value: Number($("reward-value").value) })));
    return;
  }
  const state = r * w.size + c;
  if (w.current) {
    const s = w.current.states.at(-1), dr = r - Math.floor(s / w.size), dc = c - (s % w.size);
    const action = dr === -1 && dc === 0 ? 0 : dr === 0 && dc === 1 ? 1 : dr === 1 && dc === 0 ? 2 : dr === 0 && dc === -1 ? 3 : null;
    if (action !== null) { move(action); return; }
  }
  startAt(state);
}

// ------------------------------------------------------------------ runs
const MARGIN_CAPTIONS = {
  projection: "<b>Margin per iteration</b> <span class=\"muted\">t\u1d62 = \u2016\u03bc_E \u2212 \u03bc\u0304\u1d62\u2016: stops at \u03b5, or inside the noise floor</span>",
  max_margin: "<b>Margin per iteration</b> <span class=\"muted\">t\u1d62 = max over \u2016w\u2016 \u2264 1 of min\u2c7c w\u00b7(\u03bc_E \u2212 \u03bc\u2c7c): stops at \u03b5, or inside the noise floor</span>",
  mwal: "<b>MWAL's largest shortfall</b> <span class=\"muted\">max\u2c7c (\u03bc_E \u2212 mean \u03bc)\u2c7c, another quantity: MWAL runs all its iterations; \u03b5 only decides 'converged'</span>",
  maxent: "<b>MaxEnt's feature gap</b> <span class=\"muted\">\u2016\u03bc_E \u2212 \u03bc(\u03c0_\u03b8)\u2016: MaxEnt stops on its gradient and ignores \u03b5</span>",
};

function drawMargins() {
  const run = g.run;
  const eps = run.algorithm === "maxent" ? null : run.eps;
  const axis = { mwal: "largest shortfall", maxent: "feature gap" }[run.algorithm] || "margin t\u1d62";
  drawMarginChart($("chart-margin"), run.margins, eps, Math.min(run.max, Math.max(10, run.margins.length - 1)), { band: run.bands, axis, bandLabel: `noise floor: \u03b5 + ${run.z}\u00b7se(t)` });
}

function controls() {
  const active = g.run && !["done", "cancelled", "error"].includes(g.run.state);
  $("run-step").disabled = !active;
  $("run-resume").disabled = !active;
  $("run-cancel").disabled = !active;
  $("run-start").disabled = !!active;
  $("play").disabled = !g.run || g.run.iterations.length === 0;
  $("export-result").disabled = !g.run || g.run.state !== "done" || g.run.algorithm === "maxent";
}

function runText() {
  const run = g.run, n = run.iterations.length - 1;
  const words = { running: "computing", waiting: "paused: press step or run to the end", done: `done (${run.stopReason || ""})`, cancelled: "cancelled", error: `error: ${run.error || ""}` };
  $("run-state").textContent = `${run.algorithm}: iteration ${Math.max(n, 0)} of at most ${run.max} \u2014 ${words[run.state] || run.state}`;
}

async function startRun() {
  stopAnimation();
  const body = { algorithm: $("run-algorithm").value, eps: Number($("run-eps").value), max_iterations: Number($("run-max").value), mode: "step", stop_within_noise: $("run-noise").checked };
  let answer;
  try { answer = await api("/api/run/start", body); } catch { return; }
  g.run = { algorithm: body.algorithm, state: answer.state, max: body.max_iterations, eps: body.eps, z: answer.noise_z, iterations: [], margins: [], bands: [], header: null };
  $("iter-table").tBodies[0].innerHTML = "";
  for (const id of ["perf-mixture", "perf-ratio", "perf-best"]) $(id).textContent = "\u2013";
  $("episode").textContent = "";
  $("fps").textContent = "";
  $("margin-caption").innerHTML = MARGIN_CAPTIONS[body.algorithm];
  drawMargins();
  drawMixtureChart($("chart-mixture"), []);
  listen();
  controls();
  status("run started: press step (or run to the end)");
}

function listen() {
  if (g.source) g.source.close();
  const source = new EventSource(`/api/run/events?session=${encodeURIComponent(sessionId())}`);
  g.source = source;
  source.onmessage = (message) => onEvent(JSON.parse(message.data));
  source.onerror = () => { if (g.run && ["done", "cancelled", "error"].includes(g.run.state)) source.close(); };
}

function onEvent(event) {
  const run = g.run;
  if (!run) return;
  if (event.type === "start") {
    run.header = event;
    const scale = scaleFor(event.expert_occupancy, "occupancy");
    drawHeat($("map-expert"), g.world.size, event.expert_occupancy, scale);
    drawMacrocells($("map-expert"), g.world.size, g.world.macrocell);
    drawColorbar($("bar-expert"), scale, "\u00d7 busiest");
    $("perf-expert").textContent = fmt(event.expert_value);
    $("perf-demos").textContent = fmt(event.demonstrator_value);
    const total = 1 / (1 - g.world.gamma);
    const noise = event.expert_error_norm === null ? "one trajectory: no noise estimate" : `\u2016se(\u03bc_E)\u2016 = ${fmt(event.expert_error_norm, 3)}`;
    $("margin-note").textContent = `Units of \u03bc (sums to 1/(1\u2212\u03b3) = ${total.toFixed(0)}). \u03bc_E: ${event.n_trajectories} trajectories, ${noise}; the apprentice starts where they did (${event.start_cells} cells).`;
    const short = event.mu_expert_fraction < 0.95;
    $("margin-note").classList.toggle("warn", short);
    if (short) $("margin-note").textContent += ` Warning: the demonstrations are short, \u03bc_E holds ${(100 * event.mu_expert_fraction).toFixed(0)}% of the discounted time every policy has, so no policy can match it: demonstrate at least ${event.steps_for_95} steps each (or let the expert).`;
  } else if (event.type === "iteration") {
    run.iterations[event.iteration] = event;
    run.margins[event.iteration] = event.margin;
    run.bands[event.iteration] = run.z && event.margin_se !== null && event.margin_se !== undefined ? run.eps + run.z * event.margin_se : null;
    run.state = run.resumed ? "running" : "waiting";
    showIteration(event);
  } else if (event.type === "done") {
    run.state = "done";
    run.stopReason = event.stop_reason;
    run.done = event;
    drawMixtureChart($("chart-mixture"), event.mixture_weights);
    showPerformance(event.mixture_value);
    status(`run finished: ${event.stop_reason}; guarantee ${fmt(event.guarantee)}`);
    g.source.close();
  } else if (event.type === "cancelled" || event.type === "error") {
    run.state = event.type;
    run.error = event.message;
    status(event.type === "error" ? event.message : "run cancelled", event.type === "error");
    g.source.close();
  }
  runText();
  controls();
}

function showPerformance(value) {
  $("perf-mixture").textContent = fmt(value);
  const expert = g.run.header ? g.run.header.expert_value : null;
  $("perf-ratio").textContent = expert ? fmt(value / expert, 3) : "\u2013";
}

function showIteration(event) {
  const w = g.world;
  if (event.learned_rewards) {
    const scale = scaleFor(event.learned_rewards, "learned");
    drawHeat($("map-learned"), w.size, event.learned_rewards, scale);
    drawColorbar($("bar-learned"), scale, "w\u00b7\u03c6");
  } else {
    drawHeat($("map-learned"), w.size, null, scaleFor([0, 1], "reward"));
    $("bar-learned").textContent = "iteration 0: the initial, uniformly random policy";
  }
  drawMacrocells($("map-learned"), w.size, w.macrocell);
  drawArrows($("map-learned"), w.size, event.policy_actions);
  $("learned-iter").textContent = `(iteration ${event.iteration}: \u03c0${event.iteration} is optimal for it)`;
  const scale = scaleFor(event.occupancy, "occupancy");
  drawHeat($("map-apprentice"), w.size, event.occupancy, scale);
  drawMacrocells($("map-apprentice"), w.size, w.macrocell);
  drawColorbar($("bar-apprentice"), scale, "\u00d7 busiest");
  drawMargins();
  drawMixtureChart($("chart-mixture"), event.mixture_weights);
  showPerformance(event.mixture_value);
  $("perf-best").textContent = fmt(Math.max(...g.run.iterations.filter(Boolean).map((e) => e.value)));
  status(`iteration ${event.iteration}: margin ${fmt(event.margin)} (\u03b5 = ${g.run.eps})`);
  const row = $("iter-table").tBodies[0].insertRow(0);
  row.dataset.iteration = event.iteration;
  for (const [text, cls] of [[event.iteration, "i"], [fmt(event.margin), "margin"], [fmt(event.value, 3), "value"], [fmt(event.mixture_value, 3), "mixture"], [Math.round(event.seconds * 1000), "ms"]]) {
    const cell = row.insertCell();
    cell.textContent = text;
    cell.className = cls;
  }
}

async function command(path) {
  try { await api(path, { wait: false }); } catch { /* shown in the status line */ }
}

// ------------------------------------------------------------------ animation
function stopAnimation() {
  if (g.animation) cancelAnimationFrame(g.animation.frame);
  g.animation = null;
}

async function play() {
  stopAnimation();
  let episode;
  try { episode = await api("/api/run/rollout", { steps: 200 }); } catch { return; }
  drawWorld();
  const canvas = $("map-world"), base = document.createElement("canvas");
  base.width = canvas.width; base.height = canvas.height;
  base.getContext("2d").drawImage(canvas, 0, 0);
  const size = g.world.size, stepsPerSecond = 12, started = performance.now();
  const stats = { frames: 0, started, fps: 0 };
  window.playground.animation = stats;
  $("episode").textContent = `episode from policy \u03c0${episode.component}: return ${fmt(episode.episode_return, 3)} (this run); exact J(mixture) ${fmt(episode.mixture_value, 3)} vs expert ${fmt(episode.expert_value, 3)}`;
  const frame = (now) => {
    const t = ((now - started) / 1000) * stepsPerSecond;
    const k = Math.min(Math.floor(t), episode.states.length - 1), f = k + 1 < episode.states.length ? t - k : 0;
    const a = episode.states[k], b = episode.states[Math.min(k + 1, episode.states.length - 1)];
    const x = (a % size) * (1 - f) + (b % size) * f, y = Math.floor(a / size) * (1 - f) + Math.floor(b / size) * f;
    const context = canvas.getContext("2d");
    context.drawImage(base, 0, 0);
    drawPath(context, size, canvas.width, episode.states.slice(Math.max(0, k - 30), k + 1), "rgba(147,51,234,0.6)", 2.5);
    drawAgent(context, size, canvas.width, x, y, "#9333ea");
    stats.frames += 1;
    stats.fps = stats.frames / Math.max(1e-3, (now - started) / 1000);
    $("fps").textContent = `${stats.fps.toFixed(0)} frames/s`;
    if (k < episode.states.length - 1 && g.animation) g.animation.frame = requestAnimationFrame(frame);
    else stats.finished = true;
  };
  g.animation = { frame: requestAnimationFrame(frame) };
}

// ------------------------------------------------------------------ files
async function upload(input, path, done) {
  const file = input.files[0];
  input.value = "";
  if (!file) return;
  try { done(await api(path, file)); } catch { /* shown in the status line */ }
}

/** Wire the gridworld controls and draw the default world. */
export async function initGrid() {
  macrocellOptions(16, 4);
  $("cfg-size").addEventListener("change", () => macrocellOptions(Number($("cfg-size").value), 0));
  $("cfg-apply").addEventListener("click", () => enqueue(async () => {
    const body = { size: Number($("cfg-size").value), macrocell: Number($("cfg-macro").value), gamma: Number($("cfg-gamma").value), slip: Number($("cfg-slip").value), seed: Number($("cfg-seed").value) };
    setWorld(await api("/api/grid/config", body));
    g.run = null; controls(); $("episode").textContent = ""; status(`new ${body.size} \u00d7 ${body.size} world`);
  }));
  $("reward-random").addEventListener("click", () => enqueue(async () => setWorld(await api("/api/grid/reward", { mode: "random" }))));
  $("demo-start").addEventListener("click", () => startAt(null));
  $("demo-keep").addEventListener("click", keep);
  $("demo-discard").addEventListener("click", () => enqueue(async () => setWorld(await api("/api/grid/demo/discard", {}))));
  $("demo-clear").addEventListener("click", () => enqueue(async () => setWorld(await api("/api/grid/demo/clear", {}))));
  $("demo-expert").addEventListener("click", () => enqueue(async () => {
    const body = { m: Number($("expert-m").value) };
    if ($("expert-h").value !== "") body.horizon = Number($("expert-h").value);
    setWorld(await api("/api/grid/demo/expert", body));
    status("the optimal expert demonstrated");
  }));
  $("run-start").addEventListener("click", () => enqueue(startRun));
  $("run-algorithm").addEventListener("change", () => { $("run-eps").disabled = $("run-algorithm").value === "maxent"; });
  $("run-step").addEventListener("click", () => command("/api/run/step"));
  $("run-resume").addEventListener("click", () => { if (g.run) g.run.resumed = true; command("/api/run/resume"); });
  $("run-cancel").addEventListener("click", () => command("/api/run/cancel"));
  $("play").addEventListener("click", play);
  $("stop").addEventListener("click", () => { stopAnimation(); drawWorld(); });
  $("export-demos").addEventListener("click", () => download("/api/export/demonstrations", "demonstrations.npz"));
  $("export-result").addEventListener("click", () => download("/api/export/result", "result.zip"));
  $("import-demos").addEventListener("change", (e) => upload(e.target, "/api/import/demonstrations", (w) => { setWorld(w); status("demonstrations loaded"); }));
  $("import-result").addEventListener("change", (e) => upload(e.target, "/api/import/result", (r) => {
    g.run = { algorithm: r.algorithm, state: "done", max: r.margins.length - 1, eps: r.eps, iterations: [{}], margins: r.margins, bands: [], z: null, header: g.run && g.run.header };
    drawMargins();
    drawMixtureChart($("chart-mixture"), r.mixture_weights);
    $("perf-mixture").textContent = fmt(r.mixture_value);
    status(`result loaded: ${r.algorithm}, ${r.margins.length - 1} iterations, ${r.stop_reason}`);
    controls();
  }));
  $("map-world").addEventListener("click", onClick);
  document.addEventListener("keydown", onKey);
  drawMarginChart($("chart-margin"), [], null, 10);
  drawMixtureChart($("chart-mixture"), []);
  for (const id of ["map-learned", "map-expert", "map-apprentice"]) drawHeat($(id), 16, null, scaleFor([0, 1], "reward"));
  $("bar-learned").textContent = "start a run to see the learned reward";
  $("bar-expert").textContent = "start a run to see the demonstrations' visits";
  $("bar-apprentice").textContent = "start a run to see the apprentice's visits";
  await refresh();
  controls();
}
