// Highway mode: drive the paper's highway (server-side exact model), keep the drive, learn it,
// and watch the learned mixture drive next to a replay of yours.
"use strict";
import { api, fmt, status } from "./api.js";
import { drawMarginChart, drawWeightsChart } from "./charts.js";

const $ = (id) => document.getElementById(id);
// Lateral position -> the action that steers there (0 left, 1 middle, 2 right lane, 3 off-left, 4 off-right).
const ACTION_OF_POSITION = [3, 0, 1, 2, 4];
const POSITION_OF_ACTION = [1, 2, 3, 0, 4];
const REL_MIN = -7, REL_MAX = 2, COLLISION_FEATURE = 12;
const h = {
  info: null, drive: null, target: 2, pace: 10, length: 1200, frames: null, learn: null, selected: null,
  views: {}, fpsFrames: 0, fpsStart: 0, fps: 0, queue: Promise.resolve(),
};

function enqueue(task) { h.queue = h.queue.then(task).catch(() => {}); return h.queue; }

// ------------------------------------------------------------------ drawing
/** Draw one road at fraction f of the step from frame a to frame b. */
function drawRoad(canvas, a, b, f, label) {
  const ctx = canvas.getContext("2d"), W = canvas.width, H = canvas.height;
  const col = W / 5, cell = H / (REL_MAX - REL_MIN + 2.2), ownY = (0 - REL_MIN + 0.6) * cell;
  ctx.fillStyle = "#4d7c0f"; ctx.fillRect(0, 0, W, H);
  ctx.fillStyle = "#6b7280"; ctx.fillRect(col, 0, 3 * col, H);
  ctx.fillStyle = "#f9fafb";
  const shift = (f * cell) % (cell);
  for (const lane of [2, 3]) for (let y = -cell + shift; y < H; y += cell) ctx.fillRect(lane * col - 1.5, y, 3, cell * 0.45);
  ctx.fillStyle = "#fde047"; ctx.fillRect(col - 2, 0, 3, H); ctx.fillRect(4 * col - 1, 0, 3, H);
  if (!b) return;
  const yOf = (rel) => ownY + rel * cell;
  const car = (x, y, colour) => {
    ctx.fillStyle = colour;
    ctx.beginPath(); ctx.roundRect(x - col * 0.32, y - cell * 0.42, col * 0.64, cell * 0.84, 6); ctx.fill();
    ctx.fillStyle = "rgba(255,255,255,0.6)"; ctx.fillRect(x - col * 0.22, y - cell * 0.28, col * 0.44, cell * 0.18);
  };
  // b's cars slide from one cell ahead (rel - 1) to rel; a's cars at +2 leave at the bottom.
  b.cars.forEach((rel, lane) => { if (rel !== null) car((lane + 1.5) * col, yOf(rel - 1 + f), "#dc2626"); });
  if (a) a.cars.forEach((rel, lane) => { if (rel === REL_MAX) car((lane + 1.5) * col, yOf(rel + f), "#dc2626"); });
  const from = a ? a.position : b.position, x = (from + (b.position - from) * f + 0.5) * col;
  const lane = b.position - 1, hit = lane >= 0 && lane < 3 && b.cars[lane] === 0;
  car(x, ownY, hit ? "#f59e0b" : "#2563eb");
  if (hit) { ctx.fillStyle = "#fef08a"; ctx.font = "bold 13px system-ui"; ctx.textAlign = "center"; ctx.fillText("collision", x, ownY + cell * 0.9); }
  if (label) { ctx.fillStyle = "rgba(17,24,39,0.75)"; ctx.fillRect(0, 0, W, 20); ctx.fillStyle = "#f9fafb"; ctx.font = "12px system-ui"; ctx.textAlign = "left"; ctx.fillText(label, 6, 14); }
}

function clock(steps) {
  const seconds = Math.floor(steps / h.pace);
  return `${Math.floor(seconds / 60)}:${String(seconds % 60).padStart(2, "0")}`;
}

// ------------------------------------------------------------------ the animation loop
function frameLoop(now) {
  h.fpsFrames += 1;
  if (now - h.fpsStart > 1000) {
    h.fps = (h.fpsFrames * 1000) / (now - h.fpsStart); h.fpsStart = now; h.fpsFrames = 0;
    $("hw-fps").textContent = `${h.fps.toFixed(0)} frames/s`;
  }
  window.playground.highway.fps = h.fps;
  const period = 1000 / h.pace;
  const d = h.drive;
  if (d && d.running && !d.pending && now - d.tickStart >= period) tick(now);
  if (d) {
    if (d.running) d.frames += 1;
    const f = Math.min(1, (now - d.tickStart) / period);
    drawRoad($("hw-road"), d.prev, d.cur, d.running ? f : 1, `you \u2014 ${clock(d.cur.t)} / ${clock(h.length)}`);
  }
  for (const [id, view] of Object.entries(h.views)) {
    const t = ((now - view.start) / period) * view.speed, k = Math.min(Math.floor(t), view.frames.length - 1);
    const f = k + 1 < view.frames.length ? t - k : 1;
    const a = view.frames[k], b = view.frames[Math.min(k + 1, view.frames.length - 1)];
    drawRoad($(id), a, b, f, `${view.label} \u2014 ${clock(k)}`);
    if (k >= view.frames.length - 1) delete h.views[id];
  }
  requestAnimationFrame(frameLoop);
}

async function tick(now) {
  const d = h.drive;
  d.pending = true;
  try {
    const next = await api("/api/highway/drive/step", { action: ACTION_OF_POSITION[h.target] });
    d.prev = d.cur; d.cur = next; d.tickStart = Math.max(d.tickStart + 1000 / h.pace, now);
    const lane = next.position - 1;
    if (lane >= 0 && lane < 3 && next.cars[lane] === 0) d.collisions += 1;
    d.positions[next.position] += 1;
    showDriveStats();
    window.playground.highway.state = { ...next, target: h.target };
    if (next.t >= h.length) { stopClock(d); status("time is up: keep the drive (or discard it)"); controls(); }
  } catch { stopClock(d); controls(); }
  d.pending = false;
}

function showDriveStats() {
  const d = h.drive;
  if (!d) return;
  const n = Math.max(1, d.cur.t + 1), p = d.positions;
  $("hw-clock").textContent = `${clock(d.cur.t)} / ${clock(h.length)} (${d.cur.t} steps)`;
  $("hw-live").textContent = `collisions ${d.collisions}; left ${(p[1] / n).toFixed(2)}, middle ${(p[2] / n).toFixed(2)}, right ${(p[3] / n).toFixed(2)}, off-road ${((p[0] + p[4]) / n).toFixed(2)}`;
}

// ------------------------------------------------------------------ driving
function setTarget(position) {
  h.target = Math.max(0, Math.min(4, position));
  for (const button of document.querySelectorAll(".hw-action")) button.classList.toggle("active", Number(button.dataset.position) === h.target);
  if (window.playground.highway.state) window.playground.highway.state.target = h.target;
}

/** Stop a drive's clock, and record the frames per second drawn while it ran. */
function stopClock(d) {
  if (d.running) d.ran += performance.now() - d.resumed;
  d.running = false;
  window.playground.highway.driveFps = d.ran > 0 ? (1000 * d.frames) / d.ran : 0;
}

async function startDrive() {
  delete h.views["hw-road"];
  window.playground.highway.driveFps = undefined;
  h.pace = Number($("hw-pace").value);
  h.length = Math.round(Number($("hw-length").value) * h.pace);
  const first = await api("/api/highway/drive/start", {});
  h.drive = { prev: null, cur: first, running: true, pending: false, tickStart: performance.now(), collisions: 0, positions: [0, 0, 1, 0, 0], frames: 0, ran: 0, resumed: performance.now() };
  window.playground.highway.state = { ...first, target: 2 };
  setTarget(2);
  $("hw-road").focus();
  status("driving: \u2190 \u2192 change lane (or the buttons); Space pauses");
  controls();
}

function togglePause() {
  const d = h.drive;
  if (!d || d.cur.t >= h.length) return;
  if (d.running) stopClock(d);
  else { d.running = true; d.resumed = performance.now(); }
  d.tickStart = performance.now();
  status(d.running ? "driving" : "paused: Space (or \u25b6) to go on; keep or discard");
  controls();
}

async function settle() {
  if (h.drive) stopClock(h.drive);
  while (h.drive && h.drive.pending) await new Promise((resolve) => setTimeout(resolve, 5));
}

async function keep() {
  await settle();
  const info = await api("/api/highway/drive/keep", {});
  h.drive = null;
  window.playground.highway.state = null;
  setInfo(info);
  h.selected = info.drives.length - 1;
  drawTable();
  status("drive kept: press learn");
  controls();
}

async function discard() {
  await settle();
  setInfo(await api("/api/highway/drive/discard", {}));
  h.drive = null;
  window.playground.highway.state = null;
  drawRoad($("hw-road"), null, null, 0);
  status("drive discarded");
  controls();
}

function onKey(event) {
  if (window.playground.tab !== "highway" || ["INPUT", "SELECT", "TEXTAREA"].includes(event.target.tagName)) return;
  if (event.key === "ArrowLeft" || event.key === "a" || event.key === "A") { event.preventDefault(); setTarget(h.target - 1); }
  else if (event.key === "ArrowRight" || event.key === "d" || event.key === "D") { event.preventDefault(); setTarget(h.target + 1); }
  else if (event.key >= "1" && event.key <= "5") setTarget(Number(event.key) - 1);
  else if (event.key === " ") { event.preventDefault(); if (!h.drive) enqueue(startDrive); else togglePause(); }
  else if (event.key === "Enter" && h.drive) { event.preventDefault(); enqueue(keep); }
  else if (event.key === "Escape" && h.drive) enqueue(discard);
}

// ------------------------------------------------------------------ drives and the table
function setInfo(info) {
  h.info = info;
  window.playground.highway.drives = info.drives;
  if (h.selected === null || h.selected >= info.drives.length) h.selected = info.drives.length - 1;
}

function rowCells(row, values, se, className) {
  const tr = document.createElement("tr");
  if (className) tr.className = className;
  for (const [k, v] of values.entries()) {
    const td = document.createElement("td");
    td.textContent = fmt(v, 3);
    if (se) td.title = `\u00b1 ${fmt(se[k], 3)} (standard error, batch means)`;
    tr.appendChild(td);
  }
  tr.prepend(row);
  return tr;
}

function drawTable() {
  const body = $("hw-table").tBodies[0];
  body.innerHTML = "";
  if (!h.info || !h.info.drives.length) {
    body.innerHTML = `<tr><td colspan="8" class="muted">no drive yet: drive, or let a preset style drive</td></tr>`;
    return;
  }
  h.info.drives.forEach((drive, index) => {
    const head = document.createElement("th");
    head.innerHTML = `<label><input type="radio" name="hw-drive" value="${index}" ${index === h.selected ? "checked" : ""}> ${drive.name}</label> <span class="muted">${drive.steps}</span>`;
    head.querySelector("input").addEventListener("change", () => { h.selected = index; });
    const tr = rowCells(head, drive.row, drive.row_se, "drive");
    tr.dataset.name = drive.name;
    body.appendChild(tr);
    const learned = h.learn && h.learn.drive === drive.name ? h.learn : null;
    if (learned) {
      const th = document.createElement("th");
      th.innerHTML = `&#8627; learned mixture <span class="muted">(${learned.algorithm}, ${learned.iterations} it.)</span>`;
      body.appendChild(rowCells(th, learned.mixture_row, null, "learned"));
      if (learned.episode) {
        const ep = document.createElement("th");
        ep.innerHTML = `&#8627; the episode shown <span class="muted">(one draw)</span>`;
        body.appendChild(rowCells(ep, learned.episode.row, null, "episode"));
      }
    }
  });
}

async function runPreset(style) {
  status(`the planned ${style} expert drives ${h.info.default_steps} steps\u2026`);
  setInfo(await api("/api/highway/preset", { style }));
  h.selected = h.info.drives.length - 1;
  drawTable();
  status(`${style}: demonstrated by its planned expert; press learn`);
  controls();
}

// ------------------------------------------------------------------ learning
const CAPTIONS = {
  projection: "Margin t\u1d62 = \u2016\u03bc_E \u2212 \u03bc\u0304\u1d62\u2016\u2082 (projection): stops at \u03b5 or inside the noise floor",
  max_margin: "Margin t\u1d62 = max over \u2016w\u2016\u2082 \u2264 1 of min\u2c7c w\u00b7(\u03bc_E \u2212 \u03bc\u2c7c) (max-margin): stops at \u03b5 or inside the noise floor",
  mwal: "MWAL's margin max\u2c7c |\u03bc_E \u2212 mean \u03bc|\u2c7c (largest shortfall of one feature): it runs all T iterations; \u03b5 only sets 'converged'",
};

function showLearning(answer) {
  const learn = h.learn;
  const { events, ...state } = answer;
  for (const event of events) learn.events[event.iteration] = event;
  Object.assign(learn, state);
  const margins = learn.events.map((e) => e.margin);
  const band = learn.events.map((e) => (e.margin_se === null ? null : answer.eps + answer.z * e.margin_se));
  $("hw-margin-caption").textContent = CAPTIONS[answer.algorithm];
  drawMarginChart($("hw-margin"), margins, answer.eps, Math.max(10, margins.length - 1), { band, axis: answer.algorithm === "mwal" ? "largest shortfall" : "margin t\u1d62", bandLabel: `noise floor: \u03b5 + ${answer.z}\u00b7se(t)` });
  const last = learn.events.filter(Boolean).at(-1);
  const withWeights = learn.events.filter((e) => e && e.weights).at(-1);
  drawWeightsChart($("hw-weights"), withWeights ? withWeights.weights : null, h.info.features, [COLLISION_FEATURE]);
  $("hw-weights-caption").textContent = withWeights ? `Learned reward weights w${withWeights.iteration} per feature (the reward \u03c0${withWeights.iteration} is optimal for)` : "Learned reward weights per feature";
  const words = answer.finished ? `done: ${answer.stop_reason}` : "paused: step or run to the end";
  $("hw-run-state").textContent = `${answer.algorithm} on ${answer.drive}: iteration ${answer.iterations} of at most ${answer.max_iterations}, margin ${fmt(last.margin, 3)} \u2014 ${words}. |\u03bc(mixture) \u2212 \u03bc_E| = ${fmt(answer.mixture_distance, 3)}, noise of \u03bc_E ${fmt(answer.expert_error_norm, 3)} (units of \u03bc)`;
  window.playground.highway.learn = { ...answer, margins };
  drawTable();
  controls();
}

async function learnStart() {
  if (!h.info.drives.length) { status("drive (or pick a preset style) first", true); return; }
  const body = { drive: h.selected, algorithm: $("hw-algorithm").value, eps: Number($("hw-eps").value), max_iterations: Number($("hw-max").value) };
  const started = performance.now();
  const answer = await api("/api/highway/learn/start", body);
  h.views = {};
  if (!h.drive) drawRoad($("hw-road"), null, null, 0);
  drawRoad($("hw-learned"), null, null, 0);
  h.learn = { events: [], episode: null };
  showLearning(answer);
  window.playground.highway.runs += 1;
  window.playground.highway.learnSeconds = (performance.now() - started) / 1000;
  status("iteration 0 (the uniformly random policy): step, or run to the end");
}

async function learnStep(toEnd) {
  const started = performance.now();
  showLearning(await api("/api/highway/learn/step", { to_end: toEnd }));
  window.playground.highway.learnSeconds = (performance.now() - started) / 1000;
  status(h.learn.finished ? `learned: ${h.learn.stop_reason}; press \u25b6 compare to watch it drive` : `iteration ${h.learn.iterations}`);
}

async function compare() {
  if (!h.learn) return;
  const index = h.info.drives.findIndex((d) => d.name === h.learn.drive);
  const steps = Math.min(Number($("hw-compare").value) * h.pace, h.info.drives[index].steps);
  const [replay, learned] = await Promise.all([api("/api/highway/replay", { drive: index }), api("/api/highway/learned", { steps })]);
  const start = performance.now(), speed = Number($("hw-speed").value);
  h.views["hw-road"] = { frames: replay.frames.slice(0, steps + 1), start, speed, label: "replay of the drive" };
  h.views["hw-learned"] = { frames: learned.frames, start, speed, label: `learned (\u03c0${learned.component} drawn)` };
  h.learn.episode = learned;
  window.playground.highway.episode = learned;
  drawTable();
}

function controls() {
  const driving = !!h.drive;
  $("hw-start").disabled = driving;
  $("hw-pause").disabled = !driving || h.drive.cur.t >= h.length;
  $("hw-pause").textContent = driving && !h.drive.running ? "\u25b6 go on" : "pause";
  $("hw-keep").disabled = !driving;
  $("hw-discard").disabled = !driving;
  const has = h.info && h.info.drives.length > 0;
  $("hw-learn").disabled = !has;
  const active = h.learn && !h.learn.finished;
  $("hw-step").disabled = !active;
  $("hw-end").disabled = !active;
  $("hw-play").disabled = !h.learn;
}

/** Wire the highway controls. */
export async function initHighway() {
  window.playground.highway = { state: null, fps: 0, runs: 0 };
  for (const [position, name] of ["off L", "left", "middle", "right", "off R"].entries()) {
    const button = document.createElement("button");
    button.className = "hw-action";
    button.dataset.position = position;
    button.textContent = name;
    button.addEventListener("click", () => setTarget(position));
    $("hw-actions").appendChild(button);
  }
  setInfo(await api("/api/highway"));
  for (const style of h.info.styles) {
    const button = document.createElement("button");
    button.textContent = style;
    button.dataset.style = style;
    button.addEventListener("click", () => enqueue(() => runPreset(style)));
    $("hw-presets").appendChild(button);
  }
  $("hw-start").addEventListener("click", () => enqueue(startDrive));
  $("hw-pause").addEventListener("click", togglePause);
  $("hw-keep").addEventListener("click", () => enqueue(keep));
  $("hw-discard").addEventListener("click", () => enqueue(discard));
  $("hw-learn").addEventListener("click", () => enqueue(learnStart));
  $("hw-step").addEventListener("click", () => enqueue(() => learnStep(false)));
  $("hw-end").addEventListener("click", () => enqueue(() => learnStep(true)));
  $("hw-play").addEventListener("click", () => enqueue(compare));
  document.addEventListener("keydown", onKey);
  setTarget(2);
  for (const id of ["hw-road", "hw-learned"]) drawRoad($(id), null, null, 0);
  drawMarginChart($("hw-margin"), [], null, 10, { empty: "learn to see the margin per iteration" });
  drawWeightsChart($("hw-weights"), null, h.info.features);
  drawTable();
  controls();
  requestAnimationFrame(frameLoop);
}
