// Entry point: the session, the tabs, and the two modes.
"use strict";
import { openSession, status } from "./api.js";
import { initWorked } from "./worked.js";
import { initGrid } from "./grid.js";

function showTab(name) {
  for (const tab of document.querySelectorAll(".tab")) tab.classList.toggle("active", tab.dataset.tab === name);
  document.getElementById("pane-worked").hidden = name !== "worked";
  document.getElementById("pane-grid").hidden = name !== "grid";
  window.playground.tab = name;
  status(name === "worked" ? "drag the points; step with previous / next" : "");
}

async function start() {
  window.playground = { tab: "grid", ready: false };
  for (const tab of document.querySelectorAll(".tab")) tab.addEventListener("click", () => showTab(tab.dataset.tab));
  try {
    window.playground.session = await openSession();
    await initWorked();
    await initGrid();
    const wanted = new URLSearchParams(location.search).get("tab");
    showTab(wanted === "worked" ? "worked" : "grid");
    window.playground.ready = true;
    status("ready");
  } catch (error) {
    status(`cannot start: ${error.message}`, true);
  }
}

start();
