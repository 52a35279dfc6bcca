// Trends: daily figures over weeks against the patient's own baseline band, with the days the
// baseline change detector flagged (GET /patients/{id}/trends, serve/web_api.py).
import { enc, get } from "./api.js";
import { clear, h } from "./ui.js";

const num = (v) => Number(v.toPrecision(3)).toLocaleString("en-GB");

function dayTs(day) {
  return Date.parse(`${day}T12:00:00Z`) / 1000; // noon UTC of the local date: one point per day
}

function trendChart(el, m) {
  const xs = m.days.map(dayTs);
  const band = (v) => m.days.map(() => (v === null || v === undefined ? null : v));
  const flagged = m.values.map((v, i) => (m.alarm[i] ? v : null));
  const data = [xs, m.values, band(m.band_high), band(m.band_low), flagged];
  const opts = {
    width: Math.max(320, el.clientWidth || 380),
    height: 170,
    scales: { x: { time: true } },
    axes: [{}, { label: m.unit, size: 52 }],
    series: [
      { label: "day" },
      { label: m.label, stroke: "#0b5cad", width: 2, points: { show: true, size: 4 } },
      { label: "baseline high", stroke: "#9fb6cc", width: 1, dash: [4, 3] },
      { label: "baseline low", stroke: "#9fb6cc", width: 1, dash: [4, 3] },
      { label: "flagged change", stroke: "#b00020", width: 0, points: { show: true, size: 9, fill: "#b00020" } },
    ],
    bands: [{ series: [2, 3], fill: "rgba(11, 92, 173, 0.10)" }],
    legend: { show: false },
    cursor: { drag: { x: false, y: false } },
  };
  return new uPlot(opts, data, el);
}

export async function showTrends(patient) {
  const res = await get(`/patients/${enc(patient.id)}/trends`);
  const box = clear(document.getElementById("trends"));
  if (!res.metrics.length || !res.metrics[0].days.length) {
    box.append(h("p", { class: "muted" }, "No daily summaries yet for this patient."));
    return;
  }
  for (const m of res.metrics) {
    const flaggedDays = m.days.filter((_, i) => m.alarm[i]);
    const last = [...m.values].reverse().find((v) => v !== null && v !== undefined);
    const summary =
      m.location === null || m.location === undefined
        ? `baseline not yet formed (needs ${res.baseline_days} valid days)`
        : `baseline ${num(m.location)} ${m.unit}, band ${num(m.band_low)}–${num(m.band_high)}`;
    const chartEl = h("div", { class: "chart" });
    const card = h(
      "div",
      { class: "trend", dataset: { metric: m.name, flagged: String(flaggedDays.length) } },
      h("h3", {}, m.label),
      h("div", { class: "muted" }, `latest ${last === undefined ? "—" : num(last)} ${m.unit}; ${summary}`),
      chartEl,
      flaggedDays.length
        ? h("div", { class: "msg error" }, `Change flagged on ${flaggedDays.join(", ")}`)
        : h("div", { class: "muted" }, "No change flagged."),
    );
    box.append(card);
    trendChart(chartEl, m);
  }
}
