// Shared page parts: the element builder (values always go in as text, never as markup), the
// header with navigation and sign-out, and clock times in the patient's zone with the zone shown.
import { get, post } from "./api.js";

// h("td", {class: "x", onclick: fn}, "text", child, ...) — strings become text nodes.
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith("on") && typeof v === "function") el.addEventListener(k.slice(2), v);
    else if (k === "class") el.className = v;
    else if (k === "dataset") Object.assign(el.dataset, v);
    else if (v === true) el.setAttribute(k, "");
    else el.setAttribute(k, String(v));
  }
  for (const c of children.flat()) {
    if (c === undefined || c === null || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

export function clear(el) {
  while (el.firstChild) el.removeChild(el.firstChild);
  return el;
}

export function message(el, kind, text) {
  clear(el);
  if (!text) {
    el.hidden = true;
    return;
  }
  el.hidden = false;
  el.className = `msg ${kind}`;
  el.textContent = text;
}

const fmtCache = new Map();
function formatter(tz, opts) {
  const key = tz + JSON.stringify(opts);
  if (!fmtCache.has(key)) fmtCache.set(key, new Intl.DateTimeFormat("en-GB", { timeZone: tz, ...opts }));
  return fmtCache.get(key);
}

// Short name of the zone at that instant ("CET", "GMT+1"), from Intl.
export function zoneName(tz, date = new Date()) {
  const part = formatter(tz, { timeZoneName: "short" }).formatToParts(date).find((p) => p.type === "timeZoneName");
  return part ? part.value : tz;
}

// "24 Dec 13:05 CET": a UTC instant (ISO string, Date or unix ms) as clock time in the zone `tz`.
export function localTime(iso, tz = "UTC", { date = true, seconds = false } = {}) {
  if (iso === null || iso === undefined || iso === "") return "—";
  const d = iso instanceof Date ? iso : new Date(iso);
  if (Number.isNaN(d.getTime())) return "—";
  const opts = { hour: "2-digit", minute: "2-digit", hourCycle: "h23" };
  if (seconds) opts.second = "2-digit";
  if (date) Object.assign(opts, { day: "numeric", month: "short" });
  return `${formatter(tz, opts).format(d)} ${zoneName(tz, d)}`;
}

// Local calendar date "YYYY-MM-DD" of an instant in zone tz.
export function localDate(d, tz) {
  const p = Object.fromEntries(
    formatter(tz, { year: "numeric", month: "2-digit", day: "2-digit" })
      .formatToParts(d)
      .map((x) => [x.type, x.value]),
  );
  return `${p.year}-${p.month}-${p.day}`;
}

// The UTC instant of local midnight that starts the local day containing `d` in zone tz.
export function localMidnight(d, tz) {
  const p = Object.fromEntries(
    formatter(tz, { year: "numeric", month: "2-digit", day: "2-digit", hour: "2-digit", minute: "2-digit", second: "2-digit", hourCycle: "h23" })
      .formatToParts(d)
      .map((x) => [x.type, x.value]),
  );
  const asUtc = Date.UTC(+p.year, +p.month - 1, +p.day, +p.hour, +p.minute, +p.second);
  const offset_ms = asUtc - Math.floor(d.getTime() / 1000) * 1000; // zone offset at d
  const mid = Date.UTC(+p.year, +p.month - 1, +p.day) - offset_ms;
  return new Date(mid);
}

export function ago(iso) {
  if (!iso) return "";
  const s = (Date.now() - new Date(iso).getTime()) / 1000;
  if (s < 90) return `${Math.max(0, Math.round(s))} s ago`;
  if (s < 5400) return `${Math.round(s / 60)} min ago`;
  if (s < 172800) return `${Math.round(s / 3600)} h ago`;
  return `${Math.round(s / 86400)} days ago`;
}

export function hours(h) {
  if (h === null || h === undefined || !Number.isFinite(h)) return "—";
  const m = Math.round(h * 60);
  return `${Math.floor(m / 60)} h ${String(m % 60).padStart(2, "0")} min`;
}

export const SEVERITIES = ["urgent", "warning", "info"];

export function severityChips(counts) {
  return SEVERITIES.filter((s) => counts && counts[s] > 0).map((s) =>
    h("span", { class: `sev ${s}`, title: `${counts[s]} open ${s}` }, `${counts[s]} ${s}`),
  );
}

const NAV = [
  ["/app/", "Patients"],
  ["/app/alerts", "Alerts"],
  ["/app/admin", "Admin", "admin"],
];

// Fetches the signed-in user (redirects to sign-in when there is none) and draws the header.
export async function startPage(active) {
  const me = await get("/auth/me");
  const user = me.user || me;
  sessionStorage.setItem("kinetrack.signedIn", "1");
  const header = document.querySelector("header.top");
  clear(header);
  const nav = h("nav", { "aria-label": "Main" });
  for (const [href, label, role] of NAV) {
    if (role && user.role !== role) continue;
    const a = h("a", { href, "aria-current": active === label ? "page" : null }, label);
    if (label === "Alerts") a.append(h("span", { class: "badge-count", id: "nav-alert-count", hidden: true }));
    nav.append(a);
  }
  const out = h("button", { class: "secondary", type: "button", id: "signout" }, "Sign out");
  out.addEventListener("click", async () => {
    try {
      await post("/auth/logout", {}, { redirectOn401: false });
    } catch {
      /* already signed out */
    }
    sessionStorage.removeItem("kinetrack.signedIn");
    location.replace("/app/login?reason=signedout");
  });
  header.append(
    h("span", { class: "brand" }, "kinetrack"),
    nav,
    h("span", { class: "who" }, h("span", {}, `${user.display_name || user.username} · ${user.role}`), out),
  );
  return user;
}

// Shows an unexpected failure on the page rather than leaving it blank.
export function showFatal(err) {
  const main = document.querySelector("main");
  const box = h("div", { class: "msg error", role: "alert" }, `Could not load this page: ${err.message || err}`);
  main.prepend(box);
}
