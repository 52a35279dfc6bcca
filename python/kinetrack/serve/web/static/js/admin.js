// Admin: users and roles, patients and their clinicians, device pairing (a device token shown
// once, as text and as a QR code for the gateway) and revocation.
import { del, enc, getAll, patch, post, put } from "./api.js";
import { clear, h, localTime, message, showFatal, startPage } from "./ui.js";

const msg = () => document.getElementById("msg");
let users = [];
let patients = [];

function ok(text) {
  message(msg(), "ok", text);
}
function fail(err) {
  message(msg(), "error", err.message || String(err));
}

function fillSelect(sel, items, label) {
  const keep = sel.value;
  clear(sel);
  for (const it of items) sel.append(h("option", { value: it.value }, label(it)));
  if (keep) sel.value = keep;
}

async function loadUsers() {
  users = await getAll("/users");
  const tbody = clear(document.querySelector("#users tbody"));
  for (const u of users) {
    const role = h("select", { "aria-label": `Role of ${u.username}` }, ...["admin", "clinician", "viewer"].map((r) => h("option", { value: r, selected: r === u.role }, r)));
    role.addEventListener("change", () =>
      patch(`/users/${enc(u.username)}`, { role: role.value }).then(() => ok(`${u.username} is now ${role.value}.`), fail),
    );
    const active = h("input", { type: "checkbox", checked: !u.disabled, "aria-label": `${u.username} may sign in` });
    active.addEventListener("change", () =>
      patch(`/users/${enc(u.username)}`, { disabled: !active.checked }).then(
        () => ok(`${u.username} ${active.checked ? "may sign in again" : "is disabled"}.`),
        fail,
      ),
    );
    tbody.append(h("tr", { dataset: { username: u.username } }, h("td", {}, u.display_name || u.username, h("div", { class: "muted mono" }, u.username)), h("td", {}, role), h("td", {}, active)));
  }
  fillSelect(document.getElementById("a-user"), users.filter((u) => u.role !== "admin").map((u) => ({ value: u.username, u })), (x) => `${x.u.display_name || x.u.username} (${x.u.role})`);
}

async function loadPatients() {
  patients = await getAll("/patients");
  const tbody = clear(document.querySelector("#patients tbody"));
  for (const p of patients)
    tbody.append(h("tr", { dataset: { patientId: p.id } }, h("td", {}, h("a", { href: `/app/patients/${enc(p.id)}` }, p.name || p.id), h("div", { class: "muted mono" }, p.id)), h("td", {}, p.tz), h("td", {}, p.state.replace("_", " "))));
  const opts = patients.map((p) => ({ value: p.id, p }));
  fillSelect(document.getElementById("a-patient"), opts, (x) => `${x.p.name} (${x.p.id})`);
  fillSelect(document.getElementById("d-patient"), opts, (x) => `${x.p.name} (${x.p.id})`);
}

async function loadDevices() {
  const pid = document.getElementById("d-patient").value;
  const tbody = clear(document.querySelector("#devices tbody"));
  if (!pid) return;
  const p = patients.find((x) => x.id === pid);
  for (const d of await getAll(`/patients/${enc(pid)}/devices`)) {
    const revoke = h("button", { type: "button", class: "danger", disabled: d.revoked }, "Revoke");
    revoke.addEventListener("click", async () => {
      if (!confirm(`Revoke the token of device ${d.id}? Its gateway can no longer upload.`)) return;
      try {
        await del(`/devices/${enc(d.id)}/token`);
        ok(`Device ${d.id} revoked.`);
        await loadDevices();
      } catch (err) {
        fail(err);
      }
    });
    const renew = h("button", { type: "button", class: "secondary" }, "New token");
    renew.addEventListener("click", async () => {
      try {
        const t = await post(`/devices/${enc(d.id)}/token`, {});
        showToken(d.id, t.token);
        await loadDevices();
      } catch (err) {
        fail(err);
      }
    });
    tbody.append(
      h(
        "tr",
        { dataset: { deviceId: d.id, revoked: String(d.revoked) } },
        h("td", { class: "mono" }, d.id),
        h("td", {}, d.label || ""),
        h("td", {}, localTime(d.last_seen_at, (p && p.tz) || "UTC")),
        h("td", {}, d.revoked ? "revoked" : "active"),
        h("td", {}, revoke, " ", renew),
      ),
    );
  }
}

// The token is shown once: as text to copy and as a QR code the gateway's camera or app reads.
function showToken(deviceId, token) {
  const box = clear(document.getElementById("token"));
  box.hidden = false;
  box.className = "token-box";
  const payload = `kinetrack-pair:?server=${encodeURIComponent(location.origin)}&device=${encodeURIComponent(deviceId)}&token=${encodeURIComponent(token)}`;
  const qr = qrcode(0, "M");
  qr.addData(payload);
  qr.make();
  const img = h("img", { src: qr.createDataURL(4, 4), alt: `QR code pairing device ${deviceId}`, id: "token-qr" });
  const copy = h("button", { type: "button", class: "secondary" }, "Copy token");
  copy.addEventListener("click", () => navigator.clipboard.writeText(token).then(() => ok("Token copied."), fail));
  box.append(
    img,
    h(
      "div",
      {},
      h("strong", {}, `Device ${deviceId}: this token is shown only once.`),
      h("p", {}, "Give it to the gateway: ", h("code", { class: "mono" }, `kinetrack record --upload ${location.origin} --device-token …`)),
      h("code", { id: "token-text", class: "mono" }, token),
      h("div", {}, copy),
    ),
  );
  box.dataset.payload = payload;
}

async function main() {
  const me = await startPage("Admin");
  if (me.role !== "admin") {
    message(msg(), "error", "Only an administrator can open this page.");
    document.querySelector(".admin-grid").hidden = true;
    document.querySelector("#h-devices").parentElement.hidden = true;
    return;
  }
  const zones = document.getElementById("zones");
  for (const z of Intl.supportedValuesOf ? Intl.supportedValuesOf("timeZone") : []) zones.append(h("option", { value: z }));
  await Promise.all([loadUsers(), loadPatients()]);
  await loadDevices();
  document.getElementById("d-patient").addEventListener("change", () => loadDevices().catch(fail));
  document.getElementById("user-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    try {
      const u = await post("/users", {
        username: document.getElementById("u-name").value.trim(),
        display_name: document.getElementById("u-display").value.trim() || undefined,
        role: document.getElementById("u-role").value,
        password: document.getElementById("u-pass").value,
      });
      ev.target.reset();
      ok(`User ${u.username} added.`);
      await loadUsers();
    } catch (err) {
      fail(err);
    }
  });
  document.getElementById("patient-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    try {
      const body = { name: document.getElementById("p-name").value.trim(), tz: document.getElementById("p-tz").value.trim() };
      const id = document.getElementById("p-id").value.trim();
      if (id) body.id = id;
      const p = await post("/patients", body);
      ev.target.reset();
      ok(`Patient ${p.name} (${p.id}) added.`);
      await loadPatients();
    } catch (err) {
      fail(err);
    }
  });
  const assign = async (how) => {
    const pid = document.getElementById("a-patient").value;
    const user = document.getElementById("a-user").value;
    try {
      if (how === "put") await put(`/patients/${enc(pid)}/clinicians/${enc(user)}`);
      else await del(`/patients/${enc(pid)}/clinicians/${enc(user)}`);
      ok(`${user} ${how === "put" ? "now sees" : "no longer sees"} patient ${pid}.`);
    } catch (err) {
      fail(err);
    }
  };
  document.getElementById("assign-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    assign("put");
  });
  document.getElementById("unassign").addEventListener("click", () => assign("delete"));
  document.getElementById("device-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const pid = document.getElementById("d-patient").value;
    try {
      const label = document.getElementById("d-label").value.trim();
      const d = await post(`/patients/${enc(pid)}/devices`, label ? { label } : {});
      showToken(d.id, d.token);
      await loadDevices();
    } catch (err) {
      fail(err);
    }
  });
  document.body.dataset.ready = "1";
}

main().catch(showFatal);
