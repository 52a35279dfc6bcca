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

// Sparklines are drawn when their row scrolls into view: a 2-D context per canvas for a
// thousand rows off screen costs more than the whole table.
const sparkValues = new WeakMap();
const sparkObserver = new IntersectionObserver((entries) => {
  for (const e of entries) {
    if (!e.isIntersecting) continue;
    sparkObserver.unobserve(e.target);
    drawSpark(e.target, sparkValues.get(e.target));
  }
});

// 24 hourly values (null = no data) as bars on a small canvas, with a text alternative.
function sparkline(values) {
  const c = h("canvas", { class: "spark", width: 120, height: 26, role: "img" });
  if (!values || !values.length) {
    c.setAttribute("aria-label", "no activity data today");
    return c;
  }
  const peak = values.reduce((m, v, i) => (v !== null && v > (values[m] ?? -1) ? i : m), 0);
  c.setAttribute("aria-label", `hourly activity today, highest at hour ${peak}: ${Math.round(values[peak])} mg`);
  sparkValues.set(c, values);
  sparkObserver.observe(c);
  return c;
}

function drawSpark(c, values) {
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
  c.dataset.drawn = "1";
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

// Rows in the table: the most urgent PAGE_ROWS first, more on request (laying out a thousand
// rows costs the browser ~0.4 s on a loaded 2-core box, and the top of the list is what matters).
// `?rows=N` sets the page size.
const PAGE_ROWS = Math.max(1, Number(new URLSearchParams(location.search).get("rows")) || 100);
let rowLimit = PAGE_ROWS;

function render() {
  const tStart = performance.now();
  const q = document.getElementById("search").value.trim().toLowerCase();
  const shown = patients
    .filter((p) => !q || String(p.id).toLowerCase().includes(q) || String(p.name || "").toLowerCase().includes(q))
    .sort(urgencyOrder);
  const rows = shown.slice(0, rowLimit);
  const t0 = performance.now();
  const tbody = clear(document.querySelector("#patients tbody"));
  const frag = document.createDocumentFragment();
  for (const p of rows) frag.append(row(p));
  const t1 = performance.now();
  tbody.append(frag);
  if (!timing.rows_ms) {
    const t2 = performance.now();
    void tbody.offsetHeight; // the first render's style and layout, timed here (they are due before its paint anyway)
    Object.assign(timing, { sort_ms: t0 - tStart, rows_ms: t1 - t0, append_ms: t2 - t1, layout_ms: performance.now() - t2 });
  }
  const rest = shown.length - rows.length;
  const more = document.getElementById("more");
  more.hidden = rest <= 0;
  more.textContent = `Show ${Math.min(rest, PAGE_ROWS)} more (${rest} not shown)`;
  const of = rows.length < shown.length ? `${rows.length} shown of ${shown.length} matching, ` : "";
  document.getElementById("count").textContent = `${of}${shown.length} of ${patients.length} patients`;
  document.body.dataset.rendered = String(shown.length);
  document.body.dataset.rows = String(rows.length);
}

// Where the first load's time goes (ms since navigation start), for `kinetrack bench webapp`.
const timing = { script_ms: performance.now() };
window.kinetrackListTiming = timing;

async function load(first = null) {
  const [list, today] = await (first || Promise.all([getAll("/patients"), get("/web/today")]));
  if (!timing.data_ms) timing.data_ms = performance.now();
  const byId = new Map(today.items.map((t) => [t.patient_id, t]));
  for (const p of list) p.today = byId.get(p.id) || {};
  patients = list;
  render();
}

async function main() {
  // The list's two reads start with the signed-in user's, not after it (a missing session
  // answers 401 to all three and the page goes to sign-in).
  const first = Promise.all([getAll("/patients"), get("/web/today")]);
  first.catch(() => {}); // handled where load() awaits it
  await startPage("Patients");
  timing.me_ms = performance.now();
  document.getElementById("search").addEventListener("input", () => {
    rowLimit = PAGE_ROWS;
    render();
  });
  document.getElementById("more").addEventListener("click", () => {
    rowLimit += PAGE_ROWS;
    render();
  });
  await load(first);
  window.kinetrackListLoaded = performance.now();
  timing.built_ms = window.kinetrackListLoaded;
  // Style, layout and paint of the table follow in the next frame.
  requestAnimationFrame(() => setTimeout(() => (timing.painted_ms = performance.now()), 0));
  const res = performance.getEntriesByType("resource");
  const end = (part) => Math.max(0, ...res.filter((r) => r.name.includes(part)).map((r) => r.responseEnd));
  Object.assign(timing, {
    html_ms: performance.getEntriesByType("navigation")[0]?.responseEnd,
    api_patients_end_ms: end("/api/v1/patients?"),
    api_today_end_ms: end("/api/v1/web/today"),
    modules_end_ms: Math.max(end("/js/ui.js"), end("/js/api.js"), end("/js/patients.js")),
  });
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
