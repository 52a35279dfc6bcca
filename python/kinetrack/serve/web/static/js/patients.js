// Patient list: state now, open alerts, wear time and activity today; most urgent first.
import { get, getAll, Socket } from "./api.js";
import { ago, clear, h, hours, localTime, severityChips, showFatal, startPage } from "./ui.js";

const STATE_RANK = { offline: 1, streaming: 2, never_seen: 3 };

// Most urgent first: open urgent alerts, then warnings, then info; then offline before
// streaming before never seen; then by name.
export function urgencyOrder(a, b) {
  const oa = a.open_alerts || {};
  const ob = b.open_alerts || {};
  for (const s of ["urgent", "warning", "info"]) {
    if ((ob[s] || 0) !== (oa[s] || 0)) return (ob[s] || 0) - (oa[s] || 0);
  }
  const r = (STATE_RANK[a.state] || 9) - (STATE_RANK[b.state] || 9);
  if (r) return r;
  return String(a.name || a.id).localeCompare(String(b.name || b.id));
}

function stateCell(p) {
  const tz = p.tz || "UTC";
  if (p.state === "streaming") return h("span", { class: "state streaming" }, "streaming");
  if (p.state === "offline")
    return h(
      "span",
      { class: "state offline", title: localTime(p.last_data_at, tz) },
      `offline since ${localTime(p.last_data_at, tz)}`,
    );
  return h("span", { class: "state never" }, "never seen");
}

// 24 hourly values (null = no data) drawn as bars on a small canvas, with a text alternative.
function sparkline(values) {
  const c = h("canvas", { class: "spark", width: 120, height: 26, role: "img" });
  if (!values || !values.length) {
    c.setAttribute("aria-label", "no activity data today");
    return c;
  }
  const g = c.getContext("2d");
  const max = Math.max(50, ...values.filter((v) => v !== null));
  const w = 120 / values.length;
  g.fillStyle = "#eef0f2";
  g.fillRect(0, 25, 120, 1);
  values.forEach((v, i) => {
    if (v === null || v === undefined) return;
    const bh = Math.max(1, (24 * v) / max);
    g.fillStyle = v >= 69.1 ? "#d07a00" : "#1f7a8c";
    g.fillRect(i * w + 0.5, 25 - bh, Math.max(1, w - 1), bh);
  });
  const peak = values.reduce((m, v, i) => (v !== null && v > (values[m] ?? -1) ? i : m), 0);
  c.setAttribute("aria-label", `hourly activity today, highest at hour ${peak}: ${Math.round(values[peak])} mg`);
  return c;
}

const hasActivity = (values) => Array.isArray(values) && values.some((v) => v !== null && v !== undefined);

function row(p) {
  const tz = p.tz || "UTC";
  const today = p.today || {};
  return h(
    "tr",
    { dataset: { patientId: p.id, state: p.state } },
    h(
      "td",
      {},
      h("a", { href: `/app/patients/${encodeURIComponent(p.id)}` }, p.name || p.id),
      h("div", { class: "muted mono" }, `${p.id} · ${tz}`),
    ),
    h("td", {}, stateCell(p)),
    h("td", { class: "alerts" }, severityChips(p.open_alerts)),
    h("td", {}, today.wear_s ? hours(today.wear_s / 3600) : "—"),
    h("td", {}, hasActivity(today.enmo_hourly_mg) ? sparkline(today.enmo_hourly_mg) : h("span", { class: "muted" }, "no data today")),
    h("td", { class: "hide-narrow" }, p.last_data_at ? `${localTime(p.last_data_at, tz)} (${ago(p.last_data_at)})` : "—"),
  );
}

let patients = [];

function render() {
  const q = document.getElementById("search").value.trim().toLowerCase();
  const shown = patients
    .filter((p) => !q || String(p.id).toLowerCase().includes(q) || String(p.name || "").toLowerCase().includes(q))
    .sort(urgencyOrder);
  const tbody = clear(document.querySelector("#patients tbody"));
  const frag = document.createDocumentFragment();
  for (const p of shown) frag.append(row(p));
  tbody.append(frag);
  document.getElementById("count").textContent = `${shown.length} of ${patients.length} patients`;
  document.body.dataset.rendered = String(shown.length);
}

async function load() {
  const [list, today] = await Promise.all([getAll("/patients"), get("/web/today")]);
  const byId = new Map(today.items.map((t) => [t.patient_id, t]));
  for (const p of list) p.today = byId.get(p.id) || {};
  patients = list;
  render();
}

async function main() {
  await startPage("Patients");
  document.getElementById("search").addEventListener("input", render);
  await load();
  window.kinetrackListLoaded = performance.now();
  // Alerts and state changes re-read the list (debounced), so it stays current without reload.
  let pending = null;
  const refresh = () => {
    if (pending) return;
    pending = setTimeout(async () => {
      pending = null;
      await load();
    }, 1000);
  };
  const sock = new Socket((msg) => {
    if (msg.type === "alert" || msg.type === "status") refresh();
  });
  sock.subscribe({ topics: ["alerts"] });
  setInterval(refresh, 30000);
}

main().catch(showFatal);
