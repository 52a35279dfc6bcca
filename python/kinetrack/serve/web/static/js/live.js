// Live view of one patient: the sensor's 3-D orientation (three.js), the "down" vector, the
// acceleration and angular-rate traces of the last WINDOW_S seconds (uPlot), posture and
// activity now. Samples come on the WebSocket (`live` messages); each animation frame draws the
// newest one. What was drawn is exposed as `window.kinetrackLive` (and data-quat on the 3-D
// box) so tests and the benchmark can compare it with the simulator's truth.
import { get, enc, Socket } from "./api.js";
import { localTime } from "./ui.js";

const WINDOW_S = 20;
const MAX_FPS = 30;
const MIN_FRAME_MS = 1000 / MAX_FPS - 2; // rAF ticks jitter by a millisecond or two
const CHART_PERIOD_MS = 50; // traces redrawn at most 20 times a second; the 3-D view every frame
const LATENCY_KEEP = 20000; // recent sample-to-screen delays kept for the benchmark (bounded)
const POSTURE_NAMES = ["lying", "sitting", "standing", "upright, moving", "transition"];
const BANDS = [
  [258.7, "vigorous"],
  [69.1, "moderate"],
  [47.4, "light"],
  [0, "sedentary"],
];

function activityText(enmo_mg) {
  if (enmo_mg === null || enmo_mg === undefined || !Number.isFinite(enmo_mg)) return "—";
  const band = BANDS.find(([lo]) => enmo_mg >= lo)[1];
  return `${band} (${enmo_mg.toFixed(0)} mg)`;
}

function postureText(p) {
  if (p === null || p === undefined) return "—";
  return typeof p === "number" ? POSTURE_NAMES[p] || String(p) : String(p).replace("_", " ");
}

// Rolling window of samples: columns t, acc x/y/z, gyr x/y/z; old samples dropped (bounded).
class Window {
  constructor() {
    this.cols = Array.from({ length: 7 }, () => []);
  }
  push(t, acc, gyr) {
    const c = this.cols;
    const last = c[0].length ? c[0][c[0].length - 1] : null;
    if (last !== null && t < last - 5) for (const col of c) col.length = 0; // a new stream: device time restarts
    else if (last !== null && t <= last) return; // a repeated sample
    c[0].push(t);
    for (let k = 0; k < 3; k++) {
      c[1 + k].push(acc[k]);
      c[4 + k].push(gyr[k]);
    }
  }
  trim() {
    const t = this.cols[0];
    if (!t.length) return;
    const cut = t[t.length - 1] - WINDOW_S;
    let n = 0;
    while (n < t.length && t[n] < cut) n++;
    if (n) for (const col of this.cols) col.splice(0, n);
  }
  series(offset) {
    const t = this.cols[0];
    const x = t.map((v) => v - offset);
    return [
      [x, this.cols[1], this.cols[2], this.cols[3]],
      [x, this.cols[4], this.cols[5], this.cols[6]],
    ];
  }
}

function chart(el, label, unit) {
  const colors = ["#c62828", "#2e7d32", "#1565c0"];
  const opts = {
    width: Math.max(300, el.clientWidth || 600),
    height: 180,
    scales: { x: { time: false, range: [-WINDOW_S, 0] } },
    axes: [{ label: "seconds before the newest sample" }, { label: unit, size: 56 }],
    series: [{ label: "t (s)" }, ...["x", "y", "z"].map((a, i) => ({ label: `${label} ${a}`, stroke: colors[i], width: 1.5 }))],
    legend: { live: false },
    cursor: { show: false },
  };
  return new uPlot(opts, [[], [], [], []], el);
}

function setupScene(container) {
  // No multisampling: it is costly where WebGL is rendered in software (headless Chromium here).
  const renderer = new THREE.WebGLRenderer({ antialias: false, powerPreference: "low-power" });
  renderer.setPixelRatio(1);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf7f9fb);
  const camera = new THREE.PerspectiveCamera(38, 1, 0.1, 50);
  camera.up.set(0, 0, 1); // the scene is the earth frame itself: east-north-up
  camera.position.set(2.4, -3.0, 1.7);
  camera.lookAt(0, 0, 0);
  scene.add(new THREE.AmbientLight(0xffffff, 1.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(2, -3, 5);
  scene.add(sun);
  const grid = new THREE.GridHelper(3, 12, 0x8a96a3, 0xc9d1d9);
  grid.rotation.x = Math.PI / 2; // GridHelper lies in x-z; the floor is x-y here
  grid.position.z = -0.9;
  scene.add(grid);
  const body = new THREE.Group();
  const box = new THREE.Mesh(new THREE.BoxGeometry(0.36, 0.2, 0.9), new THREE.MeshLambertMaterial({ color: 0x7fa7cf }));
  body.add(box);
  const axes = [
    [new THREE.Vector3(1, 0, 0), 0xc62828],
    [new THREE.Vector3(0, 1, 0), 0x2e7d32],
    [new THREE.Vector3(0, 0, 1), 0x1565c0],
  ];
  for (const [dir, color] of axes) body.add(new THREE.ArrowHelper(dir, new THREE.Vector3(0, 0, 0), 0.75, color, 0.12, 0.07));
  const down = new THREE.ArrowHelper(new THREE.Vector3(0, 0, -1), new THREE.Vector3(0, 0, 0), 0.9, 0x111111, 0.14, 0.08);
  body.add(down);
  scene.add(body);
  const resize = () => {
    const w = Math.max(200, container.clientWidth);
    renderer.setSize(w, w, false);
    camera.aspect = 1;
    camera.updateProjectionMatrix();
  };
  resize();
  new ResizeObserver(resize).observe(container);
  container.append(renderer.domElement);
  return { renderer, scene, camera, body, down };
}

export class Live {
  constructor(patient) {
    this.patient = patient;
    this.tz = patient.tz || "UTC";
    this.win = new Window();
    this.latest = null; // newest sample: {t, t_utc, quat, down, acc, gyr}
    this.pending = []; // wall-clock times of the samples received since the last frame
    this.received = []; // page times at which the messages of those samples arrived
    this.traced = []; // the newest sample's way through the server, per message (see `breakdown`)
    // The per-sample delay lists below are for a benchmark or test (`?measure` in the page's URL);
    // a clinician's page keeps only the latest delay, so it holds nothing that grows with time.
    this.measure = new URLSearchParams(location.search).has("measure");
    this.drawnT = null;
    this.frames = 0;
    this.fpsFrames = 0;
    this.fpsSince = performance.now();
    this.lastChart = 0;
    this.lastFrame = 0;
    this.paused = false;
    this.state = {
      quat: null,
      t: null,
      t_utc: null,
      frames: 0,
      fps: 0,
      latency_ms: null,
      latencies_ms: [],
      page_latencies_ms: [],
      // Per drawn message, wall-clock instants (unix ms) of its newest sample: taken (t_utc),
      // upload arrived, analysis began, session done, pushed, message in, on screen (bounded).
      breakdown: [],
      samples: 0,
      posture: null,
      enmo_mg: null,
    };
    window.kinetrackLive = this.state;
    this.box = document.getElementById("live-3d");
    try {
      this.gl = setupScene(this.box);
    } catch (err) {
      this.gl = null;
      document.getElementById("live-legend").textContent = `3-D view unavailable in this browser (${err.message}).`;
    }
    this.charts = [chart(document.getElementById("chart-acc"), "acc", "m/s²"), chart(document.getElementById("chart-gyr"), "gyr", "rad/s")];
    new ResizeObserver(() => {
      for (const c of this.charts) c.setSize({ width: Math.max(300, c.root.parentElement.clientWidth), height: 180 });
    }).observe(document.getElementById("chart-acc"));
    this.loadStatus();
    this.sock = new Socket((m) => this.onMessage(m));
    this.sock.subscribe({ topics: ["live"], patient_id: patient.id });
    const loop = () => {
      this.frame();
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  async loadStatus() {
    const s = await get(`/patients/${enc(this.patient.id)}/status`);
    if (s.posture !== undefined) this.showFacts(s.posture_now ?? s.posture, s.enmo_mg_now ?? s.enmo_mg);
    if (s.state !== "streaming") {
      const msg = document.getElementById("live-msg");
      msg.hidden = false;
      msg.textContent =
        s.state === "never_seen" ? "No data from this patient yet." : `Offline: last data ${localTime(s.last_data_at, this.tz)}.`;
    }
  }

  showFacts(posture, enmo_mg) {
    this.state.posture = posture ?? null;
    this.state.enmo_mg = enmo_mg ?? null;
    document.getElementById("live-posture").textContent = postureText(posture);
    document.getElementById("live-activity").textContent = activityText(enmo_mg);
  }

  onMessage(m) {
    if (m.type === "status" && m.patient_id === this.patient.id && m.state !== "streaming") {
      const msg = document.getElementById("live-msg");
      msg.hidden = false;
      msg.textContent = `Offline: last data ${localTime(m.last_data_at, this.tz)}.`;
      return;
    }
    if (m.type !== "live" || m.patient_id !== this.patient.id || !m.t || !m.t.length) return;
    document.getElementById("live-msg").hidden = true;
    const n = m.t.length;
    for (let i = 0; i < n; i++) this.win.push(m.t[i], m.acc[i], m.gyr[i]);
    const last = n - 1;
    const t_utc = m.t_utc ? m.t_utc[last] : null;
    // Drawn with the next frame; bounded while frames do not run (tab hidden or paused).
    if (m.t_utc && !this.paused) for (const u of m.t_utc) this.pending.push(u);
    if (!this.paused) this.received.push(performance.now()); // the page's own part: message in → on screen
    if (!this.paused && m.timing && t_utc) {
      const k = m.timing;
      const ms = (v) => (v === null || v === undefined ? null : v * 1000);
      this.traced.push([t_utc * 1000, ms(k.arrived), ms(k.fed), ms(k.analysed), ms(m.sent_at), performance.timeOrigin + performance.now()]);
    }
    if (this.pending.length > 5000) this.pending.splice(0, this.pending.length - 5000);
    if (this.received.length > 500) this.received.splice(0, this.received.length - 500);
    if (this.traced.length > 500) this.traced.splice(0, this.traced.length - 500);
    this.latest = {
      t: m.t[last],
      t_utc,
      quat: m.quat ? m.quat[last] : null,
      down: m.down ? m.down[last] : null,
    };
    this.state.samples += n;
    // The provisional values of the latest second first (seconds old), else the settled ones.
    if ("posture" in m || "enmo_mg" in m) this.showFacts(m.posture_now ?? m.posture, m.enmo_mg_now ?? m.enmo_mg);
  }

  pause() {
    this.paused = true;
  }
  resume() {
    this.paused = false;
  }

  frame() {
    if (this.paused) return;
    const now = performance.now();
    if (now - this.lastFrame < MIN_FRAME_MS) return; // at most MAX_FPS: enough for motion, half the CPU of 60
    this.lastFrame = now;
    const s = this.latest;
    if (s && s.t !== this.drawnT) {
      if (this.gl && s.quat) {
        const [w, x, y, z] = s.quat;
        this.gl.body.quaternion.set(x, y, z, w).normalize();
      }
      if (this.gl && s.down) {
        const d = new THREE.Vector3(s.down[0], s.down[1], s.down[2]);
        if (d.lengthSq() > 0) this.gl.down.setDirection(d.normalize());
      }
    }
    if (this.gl) this.gl.renderer.render(this.gl.scene, this.gl.camera);
    this.frames++;
    this.fpsFrames++;
    if (s && s.t !== this.drawnT) {
      this.drawnT = s.t;
      const q = this.gl ? this.gl.body.quaternion : null;
      this.state.quat = q ? [q.w, q.x, q.y, q.z] : s.quat;
      this.state.t = s.t;
      this.state.t_utc = s.t_utc;
      if (this.box) this.box.dataset.quat = JSON.stringify(this.state.quat);
      if (this.pending.length) {
        // Every sample that reached the screen with this frame (traces and 3-D view), after the draw call.
        const now_ms = performance.timeOrigin + performance.now();
        this.state.latency_ms = now_ms - this.pending[this.pending.length - 1] * 1000;
        if (this.measure) {
          for (const u of this.pending) this.state.latencies_ms.push(now_ms - u * 1000);
          const now_rel = performance.now();
          for (const r of this.received) this.state.page_latencies_ms.push(now_rel - r);
          for (const r of this.traced) this.state.breakdown.push([...r, now_ms]);
        }
        this.pending.length = 0;
        this.received.length = 0;
        this.traced.length = 0;
        if (this.state.breakdown.length > LATENCY_KEEP / 4) this.state.breakdown.splice(0, this.state.breakdown.length - LATENCY_KEEP / 8);
        if (this.state.page_latencies_ms.length > LATENCY_KEEP) this.state.page_latencies_ms.splice(0, this.state.page_latencies_ms.length - LATENCY_KEEP / 2);
        if (this.state.latencies_ms.length > LATENCY_KEEP) this.state.latencies_ms.splice(0, this.state.latencies_ms.length - LATENCY_KEEP / 2);
      }
      if (now - this.lastChart >= CHART_PERIOD_MS) {
        this.lastChart = now;
        this.win.trim();
        const [acc, gyr] = this.win.series(s.t);
        this.charts[0].setData(acc, true);
        this.charts[1].setData(gyr, true);
        this.updateText(s);
      }
    }
    this.state.frames = this.frames;
    if (now - this.fpsSince >= 1000) {
      this.state.fps = (1000 * this.fpsFrames) / (now - this.fpsSince);
      this.fpsFrames = 0;
      this.fpsSince = now;
      document.getElementById("live-fps").textContent = this.state.fps.toFixed(0);
    }
  }

  updateText(s) {
    const d = s.down;
    document.getElementById("live-down").textContent = d ? `[${d.map((v) => v.toFixed(2)).join(", ")}]` : "—";
    document.getElementById("live-time").textContent = s.t_utc
      ? localTime(new Date(s.t_utc * 1000), this.tz, { seconds: true })
      : `${s.t.toFixed(1)} s device time`;
    const lat = this.state.latency_ms;
    document.getElementById("live-latency").textContent = lat === null ? "—" : `${Math.round(lat)} ms`;
  }
}
