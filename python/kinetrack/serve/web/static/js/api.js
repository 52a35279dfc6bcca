// The JSON API of `kinetrack serve` (serve/API.md) as the pages use it: same origin, the
// HttpOnly session cookie set at sign-in, RFC 9457 problem documents turned into ApiError.
export const API = "/api/v1";

export class ApiError extends Error {
  constructor(status, problem) {
    super((problem && (problem.detail || problem.title)) || `HTTP ${status}`);
    this.status = status;
    this.problem = problem || {};
  }
}

// Where a page goes when the session is missing or has expired (the login page says which).
export function toLogin(reason) {
  const next = location.pathname + location.search;
  const q = new URLSearchParams({ reason });
  if (!next.startsWith("/app/login")) q.set("next", next);
  location.replace(`/app/login?${q}`);
}

export async function request(method, path, body, { redirectOn401 = true } = {}) {
  const init = { method, credentials: "same-origin", headers: { Accept: "application/json, application/problem+json" } };
  if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  const res = await fetch(API + path, init);
  if (res.status === 204) return null;
  const type = res.headers.get("Content-Type") || "";
  const data = type.includes("json") ? await res.json() : await res.text();
  if (!res.ok) {
    const err = new ApiError(res.status, typeof data === "object" ? data : { detail: String(data) });
    if (res.status === 401 && redirectOn401) {
      toLogin(sessionStorage.getItem("kinetrack.signedIn") ? "expired" : "signin");
      // The page is going away; keep callers from rendering an error meanwhile.
      await new Promise(() => {});
    }
    throw err;
  }
  return data;
}

export const get = (path, opts) => request("GET", path, undefined, opts);
export const post = (path, body, opts) => request("POST", path, body ?? {}, opts);
export const patch = (path, body) => request("PATCH", path, body);
export const put = (path, body) => request("PUT", path, body);
export const del = (path) => request("DELETE", path);

// Every page of a paginated list (`{items, next_cursor}`), up to `max` items.
export async function getAll(path, { limit = 1000, max = 100000 } = {}) {
  const items = [];
  let cursor = null;
  do {
    const sep = path.includes("?") ? "&" : "?";
    const page = await get(`${path}${sep}limit=${limit}${cursor ? `&cursor=${encodeURIComponent(cursor)}` : ""}`);
    items.push(...page.items);
    cursor = page.next_cursor;
  } while (cursor && items.length < max);
  return items;
}

export const enc = encodeURIComponent;

// One WebSocket to /api/v1/ws (the cookie authenticates it), re-opened with backoff when it
// drops; subscriptions are re-sent after every (re)connect. onMessage gets each parsed message.
export class Socket {
  constructor(onMessage, onState = () => {}) {
    this.onMessage = onMessage;
    this.onState = onState;
    this.subs = [];
    this.backoff_ms = 500;
    this.closed = false;
    this.open();
  }
  open() {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    const ws = new WebSocket(`${proto}//${location.host}${API}/ws`);
    this.ws = ws;
    ws.onopen = () => {
      this.backoff_ms = 500;
      this.onState("open");
      for (const s of this.subs) ws.send(JSON.stringify(s));
    };
    ws.onmessage = (ev) => {
      let msg;
      try {
        msg = JSON.parse(ev.data);
      } catch {
        return;
      }
      this.onMessage(msg);
    };
    ws.onclose = (ev) => {
      this.onState("closed", ev.code);
      if (this.closed) return;
      if (ev.code === 4401) {
        toLogin("expired");
        return;
      }
      setTimeout(() => this.open(), this.backoff_ms);
      this.backoff_ms = Math.min(this.backoff_ms * 2, 10000);
    };
  }
  subscribe(msg) {
    const m = { type: "subscribe", ...msg };
    this.subs.push(m);
    if (this.ws.readyState === WebSocket.OPEN) this.ws.send(JSON.stringify(m));
  }
  close() {
    this.closed = true;
    this.ws.close();
  }
}
