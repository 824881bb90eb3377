// Worked-example mode: the tutorial's 2-D feature space, every number computed by the server.
"use strict";
import { api, fmt, status } from "./api.js";

const SVG_NS = "http://www.w3.org/2000/svg";
const SIZE = 560, PAD = 50, SPAN = SIZE - 2 * PAD;
const state = { points: null, eps: 0.1, algorithm: "projection", data: null, iteration: 0, busy: false, dirty: false, dragging: false };
const view = { x0: 0, y0: 0, span: 1 };

const px = (x) => PAD + ((x - view.x0) / view.span) * SPAN;
const py = (y) => SIZE - PAD - ((y - view.y0) / view.span) * SPAN;
const toData = (X, Y) => [clamp(view.x0 + ((X - PAD) / SPAN) * view.span), clamp(view.y0 + ((SIZE - PAD - Y) / SPAN) * view.span)];

/** The square of feature space shown: all of [0, 1]^2, or zoomed around the current step. */
function updateView(entry) {
  if (state.dragging) return;
  if (!document.getElementById("worked-zoom").checked) { Object.assign(view, { x0: 0, y0: 0, span: 1 }); return; }
  const e = state.data.mu_expert, keep = [e, entry.mu, entry.mu_bar || entry.hull_point, entry.hull_point];
  if (entry.segment) keep.push(...entry.segment, entry.foot);
  const xs = keep.map((p) => p[0]), ys = keep.map((p) => p[1]);
  const span = Math.max(0.12, 2.4 * state.eps, 1.25 * Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys)));
  const cx = (Math.max(...xs) + Math.min(...xs)) / 2, cy = (Math.max(...ys) + Math.min(...ys)) / 2;
  Object.assign(view, { x0: cx - span / 2, y0: cy - span / 2, span });
}
function clamp(v) { return Math.min(1, Math.max(0, Math.round(v * 1000) / 1000)); }
const vec = (p) => `(${fmt(p[0], 3)}, ${fmt(p[1], 3)})`;

function el(name, attributes, parent, text) {
  const node = document.createElementNS(SVG_NS, name);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
  if (text !== undefined) node.textContent = text;
  if (parent) parent.appendChild(node);
  return node;
}

/** Ask the library for the run and its geometry (one request at a time; the latest wins). */
async function recompute() {
  if (state.busy) { state.dirty = true; return; }
  state.busy = true;
  try {
    const body = { ...state.points, eps: state.eps, algorithm: state.algorithm };
    state.data = await api("/api/worked", body);
    window.playground.worked = { points: body, margins: state.data.margins };
    state.iteration = Math.min(state.iteration, state.data.iterations.length - 1);
    draw();
  } catch (error) {
    // the status line shows the server's message
  } finally {
    state.busy = false;
    if (state.dirty) { state.dirty = false; recompute(); }
  }
}

function drawAxes(svg) {
  const step = [0.01, 0.02, 0.05, 0.1].find((t) => view.span / t <= 12) || 0.1;
  const digits = step < 0.1 ? 2 : 1;
  const ticks = (low) => { const out = []; for (let v = Math.ceil(low / step) * step; v <= low + view.span + 1e-9; v += step) out.push(v); return out; };
  for (const v of ticks(view.x0)) {
    el("line", { x1: px(v), y1: py(view.y0), x2: px(v), y2: py(view.y0 + view.span), stroke: "#eceef1" }, svg);
    el("text", { x: px(v), y: py(view.y0) + 16, "text-anchor": "middle", "font-size": 11, fill: "#6b7280" }, svg, v.toFixed(digits));
  }
  for (const v of ticks(view.y0)) {
    el("line", { x1: px(view.x0), y1: py(v), x2: px(view.x0 + view.span), y2: py(v), stroke: "#eceef1" }, svg);
    el("text", { x: px(view.x0) - 8, y: py(v) + 4, "text-anchor": "end", "font-size": 11, fill: "#6b7280" }, svg, v.toFixed(digits));
  }
  el("rect", { x: PAD, y: PAD, width: SPAN, height: SPAN, fill: "none", stroke: "#c7ccd4" }, svg);
  el("text", { x: px(view.x0 + view.span / 2), y: SIZE - 10, "text-anchor": "middle", "font-size": 13 }, svg, "feature expectation \u03bc\u2081");
  el("text", { x: 14, y: SIZE / 2, "text-anchor": "middle", "font-size": 13, transform: `rotate(-90 14 ${SIZE / 2})` }, svg, "feature expectation \u03bc\u2082");
}

function arrowHead(svg) {
  const defs = el("defs", {}, svg);
  const marker = el("marker", { id: "arrow", viewBox: "0 0 10 10", refX: 9, refY: 5, markerWidth: 7, markerHeight: 7, orient: "auto-start-reverse" }, defs);
  el("path", { d: "M 0 0 L 10 5 L 0 10 z", fill: "#ff7f0e" }, marker);
}

function label(svg, p, text, color, dx = 8, dy = -8) {
  el("text", { x: px(p[0]) + dx, y: py(p[1]) + dy, "font-size": 13, fill: color, "font-weight": 600 }, svg, text);
}

function drawGeometry(svg, entry, data) {
  const hull = entry.hull;
  if (hull.length >= 3) el("polygon", { points: hull.map((p) => `${px(p[0])},${py(p[1])}`).join(" "), fill: "rgba(31,119,180,0.12)", stroke: "#1f77b4", "stroke-width": 1 }, svg);
  else if (hull.length === 2) el("line", { x1: px(hull[0][0]), y1: py(hull[0][1]), x2: px(hull[1][0]), y2: py(hull[1][1]), stroke: "#1f77b4", "stroke-opacity": 0.4, "stroke-width": 6 }, svg);
  const expert = data.mu_expert;
  el("circle", { cx: px(expert[0]), cy: py(expert[1]), r: (state.eps / view.span) * SPAN, fill: "none", stroke: "#d62728", "stroke-dasharray": "4 3" }, svg);
  const anchor = data.algorithm === "projection" ? entry.mu_bar : entry.support_point;
  if (entry.segment) {
    const [a, b] = entry.segment;
    el("line", { x1: px(a[0]), y1: py(a[1]), x2: px(b[0]), y2: py(b[1]), stroke: "#2ca02c", "stroke-width": 2 }, svg);
    const foot = entry.foot;
    el("line", { x1: px(expert[0]), y1: py(expert[1]), x2: px(foot[0]), y2: py(foot[1]), stroke: "#6b7280", "stroke-dasharray": "5 4" }, svg);
    el("line", { x1: px(b[0]), y1: py(b[1]), x2: px(foot[0]), y2: py(foot[1]), stroke: "#6b7280", "stroke-dasharray": "2 3" }, svg);
    el("circle", { cx: px(foot[0]), cy: py(foot[1]), r: 3.5, fill: "#fff", stroke: "#6b7280" }, svg);
  }
  if (data.algorithm === "max_margin" && entry.margin > 0) {
    const w = entry.next_weights, s = anchor;
    const t = [-w[1], w[0]];
    el("line", { x1: px(s[0] - 2 * t[0]), y1: py(s[1] - 2 * t[1]), x2: px(s[0] + 2 * t[0]), y2: py(s[1] + 2 * t[1]), stroke: "#9467bd", "stroke-dasharray": "6 4", "clip-path": "url(#plot)" }, svg);
  }
  el("line", { x1: px(anchor[0]), y1: py(anchor[1]), x2: px(expert[0]), y2: py(expert[1]), stroke: "#111827", "stroke-width": 1.5 }, svg);
  const middle = [(anchor[0] + expert[0]) / 2, (anchor[1] + expert[1]) / 2];
  label(svg, middle, `t = ${fmt(entry.margin)}`, "#111827", 8, 14);
  if (entry.margin > data.eps) {
    const w = entry.next_weights, length = 0.14 * view.span;
    const tip = [anchor[0] + w[0] * length, anchor[1] + w[1] * length];
    el("line", { x1: px(anchor[0]), y1: py(anchor[1]), x2: px(tip[0]), y2: py(tip[1]), stroke: "#ff7f0e", "stroke-width": 3, "marker-end": "url(#arrow)" }, svg);
    label(svg, tip, "w", "#ff7f0e", 6, 14);
  }
  const hp = entry.hull_point;
  el("path", { d: `M ${px(hp[0])} ${py(hp[1]) - 7} l 7 7 l -7 7 l -7 -7 z`, fill: "#9467bd", opacity: 0.9 }, svg);
  if (data.algorithm === "projection") {
    el("circle", { cx: px(anchor[0]), cy: py(anchor[1]), r: 6, fill: "#2ca02c" }, svg);
    label(svg, anchor, `\u03bc\u0304${sub(entry.iteration)}`, "#2ca02c", -26, 18);
  }
}

function sub(n) { return String(n).split("").map((d) => "\u2080\u2081\u2082\u2083\u2084\u2085\u2086\u2087\u2088\u2089"[Number(d)]).join(""); }

function drawPoints(svg, entry) {
  const used = entry.iteration;
  const handles = [["mu_0", -1, state.points.mu_0, "#7f7f7f", "\u03bc\u2080"]];
  state.points.responses.forEach((p, k) => handles.push(["responses", k, p, "#1f77b4", `\u03bc${sub(k + 1)}`]));
  handles.push(["mu_expert", -1, state.points.mu_expert, "#d62728", "\u03bc"]);
  for (const [key, index, p, color, text] of handles) {
    const faded = key === "responses" && index + 1 > used;
    const group = el("g", { class: "drag", opacity: faded ? 0.35 : 1, "data-key": key, "data-index": index }, svg);
    if (key === "mu_expert") el("path", { d: star(px(p[0]), py(p[1])), fill: color }, group);
    else el("circle", { cx: px(p[0]), cy: py(p[1]), r: 7, fill: color, stroke: "#fff", "stroke-width": 1.5 }, group);
    const text_ = el("text", { x: px(p[0]) + 9, y: py(p[1]) - 9, "font-size": 13, fill: color, "font-weight": 600 }, group, text);
    if (key === "mu_expert") el("tspan", { "baseline-shift": "sub", "font-size": 10 }, text_, "E");
    group.addEventListener("pointerdown", (event) => startDrag(event, key, index));
  }
}

function star(x, y) {
  const points = [];
  for (let k = 0; k < 10; k++) {
    const r = k % 2 ? 4.5 : 11, a = -Math.PI / 2 + (k * Math.PI) / 5;
    points.push(`${x + r * Math.cos(a)},${y + r * Math.sin(a)}`);
  }
  return `M ${points.join(" L ")} z`;
}

function startDrag(event, key, index) {
  const svg = document.getElementById("worked-svg");
  svg.setPointerCapture(event.pointerId);
  state.dragging = true;
  const move = (e) => {
    const box = svg.getBoundingClientRect();
    const p = toData(((e.clientX - box.left) * SIZE) / box.width, ((e.clientY - box.top) * SIZE) / box.height);
    if (key === "responses") state.points.responses[index] = p; else state.points[key] = p;
    recompute();
  };
  const stop = () => { state.dragging = false; svg.removeEventListener("pointermove", move); svg.removeEventListener("pointerup", stop); draw(); };
  svg.addEventListener("pointermove", move);
  svg.addEventListener("pointerup", stop);
}

function explain(entry, data) {
  const i = entry.iteration, stop = entry.margin <= data.eps;
  const verdict = stop ? `\u2264 \u03b5 = ${fmt(data.eps, 2)}: stop.` : `> \u03b5 = ${fmt(data.eps, 2)}: continue.`;
  if (i === 0) return `Iteration 0: the initial policy has \u03bc\u2080 = ${vec(entry.mu)}; the margin t\u2080 = \u2016\u03bc_E \u2212 \u03bc\u2080\u2016 = ${fmt(entry.margin)} ${verdict}`;
  const w = entry.answered_weights;
  const head = `Iteration ${i}: the inner loop answered w = ${vec(w)} with \u03bc${sub(i)} = ${vec(entry.mu)}. `;
  if (data.algorithm === "projection") {
    const clipped = entry.beta_unclipped !== entry.beta ? `, clipped to ${fmt(entry.beta)}` : "";
    return head + `Projecting \u03bc_E onto the segment gives \u03b2 = ${fmt(entry.beta_unclipped)}${clipped}, so \u03bc\u0304${sub(i)} = ${vec(entry.mu_bar)} and t${sub(i)} = ${fmt(entry.margin)} ${verdict}`;
  }
  return head + `The max-margin program over \u03bc\u2080..\u03bc${sub(i)} gives t${sub(i)} = ${fmt(entry.margin)} (the distance from \u03bc_E to their hull) ${verdict}`;
}

function fillTable(data) {
  const body = document.querySelector("#worked-table tbody");
  body.innerHTML = "";
  for (const entry of data.iterations) {
    const row = body.insertRow();
    if (entry.iteration === state.iteration) row.className = "current";
    row.style.background = entry.iteration === state.iteration ? "#eef2ff" : "";
    const cells = [entry.iteration, vec(entry.mu), fmt(entry.margin), entry.margin > 0 ? vec(entry.next_weights) : "–", entry.beta === null || entry.beta === undefined ? "–" : fmt(entry.beta)];
    cells.forEach((text, k) => { const cell = row.insertCell(); cell.textContent = text; if (k === 2) cell.className = "margin"; });
  }
}

function draw() {
  const data = state.data;
  if (!data) return;
  const svg = document.getElementById("worked-svg");
  svg.innerHTML = "";
  arrowHead(svg);
  const clip = el("clipPath", { id: "plot" }, svg.querySelector("defs"));
  el("rect", { x: PAD, y: PAD, width: SPAN, height: SPAN }, clip);
  const entry = data.iterations[state.iteration];
  updateView(entry);
  drawAxes(svg);
  const area = el("g", { "clip-path": "url(#plot)" }, svg);
  drawGeometry(area, entry, data);
  drawPoints(area, entry);
  const last = data.iterations.length - 1;
  document.getElementById("worked-iter").textContent = `iteration ${state.iteration} of ${last}`;
  document.getElementById("worked-prev").disabled = state.iteration === 0;
  document.getElementById("worked-next").disabled = state.iteration === last;
  document.getElementById("worked-explain").textContent = explain(entry, data);
  const projection = data.algorithm === "projection";
  document.getElementById("legend-mubar").textContent = projection ? "\u03bc\u0304: projection's running point (its mixture)" : "separating line w\u00b7\u03bc = w\u00b7\u03bc_E \u2212 t through the hull's nearest point";
  document.getElementById("swatch-mubar").className = projection ? "swatch mubar" : "swatch plane";
  document.getElementById("legend-foot").hidden = !projection;
  fillTable(data);
  const unused = state.points.responses.length - data.responses_used;
  document.getElementById("worked-summary").textContent =
    `${data.converged ? "Converged" : "Not converged"} (${data.stop_reason}) after ${data.responses_used} responses` +
    (unused > 0 ? ` (${unused} more not needed)` : "") +
    `. Mixture \u03bb = (${data.mixture_weights.map((v) => fmt(v, 3)).join(", ")}), its point ${vec(data.mixture_point)}, guarantee \u2016\u03bc(mixture) \u2212 \u03bc_E\u2016 = ${fmt(data.guarantee)}.`;
}

/** Wire the controls and load the worked example's numbers. */
export async function initWorked() {
  const seed = await api("/api/worked/seed");
  const reset = () => {
    state.points = { mu_expert: [...seed.mu_expert], mu_0: [...seed.mu_0], responses: seed.responses.map((p) => [...p]) };
    state.eps = seed.eps;
    document.getElementById("worked-eps").value = seed.eps;
    state.iteration = 0;
  };
  reset();
  document.getElementById("worked-reset").addEventListener("click", () => { reset(); recompute(); });
  document.getElementById("worked-prev").addEventListener("click", () => { state.iteration = Math.max(0, state.iteration - 1); draw(); });
  document.getElementById("worked-next").addEventListener("click", () => { state.iteration = Math.min(state.data.iterations.length - 1, state.iteration + 1); draw(); });
  document.getElementById("worked-algorithm").addEventListener("change", (e) => { state.algorithm = e.target.value; recompute(); });
  document.getElementById("worked-zoom").addEventListener("change", draw);
  document.getElementById("worked-eps").addEventListener("change", (e) => { state.eps = Number(e.target.value); recompute(); });
  document.getElementById("worked-add").addEventListener("click", () => {
    const last = state.points.responses.at(-1) || state.points.mu_0, target = state.points.mu_expert;
    state.points.responses.push([clamp((last[0] + target[0]) / 2), clamp((last[1] + target[1]) / 2)]);
    recompute();
  });
  document.getElementById("worked-remove").addEventListener("click", () => {
    if (state.points.responses.length > 1) { state.points.responses.pop(); recompute(); } else status("keep at least one response", true);
  });
  await recompute();
}
