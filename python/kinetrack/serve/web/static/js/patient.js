// Patient page: Live / Today / Trends / Report tabs over one patient the user may see.
import { ApiError, enc, get } from "./api.js";
import { Live } from "./live.js";
import { showToday } from "./today.js";
import { showTrends } from "./trends.js";
import { h, localDate, localTime, message, showFatal, startPage, zoneName } from "./ui.js";

const pid = decodeURIComponent(location.pathname.split("/").filter(Boolean).pop());
const TABS = ["live", "today", "trends", "report"];
let patient = null;
let live = null;
const shown = new Set();

function select(name, focus = false) {
  for (const t of TABS) {
    const tab = document.getElementById(`tab-${t}`);
    const on = t === name;
    tab.setAttribute("aria-selected", String(on));
    tab.tabIndex = on ? 0 : -1;
    document.getElementById(`panel-${t}`).hidden = !on;
    if (on && focus) tab.focus();
  }
  history.replaceState(null, "", `#${name}`);
  if (name === "live") live.resume();
  else live.pause();
  if (!shown.has(name)) {
    shown.add(name);
    if (name === "today") showToday(patient).catch(showFatal);
    if (name === "trends") showTrends(patient).catch(showFatal);
  }
}

function setupTabs() {
  for (const t of TABS) {
    const tab = document.getElementById(`tab-${t}`);
    tab.addEventListener("click", () => select(t));
    // Arrow keys move between tabs (WAI-ARIA tabs pattern).
    tab.addEventListener("keydown", (ev) => {
      const i = TABS.indexOf(t);
      if (ev.key === "ArrowRight") select(TABS[(i + 1) % TABS.length], true);
      else if (ev.key === "ArrowLeft") select(TABS[(i + TABS.length - 1) % TABS.length], true);
      else if (ev.key === "Home") select(TABS[0], true);
      else if (ev.key === "End") select(TABS[TABS.length - 1], true);
      else return;
      ev.preventDefault();
    });
  }
}

function setupReport() {
  const tz = patient.tz || "UTC";
  const today = localDate(new Date(), tz);
  const weekAgo = localDate(new Date(Date.now() - 6 * 86400000), tz);
  const from = document.getElementById("report-from");
  const to = document.getElementById("report-to");
  from.value = weekAgo;
  to.value = today;
  document.getElementById("report-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const msg = document.getElementById("report-msg");
    if (from.value > to.value) {
      message(msg, "error", "The first day must not be after the last day.");
      return;
    }
    const url = `/api/v1/patients/${enc(pid)}/report?day_from=${from.value}&day_to=${to.value}`;
    message(msg, "info", "Preparing the report…");
    const res = await fetch(url, { credentials: "same-origin" });
    if (!res.ok) {
      let detail = `HTTP ${res.status}`;
      try {
        detail = (await res.json()).detail || detail;
      } catch {
        /* not a problem document */
      }
      message(msg, "error", `No report: ${detail}`);
      return;
    }
    const blob = await res.blob();
    window.kinetrackReport = { from: from.value, to: to.value, bytes: blob.size, type: blob.type };
    const a = h("a", { href: URL.createObjectURL(blob), download: `kinetrack-${pid}-${from.value}-${to.value}.html` });
    document.body.append(a);
    a.click();
    a.remove();
    message(msg, "ok", `Report for ${from.value} to ${to.value} (${tz}) downloaded.`);
  });
}

async function main() {
  await startPage("Patients");
  try {
    patient = await get(`/patients/${enc(pid)}`);
  } catch (err) {
    if (err instanceof ApiError && err.status === 404) {
      document.getElementById("title").textContent = "Patient not found";
      document.querySelector(".tabs").hidden = true;
      for (const t of TABS) document.getElementById(`panel-${t}`).hidden = true;
      document.getElementById("subtitle").textContent = `There is no patient “${pid}” that you may see.`;
      document.body.dataset.notFound = "1";
      return;
    }
    throw err;
  }
  const tz = patient.tz || "UTC";
  document.title = `${patient.name || patient.id} · kinetrack`;
  document.getElementById("title").textContent = patient.name || patient.id;
  document.getElementById("subtitle").textContent =
    `${patient.id} · ${patient.placement || ""} · times in ${tz} (${zoneName(tz)}) · last data ${localTime(patient.last_data_at, tz)}`;
  live = new Live(patient);
  setupTabs();
  setupReport();
  const start = location.hash.slice(1);
  select(TABS.includes(start) ? start : "live");
  document.body.dataset.ready = "1";
}

main().catch(showFatal);
