// SVG charts: the margin per iteration (with eps) and the mixture weights.
"use strict";

const SVG_NS = "http://www.w3.org/2000/svg";

function el(name, attributes, parent, text) {
  const node = document.createElementNS(SVG_NS, name);
  for (const [key, value] of Object.entries(attributes)) node.setAttribute(key, value);
  if (text !== undefined) node.textContent = text;
  parent.appendChild(node);
  return node;
}

function niceMax(v) {
  if (!(v > 0)) return 1;
  const p = 10 ** Math.floor(Math.log10(v)), m = v / p;
  return (m <= 1 ? 1 : m <= 2 ? 2 : m <= 5 ? 5 : 10) * p;
}

/** Margin t_i against i, with a dashed line at eps. */
export function drawMarginChart(svg, margins, eps, maxIterations) {
  svg.innerHTML = "";
  const W = 420, H = 220, L = 52, R = 12, T = 10, B = 34;
  const finite = margins.filter((m) => m !== null && m !== undefined && Number.isFinite(m));
  const positive = finite.length > 1 && finite.every((m) => m > 0) && (eps === null || eps > 0);
  const logScale = positive && Math.max(...finite) / Math.min(...finite, eps || Infinity) > 20;
  const top = logScale ? 10 ** Math.ceil(Math.log10(Math.max(...finite, eps || 0))) : niceMax(Math.max(eps || 0, ...finite, 1e-9) * 1.05);
  const low = logScale ? 10 ** Math.floor(Math.log10(Math.min(...finite, eps || Infinity))) : Math.min(0, ...finite);
  const n = Math.max(5, margins.length - 1, Math.min(maxIterations || 5, 30));
  const x = (i) => L + (i / n) * (W - L - R);
  const y = logScale
    ? (v) => T + ((Math.log10(top) - Math.log10(v)) / (Math.log10(top) - Math.log10(low))) * (H - T - B)
    : (v) => T + ((top - v) / (top - low)) * (H - T - B);
  const ticks = [];
  if (logScale) for (let e = Math.log10(low); e <= Math.log10(top) + 1e-9; e++) ticks.push(10 ** e);
  else for (let k = 0; k <= 4; k++) ticks.push(low + ((top - low) * k) / 4);
  for (const v of ticks) {
    el("line", { x1: L, x2: W - R, y1: y(v), y2: y(v), stroke: "#eceff3" }, svg);
    el("text", { x: L - 6, y: y(v) + 4, "text-anchor": "end", "font-size": 11, fill: "#6b7280" }, svg, logScale ? String(v >= 1 ? v : v.toPrecision(1)) : v.toPrecision(2));
  }
  const step = Math.max(1, Math.ceil(n / 10));
  for (let i = 0; i <= n; i += step) el("text", { x: x(i), y: H - B + 16, "text-anchor": "middle", "font-size": 11, fill: "#6b7280" }, svg, i);
  el("text", { x: (L + W - R) / 2, y: H - 4, "text-anchor": "middle", "font-size": 12 }, svg, "iteration i");
  el("text", { x: 12, y: (T + H - B) / 2, "text-anchor": "middle", "font-size": 12, transform: `rotate(-90 12 ${(T + H - B) / 2})` }, svg, logScale ? "margin t\u1d62 (log scale)" : "margin t\u1d62");
  el("line", { x1: L, x2: L, y1: T, y2: H - B, stroke: "#9ca3af" }, svg);
  el("line", { x1: L, x2: W - R, y1: H - B, y2: H - B, stroke: "#9ca3af" }, svg);
  if (eps !== null && eps !== undefined && eps <= top) {
    el("line", { x1: L, x2: W - R, y1: y(eps), y2: y(eps), stroke: "#d62728", "stroke-dasharray": "6 4" }, svg);
    el("text", { x: L + 6, y: y(eps) + 14, "text-anchor": "start", "font-size": 12, fill: "#d62728" }, svg, `\u03b5 = ${eps.toPrecision(3)}`);
  }
  const shown = (m) => m !== null && m !== undefined && Number.isFinite(m);
  const points = margins.map((m, i) => (shown(m) ? `${x(i)},${y(m)}` : null)).filter(Boolean);
  if (points.length) el("polyline", { points: points.join(" "), fill: "none", stroke: "#1f77b4", "stroke-width": 2 }, svg);
  margins.forEach((m, i) => { if (shown(m)) el("circle", { cx: x(i), cy: y(m), r: 3, fill: "#1f77b4" }, svg); });
}

/** One bar per policy pi_i with its weight lambda_i. */
export function drawMixtureChart(svg, weights) {
  svg.innerHTML = "";
  const W = 420, H = 140, L = 36, R = 8, T = 8, B = 26;
  if (!weights || !weights.length) {
    el("text", { x: W / 2, y: H / 2, "text-anchor": "middle", "font-size": 12, fill: "#6b7280" }, svg, "no run yet");
    return;
  }
  const n = weights.length, band = (W - L - R) / n;
  const top = niceMax(Math.max(...weights));
  const y = (v) => T + (1 - v / top) * (H - T - B);
  for (const v of [0, top / 2, top]) {
    el("line", { x1: L, x2: W - R, y1: y(v), y2: y(v), stroke: "#eceff3" }, svg);
    el("text", { x: L - 5, y: y(v) + 4, "text-anchor": "end", "font-size": 11, fill: "#6b7280" }, svg, v.toPrecision(2));
  }
  weights.forEach((w, i) => {
    el("rect", { x: L + i * band + band * 0.15, y: y(w), width: Math.max(1, band * 0.7), height: y(0) - y(w), fill: "#9467bd" }, svg);
  });
  const step = Math.max(1, Math.ceil(n / 12));
  for (let i = 0; i < n; i += step) el("text", { x: L + (i + 0.5) * band, y: H - B + 14, "text-anchor": "middle", "font-size": 10, fill: "#6b7280" }, svg, `\u03c0${i}`);
}
