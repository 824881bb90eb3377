// Entry point: the session, the tabs, and the two modes.
"use strict";
import { openSession, status } from "./api.js";
import { initWorked } from "./worked.js";
import { initGrid } from "./grid.js";
import { initHighway } from "./highway.js";

function showTab(name) {
  for (const tab of document.querySelectorAll(".tab")) tab.classList.toggle("active", tab.dataset.tab === name);
  document.getElementById("pane-worked").hidden = name !== "worked";
  document.getElementById("pane-grid").hidden = name !== "grid";
  document.getElementById("pane-highway").hidden = name !== "highway";
  window.playground.tab = name;
  status({ worked: "drag the points; step with previous / next", highway: "press Space to drive" }[name] || "");
}

async function start() {
  window.playground = { tab: "grid", ready: false };
  for (const tab of document.querySelectorAll(".tab")) tab.addEventListener("click", () => showTab(tab.dataset.tab));
  try {
    window.playground.session = await openSession();
    await initWorked();
    await initGrid();
    await initHighway();
    const wanted = new URLSearchParams(location.search).get("tab");
    showTab(["worked", "highway"].includes(wanted) ? wanted : "grid");
    window.playground.ready = true;
    status("ready");
  } catch (error) {
    status(`cannot start: ${error.message}`, true);
  }
}

start();
