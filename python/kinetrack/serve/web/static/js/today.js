// Today: one local calendar day of the patient on a clock-time axis in the patient's zone —
// posture band, activity intensity (ENMO per minute), walking bouts, non-wear, events and alerts.
import { enc, getAll } from "./api.js";
import { clear, h, localDate, localMidnight, localTime, zoneName } from "./ui.js";

const SVG = "http://www.w3.org/2000/svg";
const W = 1200;
const LEFT = 110;
const ROWS = [
  ["posture", "Posture", 26],
  ["activity", "Activity", 50],
  ["bouts", "Walking bouts", 18],
  ["nonwear", "Not worn", 14],
  ["events", "Events, alerts", 26],
];
const POSTURE = [
  ["lying", "#6b4fa0"],
  ["sitting", "#1f7a8c"],
  ["standing", "#3f8f3f"],
  ["upright_moving", "#d07a00"],
  ["transition", "#9aa4ae"],
];
const POSTURE_CODE = Object.fromEntries(POSTURE.map(([n], i) => [n, i]));

function s(tag, attrs = {}, text) {
  const el = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, String(v));
  if (text !== undefined) el.textContent = text;
  return el;
}

function postureCode(p) {
  if (typeof p === "number") return p;
  return POSTURE_CODE[p] ?? (p === "walking" ? 3 : 4);
}

let dayOffset = 0;

export async function showToday(patient) {
  const tz = patient.tz || "UTC";
  const legend = clear(document.getElementById("today-legend"));
  for (const [name, color] of POSTURE) legend.append(h("span", { style: null, "data-c": color }, name.replace("_", " ")));
  legend.append(h("span", { "data-c": "#b00020" }, "fall / urgent"), h("span", { "data-c": "#9aa4ae" }, "not worn"));
  for (const el of legend.children) el.style.setProperty("--c", el.dataset.c);
  document.getElementById("day-prev").onclick = () => {
    dayOffset -= 1;
    draw(patient);
  };
  document.getElementById("day-next").onclick = () => {
    if (dayOffset < 0) dayOffset += 1;
    draw(patient);
  };
  void tz;
  await draw(patient);
}

async function draw(patient) {
  const tz = patient.tz || "UTC";
  const ref = new Date(Date.now() + dayOffset * 86400000);
  const start = localMidnight(ref, tz);
  // The next local midnight (23, 24 or 25 h later across a DST change).
  const end = localMidnight(new Date(start.getTime() + 26 * 3600000), tz);
  const label = localDate(new Date(start.getTime() + 3600000), tz);
  document.getElementById("day-label").textContent = `${label} (${tz}, ${zoneName(tz, start)})`;
  document.getElementById("day-next").disabled = dayOffset >= 0;
  const range = `since=${start.toISOString()}&until=${end.toISOString()}`;
  const base = `/patients/${enc(patient.id)}`;
  const [postures, enmo, events, alerts] = await Promise.all([
    getAll(`${base}/epochs?kind=posture_epoch&${range}`),
    getAll(`${base}/epochs?kind=enmo_epoch&${range}`),
    getAll(`${base}/events?${range}`),
    getAll(`${base}/alerts?${range}`),
  ]);
  const span_ms = end.getTime() - start.getTime();
  const x = (iso) => LEFT + ((W - LEFT - 24) * (new Date(iso).getTime() - start.getTime())) / span_ms;
  const dx = (sec) => ((W - LEFT - 24) * sec * 1000) / span_ms;
  let y = 24;
  const rowY = {};
  for (const [key, , height] of ROWS) {
    rowY[key] = [y, height];
    y += height + 10;
  }
  const svg = s("svg", { viewBox: `0 0 ${W} ${y + 6}`, role: "img", "aria-label": `Timeline of ${label} in ${tz}` });
  // Hour grid and labels in local clock time.
  for (let hr = 0; hr * 3600000 <= span_ms; hr += 1) {
    const t = new Date(start.getTime() + hr * 3600000);
    const xx = x(t);
    svg.append(s("line", { x1: xx, x2: xx, y1: 18, y2: y, stroke: hr % 6 ? "#e3e7eb" : "#b9c1c9" }));
    if (hr % 2 === 0) svg.append(s("text", { x: xx, y: 13, "font-size": 11, "text-anchor": "middle", fill: "#4a5561" }, localTime(t, tz, { date: false }).split(" ")[0]));
  }
  for (const [key, name, height] of ROWS) {
    const [ry] = rowY[key];
    svg.append(s("text", { x: 4, y: ry + height / 2 + 4, "font-size": 12, fill: "#1a1f24" }, name));
  }
  // Posture band and non-wear from the posture runs.
  const [py, ph] = rowY.posture;
  const [ny, nh] = rowY.nonwear;
  for (const e of postures) {
    const d = e.data || {};
    const w = Math.max(0.5, dx(d.epoch_s ?? e.epoch_s ?? 1));
    if (d.nonwear) {
      svg.append(s("rect", { x: x(e.time), y: ny, width: w, height: nh, fill: "#9aa4ae" }));
      continue;
    }
    const code = postureCode(d.posture);
    const r = s("rect", { x: x(e.time), y: py, width: w, height: ph, fill: (POSTURE[code] || POSTURE[4])[1] });
    r.append(s("title", {}, `${localTime(e.time, tz, { date: false })} ${(POSTURE[code] || POSTURE[4])[0]}`));
    svg.append(r);
  }
  // Activity: mean ENMO per minute as bars (log-ish scale capped at 400 mg).
  const [ay, ah] = rowY.activity;
  const perMin = new Map();
  for (const e of enmo) {
    const d = e.data || {};
    if (d.nonwear) continue;
    const m = Math.floor((new Date(e.time).getTime() - start.getTime()) / 60000);
    const acc = perMin.get(m) || [0, 0];
    acc[0] += d.enmo_mg || 0;
    acc[1] += 1;
    perMin.set(m, acc);
  }
  for (const [m, [sum, n]] of perMin) {
    const v = sum / n;
    const bh = Math.min(ah, (ah * Math.log1p(v)) / Math.log1p(400));
    const fill = v >= 258.7 ? "#8a4b00" : v >= 69.1 ? "#d07a00" : v >= 47.4 ? "#e0a84a" : "#1f7a8c";
    svg.append(s("rect", { x: x(new Date(start.getTime() + m * 60000)), y: ay + ah - bh, width: Math.max(0.8, dx(60)), height: Math.max(0.5, bh), fill }));
  }
  // Walking bouts, events and alerts.
  const [by, bh] = rowY.bouts;
  const [ey, eh] = rowY.events;
  const rows = [];
  for (const ev of events) {
    const d = ev.data || {};
    const kind = d.kind || ev.kind;
    if (ev.kind === "bout" || kind === "bout") {
      const dur = (d.end_s ?? 0) - (d.start_s ?? 0);
      const endX = x(ev.time);
      const r = s("rect", { x: endX - dx(dur), y: by, width: Math.max(1, dx(dur)), height: bh, fill: "#d07a00" });
      r.append(s("title", {}, `walking bout ${Math.round(dur)} s, ${d.n_steps ?? "?"} steps`));
      svg.append(r);
      continue;
    }
    const fall = kind === "fall";
    const c = s("circle", { cx: x(ev.time), cy: ey + eh / 2, r: 6, fill: fall ? "#b00020" : "#1f5f8b" });
    c.append(s("title", {}, `${localTime(ev.time, tz, { date: false, seconds: true })} ${kind}`));
    svg.append(c);
    rows.push([ev.time, kind, d.probability !== undefined ? `probability ${Number(d.probability).toFixed(2)}` : ""]);
  }
  for (const a of alerts) {
    const t = a.event_time || a.raised_at;
    const tri = s("path", {
      d: `M${x(t)},${ey + 2} l7,${eh - 4} l-14,0 z`,
      fill: a.severity === "urgent" ? "#b00020" : a.severity === "warning" ? "#8a4b00" : "#1f5f8b",
    });
    tri.append(s("title", {}, `${localTime(t, tz, { date: false })} alert ${a.rule}: ${a.message}`));
    svg.append(tri);
    rows.push([t, `alert: ${a.rule} (${a.severity})`, `${a.message} — ${a.state}`]);
  }
  const box = clear(document.getElementById("timeline"));
  box.append(svg);
  rows.sort((p, q) => new Date(p[0]) - new Date(q[0]));
  const tbody = clear(document.querySelector("#today-events tbody"));
  if (!rows.length) tbody.append(h("tr", {}, h("td", { colspan: 3, class: "muted" }, "No events or alerts on this day.")));
  for (const [t, what, detail] of rows) tbody.append(h("tr", {}, h("td", {}, localTime(t, tz, { seconds: true })), h("td", {}, what), h("td", {}, detail)));
  document.getElementById("panel-today").dataset.loaded = `${postures.length},${enmo.length},${events.length},${alerts.length}`;
}
