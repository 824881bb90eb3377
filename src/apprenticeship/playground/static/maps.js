// Heat maps on canvas: one pixel per cell in an offscreen layer, scaled up without smoothing.
"use strict";

/** Colour of t in [0, 1] on a ramp of RGB stops. */
function ramp(stops, t) {
  const x = Math.min(1, Math.max(0, t)) * (stops.length - 1);
  const k = Math.min(stops.length - 2, Math.floor(x)), f = x - k;
  return stops[k].map((c, j) => Math.round(c + f * (stops[k + 1][j] - c)));
}

export const PALETTES = {
  reward: [[255, 255, 255], [254, 224, 139], [253, 141, 60], [189, 0, 38]],
  diverging: [[33, 102, 172], [146, 197, 222], [247, 247, 247], [244, 165, 130], [178, 24, 43]],
  occupancy: [[255, 255, 255], [158, 202, 225], [49, 130, 189], [8, 48, 107]],
};

/** The colour scale of a map: the palette and the value range it spans. */
export function scaleFor(values, kind) {
  let low = Infinity, high = -Infinity;
  for (const v of values) { if (v < low) low = v; if (v > high) high = v; }
  if (!Number.isFinite(low)) { low = 0; high = 1; }
  if (kind === "occupancy") return { palette: PALETTES.occupancy, low: 0, high: Math.max(high, 1e-12), power: 0.5 };
  if (kind === "learned" && (low >= 0 || high <= 0)) {
    // One sign only: a constant shift does not change the policy, so span min .. max.
    return { palette: PALETTES.reward, low, high: high > low ? high : low + 1e-12 };
  }
  if (low < 0) {
    const m = Math.max(-low, high, 1e-12);
    return { palette: PALETTES.diverging, low: -m, high: m };
  }
  return { palette: PALETTES.reward, low: 0, high: Math.max(high, 1e-12) };
}

/** Draw ``values`` (row-major, size x size) filling the canvas; returns the cell size. */
export function drawHeat(canvas, size, values, scale) {
  const context = canvas.getContext("2d");
  const cell = canvas.width / size;
  const layer = document.createElement("canvas");
  layer.width = size; layer.height = size;
  const image = layer.getContext("2d").createImageData(size, size);
  for (let s = 0; s < size * size; s++) {
    const v = values ? values[s] : null;
    const t = (v - scale.low) / (scale.high - scale.low || 1);
    const rgb = v === null ? [236, 238, 241] : ramp(scale.palette, scale.power ? Math.max(t, 0) ** scale.power : t);
    image.data.set([rgb[0], rgb[1], rgb[2], 255], 4 * s);
  }
  layer.getContext("2d").putImageData(image, 0, 0);
  context.imageSmoothingEnabled = false;
  context.clearRect(0, 0, canvas.width, canvas.height);
  context.drawImage(layer, 0, 0, canvas.width, canvas.height);
  return cell;
}

/** Thin lines around the macrocells (the features' regions). */
export function drawMacrocells(canvas, size, macrocell) {
  const context = canvas.getContext("2d"), cell = canvas.width / size;
  context.strokeStyle = "rgba(17, 24, 39, 0.28)";
  context.lineWidth = 1;
  context.beginPath();
  for (let k = 0; k <= size; k += macrocell) {
    const p = Math.round(k * cell) + 0.5;
    context.moveTo(p, 0); context.lineTo(p, canvas.height);
    context.moveTo(0, p); context.lineTo(canvas.width, p);
  }
  context.stroke();
}

const MOVES = [[0, -1], [1, 0], [0, 1], [-1, 0]]; // north, east, south, west as (dx, dy)

/** One small arrow per cell in the direction of the policy's most likely action. */
export function drawArrows(canvas, size, actions) {
  const context = canvas.getContext("2d"), cell = canvas.width / size;
  const stride = Math.max(1, Math.ceil(8 / cell));
  context.strokeStyle = "rgba(17, 24, 39, 0.7)";
  context.fillStyle = "rgba(17, 24, 39, 0.7)";
  context.lineWidth = Math.max(1, cell / 12);
  const length = cell * stride * 0.34;
  context.beginPath();
  for (let r = 0; r < size; r += stride) {
    for (let c = 0; c < size; c += stride) {
      const [dx, dy] = MOVES[actions[r * size + c]];
      const x = (c + stride / 2) * cell, y = (r + stride / 2) * cell;
      const tx = x + dx * length, ty = y + dy * length;
      context.moveTo(x - dx * length, y - dy * length);
      context.lineTo(tx, ty);
      context.moveTo(tx, ty);
      context.lineTo(tx - dx * length * 0.55 - dy * length * 0.45, ty - dy * length * 0.55 + dx * length * 0.45);
      context.moveTo(tx, ty);
      context.lineTo(tx - dx * length * 0.55 + dy * length * 0.45, ty - dy * length * 0.55 - dx * length * 0.45);
    }
  }
  context.stroke();
}

/** A trajectory as a polyline through cell centres. */
export function drawPath(context, size, width, states, color, lineWidth) {
  if (!states || states.length === 0) return;
  const cell = width / size;
  context.strokeStyle = color;
  context.lineWidth = lineWidth;
  context.lineJoin = "round";
  context.beginPath();
  states.forEach((s, k) => {
    const x = ((s % size) + 0.5) * cell, y = (Math.floor(s / size) + 0.5) * cell;
    if (k === 0) context.moveTo(x, y); else context.lineTo(x, y);
  });
  context.stroke();
}

/** A filled disc at (x, y) in cell units. */
export function drawAgent(context, size, width, x, y, color) {
  const cell = width / size;
  context.fillStyle = color;
  context.strokeStyle = "#fff";
  context.lineWidth = 2;
  context.beginPath();
  context.arc((x + 0.5) * cell, (y + 0.5) * cell, Math.max(4, cell * 0.38), 0, 2 * Math.PI);
  context.fill();
  context.stroke();
}

/** A colour bar with its range, under a map. */
export function drawColorbar(element, scale, unit) {
  element.innerHTML = "";
  const bar = document.createElement("canvas");
  bar.width = 160; bar.height = 10; bar.className = "ramp";
  const context = bar.getContext("2d");
  for (let x = 0; x < 160; x++) {
    const rgb = ramp(scale.palette, x / 159);
    context.fillStyle = `rgb(${rgb.join(",")})`;
    context.fillRect(x, 0, 1, 10);
  }
  const low = document.createElement("span"), high = document.createElement("span");
  low.textContent = formatShort(scale.low);
  high.textContent = `${formatShort(scale.high)} ${unit || ""}`;
  element.append(low, bar, high);
}

function formatShort(v) {
  if (v === 0) return "0";
  const a = Math.abs(v);
  return a >= 100 || a < 0.01 ? v.toExponential(1) : v.toFixed(a >= 10 ? 1 : 3);
}
