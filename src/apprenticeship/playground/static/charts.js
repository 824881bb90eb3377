// SVG charts: the margin per iteration (with eps and the noise floor), mixture and reward weights.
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

/**
 * Margin t_i against i, with a dashed line at eps (``eps === null``: none, as for MaxEnt).
 * ``options.band``: per iteration, the top of the noise floor (eps + z se(t_i)), drawn as a
 * shaded band above eps; ``options.axis``: the y-axis label (what the chart plots).
 */
export function drawMarginChart(svg, margins, eps, maxIterations, options = {}) {
  svg.innerHTML = "";
  const W = Number(svg.getAttribute("width")) || 420, H = Number(svg.getAttribute("height")) || 220;
  const L = 52, R = 12, T = 10, B = 34;
  const shown = (m) => m !== null && m !== undefined && Number.isFinite(m);
  const finite = margins.filter(shown);
  const band = (options.band || []).map((v) => (shown(v) ? v : null));
  const bandValues = band.filter(shown);
  const axis = options.axis || "margin t\u1d62";
  if (!finite.length) {
    el("text", { x: W / 2, y: H / 2, "text-anchor": "middle", "font-size": 12, fill: "#6b7280" }, svg, options.empty || "no run yet: the margin appears here");
    return;
  }
  const reference = shown(eps) && eps > 0 ? eps : null;
  const positive = finite.length > 1 && finite.every((m) => m > 0) && (eps === null || eps > 0) && bandValues.every((v) => v > 0);
  const logScale = positive && Math.max(...finite) / Math.min(...finite, reference || Infinity) > 20;
  const high = Math.max(...finite, ...bandValues, reference || 0);
  const top = logScale ? 10 ** Math.ceil(Math.log10(high)) : niceMax(high * 1.05);
  const low = logScale ? 10 ** Math.floor(Math.log10(Math.min(...finite, reference || Infinity))) : Math.min(0, ...finite);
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
  el("text", { x: 12, y: (T + H - B) / 2, "text-anchor": "middle", "font-size": 12, transform: `rotate(-90 12 ${(T + H - B) / 2})` }, svg, logScale ? `${axis} (log scale)` : axis);
  el("line", { x1: L, x2: L, y1: T, y2: H - B, stroke: "#9ca3af" }, svg);
  el("line", { x1: L, x2: W - R, y1: H - B, y2: H - B, stroke: "#9ca3af" }, svg);
  if (bandValues.length) {
    const base = shown(eps) ? eps : 0;
    const upper = band.map((v, i) => (shown(v) ? [x(i), y(Math.min(v, top))] : null)).filter(Boolean);
    const lower = band.map((v, i) => (shown(v) ? [x(i), y(base)] : null)).filter(Boolean).reverse();
    if (upper.length === 1) { upper.push([upper[0][0] + 6, upper[0][1]]); lower.unshift([lower[0][0] + 6, lower[0][1]]); }
    el("polygon", { points: [...upper, ...lower].map((p) => p.join(",")).join(" "), fill: "rgba(214, 39, 40, 0.13)", stroke: "none", class: "noise-band" }, svg);
    const last = upper.at(-1);
    el("text", { x: W - R - 4, y: Math.max(T + 12, last[1] - 4), "text-anchor": "end", "font-size": 11, fill: "#b91c1c" }, svg, options.bandLabel || "noise floor");
  }
  if (shown(eps) && eps <= top) {
    el("line", { x1: L, x2: W - R, y1: y(eps), y2: y(eps), stroke: "#d62728", "stroke-dasharray": "6 4" }, svg);
    el("text", { x: L + 6, y: y(eps) + 14, "text-anchor": "start", "font-size": 12, fill: "#d62728" }, svg, options.epsLabel || `\u03b5 = ${eps.toPrecision(3)}`);
  }
  const points = margins.map((m, i) => (shown(m) ? `${x(i)},${y(m)}` : null)).filter(Boolean);
  if (points.length) el("polyline", { points: points.join(" "), fill: "none", stroke: "#1f77b4", "stroke-width": 2 }, svg);
  margins.forEach((m, i) => { if (shown(m)) el("circle", { cx: x(i), cy: y(m), r: 3, fill: "#1f77b4" }, svg); });
}

/** Horizontal bars: one weight per named feature (``highlight``: indices drawn in red). */
export function drawWeightsChart(svg, weights, names, highlight = []) {
  svg.innerHTML = "";
  const W = Number(svg.getAttribute("width")) || 420, H = Number(svg.getAttribute("height")) || 200;
  if (!weights || !weights.length) {
    el("text", { x: W / 2, y: H / 2, "text-anchor": "middle", "font-size": 12, fill: "#6b7280" }, svg, "learn to see the reward weights");
    return;
  }
  const L = 100, R = 10, T = 4, B = 16, rowH = (H - T - B) / weights.length;
  const top = Math.max(1e-12, ...weights.map(Math.abs));
  const x0 = L + (W - L - R) / 2, scale = (W - L - R) / 2 / top;
  el("line", { x1: x0, x2: x0, y1: T, y2: H - B, stroke: "#9ca3af" }, svg);
  weights.forEach((w, i) => {
    const y = T + i * rowH;
    el("text", { x: L - 5, y: y + rowH * 0.75, "text-anchor": "end", "font-size": 10.5, fill: highlight.includes(i) ? "#b91c1c" : "#374151" }, svg, names[i]);
    el("rect", { x: w >= 0 ? x0 : x0 + w * scale, y: y + rowH * 0.15, width: Math.max(1, Math.abs(w) * scale), height: rowH * 0.7, fill: w >= 0 ? "#2563eb" : "#f97316" }, svg);
  });
  el("text", { x: L, y: H - 3, "font-size": 10, fill: "#6b7280" }, svg, `\u2212${top.toPrecision(2)}`);
  el("text", { x: x0, y: H - 3, "text-anchor": "middle", "font-size": 10, fill: "#6b7280" }, svg, "0");
  el("text", { x: W - R, y: H - 3, "text-anchor": "end", "font-size": 10, fill: "#6b7280" }, svg, `+${top.toPrecision(2)}`);
}

/** One bar per policy pi_i with its weight lambda_i. */
export function drawMixtureChart(svg, weights) {
  svg.innerHTML = "";
  const W = Number(svg.getAttribute("width")) || 420, H = Number(svg.getAttribute("height")) || 140;
  const L = 36, R = 8, T = 8, B = 26;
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
