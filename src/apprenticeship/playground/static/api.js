// The playground's client side: one session per tab, JSON requests, status line.
"use strict";

let session = null;

/** Create this tab's session (each tab has its own world and runs). */
export async function openSession() {
  const response = await fetch("/api/session", { method: "POST" });
  const body = await response.json();
  if (!response.ok) throw new Error(body.error || response.statusText);
  session = body.session;
  return session;
}

export function sessionId() { return session; }

/** Show a message in the header (errors in red). */
export function status(message, isError = false) {
  const element = document.getElementById("status");
  element.textContent = message;
  element.classList.toggle("error", isError);
}

/** The session was dropped by the server (too many tabs): say so over the whole page. */
function closed(message) {
  if (document.getElementById("closed-banner")) return;
  const banner = document.createElement("div");
  banner.id = "closed-banner";
  banner.setAttribute("role", "alert");
  banner.innerHTML = "<b>This tab's session was closed.</b> <span></span> <button>reload</button>";
  banner.querySelector("span").textContent = message;
  banner.querySelector("button").addEventListener("click", () => location.reload());
  document.body.prepend(banner);
  if (window.playground) window.playground.closed = message;
}

/** A JSON request on this session; refusals (4xx) raise with the server's message. */
export async function api(path, body = undefined, method = undefined) {
  const options = { method: method || (body === undefined ? "GET" : "POST"), headers: { "X-Session": session } };
  if (body !== undefined) {
    if (body instanceof Blob || body instanceof ArrayBuffer) {
      options.body = body;
      options.headers["Content-Type"] = "application/octet-stream";
    } else {
      options.body = JSON.stringify(body);
      options.headers["Content-Type"] = "application/json";
    }
  }
  const response = await fetch(path, options);
  const text = await response.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch { data = { error: text }; }
  if (!response.ok) {
    const message = (data && data.error) || response.statusText;
    status(message, true);
    if (response.status === 410) closed(message);
    throw new Error(message);
  }
  return data;
}

/** Download a file produced by the server (export). */
export async function download(path, filename) {
  const response = await fetch(path, { headers: { "X-Session": session } });
  if (!response.ok) {
    const data = await response.json().catch(() => ({}));
    status(data.error || response.statusText, true);
    return;
  }
  const blob = await response.blob();
  const link = document.createElement("a");
  link.href = URL.createObjectURL(blob);
  link.download = filename;
  document.body.appendChild(link);
  link.click();
  link.remove();
  setTimeout(() => URL.revokeObjectURL(link.href), 1000);
  status(`saved ${filename}`);
}

/** Format a number for tables. */
export function fmt(value, digits = 4) {
  return value === null || value === undefined ? "–" : Number(value).toFixed(digits);
}
