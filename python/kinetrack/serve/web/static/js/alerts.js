// Alerts inbox: open alerts of the user's patients, new ones pushed on the WebSocket (a visual
// cue, and a tone for urgent ones when sound is on), acknowledge, resolve with a note, and each
// alert's history (who did what, when).
import { ApiError, enc, get, getAll, post, Socket } from "./api.js";
import { clear, h, localTime, message, showFatal, startPage } from "./ui.js";

const patients = new Map(); // id -> Patient (name, tz)
const cards = new Map(); // alert id -> card element
let role = "viewer";
let audio = null;
const seen = { received: [], new_at_ms: {}, tones: 0 }; // tones: urgent tones played
window.kinetrackAlerts = seen;

function tzOf(a) {
  return (patients.get(a.patient_id) || {}).tz || "UTC";
}

function wanted(a) {
  const f = document.getElementById("filter").value;
  return f === "open" ? a.state !== "resolved" : a.state === f;
}

// The alert's history as the server keeps it; a list item without one shows its lifecycle fields.
function history(a) {
  if (a.history) return a.history;
  const out = [{ at: a.raised_at, by: "system", action: "raised" }];
  if (a.acknowledged_at) out.push({ at: a.acknowledged_at, by: a.acknowledged_by, action: "acknowledged" });
  if (a.resolved_at) out.push({ at: a.resolved_at, by: a.resolved_by, action: "resolved" });
  return out;
}

function historyList(a) {
  const tz = tzOf(a);
  const items = history(a).map((e) =>
    h("li", {}, `${localTime(e.at, tz, { seconds: true })} — ${e.by || "system"}: ${e.action}${e.note ? ` — “${e.note}”` : ""}`),
  );
  return h("ol", { class: "history", "aria-label": "History" }, items.length ? items : h("li", {}, "raised; no action yet"));
}

// The history, folded; opening it reads the alert's full history (with notes) from the server.
function historyDetails(a) {
  const box = h("details", { class: "hist", open: Boolean(a.history) }, h("summary", {}, "History"), historyList(a));
  box.addEventListener("toggle", async () => {
    if (!box.open || box.dataset.loaded) return;
    try {
      const full = await get(`/alerts/${enc(a.id)}`);
      box.querySelector("ol.history").replaceWith(historyList(full));
      box.dataset.loaded = "1";
    } catch (err) {
      message(document.getElementById("msg"), "error", `Could not read the alert's history: ${err.message}`);
    }
  });
  if (a.history) box.dataset.loaded = "1";
  return box;
}

function card(a, fresh = false) {
  const tz = tzOf(a);
  const p = patients.get(a.patient_id);
  const note = h("input", { type: "text", "aria-label": "Note", placeholder: "note (optional when acknowledging)", size: 32 });
  const act = async (action) => {
    try {
      const updated = await post(`/alerts/${enc(a.id)}/${action}`, note.value ? { note: note.value } : {});
      show(updated.history ? updated : await get(`/alerts/${enc(a.id)}`));
    } catch (err) {
      message(document.getElementById("msg"), "error", `Could not ${action} the alert: ${err.message}`);
    }
  };
  const actions = h("div", { class: "actions" });
  if (role !== "viewer" && a.state !== "resolved") {
    if (a.state === "new") actions.append(h("button", { type: "button", class: "ack", onclick: () => act("acknowledge") }, "Acknowledge"));
    actions.append(note, h("button", { type: "button", class: "secondary resolve", onclick: () => act("resolve") }, "Resolve"));
  }
  return h(
    "article",
    { class: `alert-card ${a.severity}${fresh ? " fresh" : ""}`, dataset: { alertId: a.id, state: a.state, rule: a.rule, patientId: a.patient_id } },
    h(
      "div",
      {},
      h("span", { class: `sev ${a.severity}` }, a.severity),
      " ",
      h("strong", {}, a.rule.replace("_", " ")),
      " — ",
      h("a", { href: `/app/patients/${enc(a.patient_id)}#today` }, p ? p.name || p.id : a.patient_id),
      h("span", { class: "muted" }, ` · ${a.state}${a.late ? " · late (from a backlog)" : ""}`),
    ),
    h("div", {}, a.message),
    h("div", { class: "muted" }, `event ${localTime(a.event_time, tz, { seconds: true })} · raised ${localTime(a.raised_at, tz, { seconds: true })}`),
    historyDetails(a),
    actions,
  );
}

function show(a, fresh = false) {
  const old = cards.get(a.id);
  if (!wanted(a)) {
    if (old) old.remove();
    cards.delete(a.id);
    return;
  }
  const el = card(a, fresh);
  if (old) old.replaceWith(el);
  else document.getElementById("alerts").prepend(el);
  cards.set(a.id, el);
  empty();
}

function empty() {
  const box = document.getElementById("alerts");
  const none = box.querySelector(".none");
  if (cards.size && none) none.remove();
  if (!cards.size && !none) box.append(h("p", { class: "muted none" }, "No alerts here."));
}

function beep() {
  if (!audio) return;
  const o = audio.createOscillator();
  const g = audio.createGain();
  o.frequency.value = 880;
  g.gain.setValueAtTime(0.25, audio.currentTime);
  g.gain.exponentialRampToValueAtTime(0.001, audio.currentTime + 0.6);
  o.connect(g).connect(audio.destination);
  o.start();
  o.stop(audio.currentTime + 0.6);
  seen.tones += 1;
}

function urgentCue(a) {
  const b = document.getElementById("banner");
  const p = patients.get(a.patient_id);
  b.textContent = `URGENT: ${a.rule.replace("_", " ")} — ${p ? p.name || p.id : a.patient_id} at ${localTime(a.event_time, tzOf(a), { seconds: true })}`;
  b.hidden = false;
  beep();
}

async function load() {
  const f = document.getElementById("filter").value;
  const states = f === "open" ? ["new", "acknowledged"] : [f];
  const lists = await Promise.all(states.map((s) => getAll(`/alerts?state=${s}`, { max: 1000 })));
  const all = lists.flat().sort((x, y) => new Date(x.raised_at) - new Date(y.raised_at));
  clear(document.getElementById("alerts"));
  cards.clear();
  for (const a of all) show(a);
  empty();
}

async function main() {
  const user = await startPage("Alerts");
  role = user.role;
  for (const p of await getAll("/patients")) patients.set(p.id, p);
  document.getElementById("filter").addEventListener("change", () => load().catch(showFatal));
  const sound = document.getElementById("sound");
  sound.addEventListener("click", () => {
    if (!audio) audio = new AudioContext();
    const on = sound.getAttribute("aria-pressed") !== "true";
    sound.setAttribute("aria-pressed", String(on));
    sound.textContent = `Sound for urgent alerts: ${on ? "on" : "off"}`;
    if (!on) {
      audio.close();
      audio = null;
    }
  });
  document.getElementById("banner").addEventListener("click", (ev) => (ev.currentTarget.hidden = true));
  const state = document.getElementById("live-state");
  const sock = new Socket(
    async (m) => {
      if (m.type !== "alert") return;
      const a = m.alert;
      if (!patients.has(a.patient_id)) {
        try {
          patients.set(a.patient_id, await get(`/patients/${enc(a.patient_id)}`));
        } catch (err) {
          if (!(err instanceof ApiError)) throw err;
        }
      }
      const fresh = m.event === "new" && !cards.has(a.id);
      if (fresh) {
        seen.received.push(a.id);
        seen.new_at_ms[a.id] = Date.now();
      }
      show(a, fresh);
      if (fresh && a.severity === "urgent") urgentCue(a);
    },
    (s) => (state.textContent = s === "open" ? "live: new alerts appear here" : "reconnecting…"),
  );
  sock.subscribe({ topics: ["alerts"] });
  await load();
  document.body.dataset.ready = "1";
}

main().catch(showFatal);
