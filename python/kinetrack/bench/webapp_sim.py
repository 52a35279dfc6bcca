"""A real `kinetrack serve` with simulated patients, for the web app's browser tests and
`kinetrack bench webapp`: the server runs as its own process on a free 127.0.0.1 port in a
temporary data directory (set up with `kinetrack admin init`, then over the API as admin);
each simulated patient's gateway uploads the simulator's packets, byte-exact in the device's
wire format, in real time as sequenced, hashed and signed chunks (the ingest protocol of
serve/API.md). The simulator's truth (orientation per packet) stays with the gateway so a test
can compare what the page shows with what the device did."""

from __future__ import annotations

import hashlib
import http.client
import json
import logging
import os
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)
PASSWORD = "kinetrack-test-pw"  # every account of a throwaway test server


class Api:
    """A small JSON client of one server (keeps one connection; not thread-safe: one per thread)."""

    def __init__(self, port: int, token: str | None = None) -> None:
        self.port = port
        self.token = token
        self.conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)

    def call(self, method: str, path: str, body=None, headers: dict | None = None, raw: bytes | None = None):
        h = dict(headers or {})
        if self.token:
            h.setdefault("Authorization", f"Bearer {self.token}")
        data = raw
        if body is not None:
            data = json.dumps(body).encode()
            h["Content-Type"] = "application/json"
        for attempt in (0, 1):
            try:
                self.conn.request(method, "/api/v1" + path, body=data, headers=h)
                res = self.conn.getresponse()
                payload = res.read()
                break
            except (ConnectionError, http.client.HTTPException, OSError):
                self.conn.close()
                self.conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
                if attempt:
                    raise
        ctype = res.getheader("Content-Type", "")
        out = json.loads(payload) if payload and "json" in ctype else payload
        return res.status, out

    def ok(self, method: str, path: str, body=None):
        status, out = self.call(method, path, body)
        if status >= 300:
            raise RuntimeError(f"{method} {path} -> {status}: {out}")
        return out


@dataclass
class Server:
    """`kinetrack serve` in a child process; `admin` is an Api signed in as the admin."""

    data_dir: Path
    proc: subprocess.Popen
    port: int
    admin: Api
    log_path: Path

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def login(self, username: str, password: str = PASSWORD) -> Api:
        api = Api(self.port)
        api.token = api.ok("POST", "/auth/login", {"username": username, "password": password})["token"]
        return api

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


def start_server(data_dir: Path | None = None, extra_args: tuple[str, ...] = ()) -> Server:
    """Initialise a data directory with an admin and start `kinetrack serve` on a free port."""
    data_dir = Path(data_dir or tempfile.mkdtemp(prefix="kinetrack-webapp-"))
    data_dir.mkdir(parents=True, exist_ok=True)
    pw = data_dir / "admin-password"
    pw.write_text(PASSWORD)
    exe = [sys.executable, "-m", "kinetrack"]
    subprocess.run(
        [*exe, "admin", "init", "--data", str(data_dir / "d"), "--username", "admin", "--password-file", str(pw)],
        check=True,
        capture_output=True,
    )
    port_file = data_dir / "port"
    log_path = data_dir / "serve.log"
    with open(log_path, "wb") as logf:
        proc = subprocess.Popen(
            [*exe, "serve", "--data", str(data_dir / "d"), "--port", "0", "--port-file", str(port_file), *extra_args],
            stdout=logf,
            stderr=subprocess.STDOUT,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
    deadline = time.monotonic() + 60
    while not (port_file.exists() and port_file.read_text().strip()):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            raise RuntimeError(f"kinetrack serve did not start: {log_path.read_text()[-2000:]}")
        time.sleep(0.1)
    port = int(port_file.read_text().strip())
    admin = Api(port)
    admin.token = admin.ok("POST", "/auth/login", {"username": "admin", "password": PASSWORD})["token"]
    return Server(data_dir, proc, port, admin, log_path)


def add_user(server: Server, username: str, role: str = "clinician", display_name: str = "") -> None:
    server.admin.ok(
        "POST", "/users", {"username": username, "password": PASSWORD, "role": role, "display_name": display_name}
    )


def add_patient(server: Server, pid: str, name: str, tz: str, clinicians: tuple[str, ...] = (), profile=None) -> dict:
    body = {"id": pid, "name": name, "tz": tz}
    if profile:
        body["profile"] = profile
    p = server.admin.ok("POST", "/patients", body)
    for u in clinicians:
        server.admin.ok("PUT", f"/patients/{pid}/clinicians/{u}")
    return p


def add_device(server: Server, pid: str, did: str) -> str:
    return server.admin.ok("POST", f"/patients/{pid}/devices", {"id": did})["token"]


@dataclass
class SimGateway:
    """One patient's gateway streaming one simulated recording in real time.

    `chunk_s` is the upload period; `t0_wall` the wall-clock instant the first packet left;
    `wall_of(t)` maps device time to wall clock (its value at 0 is sent as the stream's
    start_utc). `truth_at(t)` is the simulator's orientation at device time t (the decoder's
    time axis: unwrapped ticks / tick rate)."""

    port: int
    device_id: str
    token: str
    scenario: str
    seed: int = 0
    device: str = "thesis-nelson2005"
    chunk_s: float = 0.2
    stream: str = "s1"
    scenario_options: dict = field(default_factory=dict)
    loop: bool = False  # start a new stream (s1, s2, …) each time the recording ends, until stopped
    prebuilt: object = None  # a DeviceStream to send instead of simulating one (shared by many gateways)
    t0_wall: float = 0.0
    sent_bytes: int = 0
    chunks: int = 0
    errors: list = field(default_factory=list)
    # Per upload, wall clock (unix s): the newest sample's instant, the request sent, its answer.
    sends: deque = field(default_factory=lambda: deque(maxlen=20000))

    def __post_init__(self) -> None:
        from ..sim import simulate

        sim = self.prebuilt or simulate(
            self.scenario, device=self.device, seed=self.seed, scenario_options=self.scenario_options or None
        )
        self.sim = sim
        from ..source.emulator import Emission

        em = Emission(
            np.asarray(sim.ticks),
            np.asarray(sim.data),
            np.asarray(sim.send_time_s, np.float64),
            wire_format=sim.wire_format,
            seq=None if sim.seq is None else np.asarray(sim.seq),
            sensor_id=sim.sensor_id,
        )
        self.wire = em.encode()
        self.frame_bytes = em.frame_bytes
        self.send_rel_s = np.asarray(sim.send_time_s, np.float64) - float(sim.send_time_s[0])
        # The decoder's time axis: unwrapped ticks / tick rate, as the simulator's `time_s`.
        self.dev_time_s = np.asarray(sim.time_s, np.float64)
        self.duration_s = float(self.send_rel_s[-1])
        self._stop = threading.Event()
        self.thread: threading.Thread | None = None

    def truth_at(self, t: float) -> np.ndarray:
        """The simulator's true quaternion [w,x,y,z] (sensor → earth) at device time t."""
        k = int(np.clip(np.searchsorted(self.dev_time_s, t), 0, len(self.dev_time_s) - 1))
        if k > 0 and abs(self.dev_time_s[k - 1] - t) < abs(self.dev_time_s[k] - t):
            k -= 1
        return np.asarray(self.sim.truth["quat"][k], np.float64)

    def event_times(self, kind: str) -> list[float]:
        """Device times of the scenario's events of one type (e.g. 'fall')."""
        return [float(e["time_s"]) for e in self.sim.events if e.get("type") == kind]

    def wall_of(self, t: float) -> float:
        """The wall-clock instant of device time t in this run (packet 0 left at t0_wall)."""
        return self.t0_wall - float(self.sim.send_time_s[0]) + t

    def start(self) -> SimGateway:
        self.thread = threading.Thread(target=self._run, name=f"gateway-{self.device_id}", daemon=True)
        self.thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self.thread is not None:
            self.thread.join(10)

    def done(self) -> bool:
        return self.thread is not None and not self.thread.is_alive()

    def _run(self) -> None:
        api = Api(self.port, self.token)
        k = 1
        while not self._stop.is_set():
            self._send_stream(api)
            if not self.loop or self.errors:
                return
            k += 1
            self.stream = f"s{k}"

    def _send_stream(self, api: Api) -> None:
        from ..serve.auth import sign_chunk

        base = f"/devices/{self.device_id}/streams/{self.stream}"
        self.t0_wall = time.time()
        # start_utc is the wall-clock instant of device time 0, so the server's t_utc of a sample
        # is when the simulated device took it (packet 0, at device time send_time_s[0], leaves now).
        t_start = self.wall_of(0.0)
        start = time.strftime("%Y-%m-%dT%H:%M:%S", time.gmtime(t_start)) + f".{int(t_start % 1 * 1000):03d}Z"
        status, out = api.call("PUT", base, {"start_utc": start})
        if status != 200:
            self.errors.append(f"register {status} {out}")
            return
        sent_frames, seq, offset = 0, 0, 0
        n = len(self.send_rel_s)
        while sent_frames < n and not self._stop.is_set():
            now_rel = time.time() - self.t0_wall
            upto = int(np.searchsorted(self.send_rel_s, now_rel, side="right"))
            if upto > sent_frames:
                body = self.wire[sent_frames * self.frame_bytes : upto * self.frame_bytes]
                sha = hashlib.sha256(body).hexdigest()
                sent_at = f"{time.time():.3f}"
                headers = {
                    "Content-Type": "application/octet-stream",
                    "X-Kinetrack-Offset": str(offset),
                    "X-Kinetrack-SHA256": sha,
                    "X-Kinetrack-Sent-At": sent_at,
                    "X-Kinetrack-Signature": sign_chunk(
                        self.token, self.device_id, self.stream, seq, offset, sha, sent_at
                    ),
                }
                posted = time.time()
                status, out = api.call("POST", f"{base}/chunks/{seq}", headers=headers, raw=body)
                self.sends.append((self.wall_of(float(self.dev_time_s[upto - 1])), posted, time.time()))
                if status != 200:
                    self.errors.append(f"chunk {seq}: {status} {out}")
                    return
                seq += 1
                offset += len(body)
                sent_frames = upto
                self.sent_bytes = offset
                self.chunks = seq
            self._stop.wait(max(0.0, self.chunk_s - ((time.time() - self.t0_wall) % self.chunk_s)))


def quat_rotate_inv(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """q* ⊗ v ⊗ q: an earth vector in the sensor frame, for q [w,x,y,z] sensor → earth."""
    w, x, y, z = np.asarray(q, np.float64) / np.linalg.norm(q)
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    return r.T @ np.asarray(v, np.float64)


def tilt_error_deg(q_a, q_b) -> float:
    """Angle between the "down" directions two orientations give in the sensor frame (heading,
    unobservable without a magnetometer, does not count)."""
    down = np.array([0.0, 0.0, -1.0])
    a, b = quat_rotate_inv(q_a, down), quat_rotate_inv(q_b, down)
    return float(np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0))))


POSTURE_CODE = {"lying": 0, "lying_side": 0, "sitting": 1, "standing": 2, "walking": 3}
ENMO_MG = {"lying": 1.5, "lying_side": 1.5, "sitting": 4.0, "standing": 9.0, "walking": 140.0, "nonwear": 0.0}


def seed_history(
    server: Server,
    pid: str,
    tz: str,
    n_days: int = 42,
    decline_start_day: int | None = 28,
    seed: int = 0,
) -> list[dict]:
    """Store weeks of daily summaries and today's epochs and walking bouts for one patient,
    straight into the server's database, from the simulator's day plans (`sim.patient.plan_days`:
    their daily truth; from `decline_start_day` walking speed and cadence decline by 1 %/day).
    Weeks cannot be streamed in a test; what the pages draw from them is what is checked.
    Day k is the local date n_days-1-k days before today; the last plan is today, up to now."""
    from datetime import datetime, timedelta
    from zoneinfo import ZoneInfo

    from ..serve.storage import open_storage
    from ..sim.patient import plan_days

    storage = open_storage(f"sqlite:///{server.data_dir / 'd' / 'kinetrack.db'}")
    plans = plan_days(n_days + 1, seed=seed, decline_start_day=decline_start_day)
    zone = ZoneInfo(tz)
    today = datetime.now(zone).date()
    now = time.time()
    days, truths = [], []
    for k, plan in enumerate(plans[:n_days]):
        t = plan.truth()
        walks = [s for s in plan.segments if s.kind == "walking"]
        kinds = [s.kind for s in plan.segments]
        row = {
            "day": k,
            "valid_day": True,
            "wear_h": 24.0 - t["nonwear_h"],
            "steps": t["steps"],
            "lying_h": t["lying_h"],
            "sitting_h": t["sitting_h"],
            "standing_h": t["standing_h"],
            "upright_moving_h": t["walking_min"] / 60.0,
            "walking_min": t["walking_min"],
            "wb_count": len(walks),
            "cadence_all_avg": t["cadence_spm"],
            "ws_all_avg": t["gait_speed_m_s"],
            "sit_to_stand": sum(1 for a, b in zip(kinds, kinds[1:]) if a == "sitting" and b in ("standing", "walking")),
            "night_enmo_mg": 1.5 + 0.1 * ((k * 7919) % 5),
        }
        day = (today - timedelta(days=n_days - 1 - k)).isoformat()
        days.append({"patient_id": pid, "day": day, "data": json.dumps(row), "updated_at": now})
        truths.append({**t, "day": day})
    # Today (the next plan) from local midnight until an hour ago: posture runs, 5-s ENMO epochs, bouts.
    midnight = datetime.combine(today, datetime.min.time(), zone).timestamp()
    until = now - 3600.0
    epochs, events = [], []
    rng = np.random.default_rng(seed)
    for s in plans[n_days].segments:
        t0 = midnight + s.start_s
        if t0 >= until:
            break
        dur = min(s.duration_s, until - t0)
        nonwear = s.kind == "nonwear"
        code = POSTURE_CODE.get(s.kind, 4)
        epochs.append(
            _epoch(pid, "posture_epoch", t0, midnight, dur, {"posture": code, "nonwear": nonwear, "epoch_s": dur})
        )
        for e0 in np.arange(t0, t0 + dur, 5.0):
            v = max(0.0, ENMO_MG[s.kind] * (1 + 0.3 * rng.standard_normal()))
            epochs.append(
                _epoch(pid, "enmo_epoch", float(e0), midnight, 5.0, {"enmo_mg": v, "nonwear": nonwear, "epoch_s": 5.0})
            )
        if s.kind == "walking":
            data = {"start_s": t0 - midnight, "end_s": t0 - midnight + dur, "n_steps": int(dur * s.cadence_spm / 60)}
            events.append(
                {
                    "patient_id": pid,
                    "device_id": "seed",
                    "kind": "bout",
                    "time_utc": t0 + dur,
                    "time_s": t0 + dur - midnight,
                    "data": json.dumps(data),
                }
            )
    storage.store_outputs(epochs=epochs, events=events, days=days, completeness=[], alerts=[], checkpoint=None)
    storage.engine.dispose()
    return truths


def _epoch(pid: str, kind: str, t_utc: float, midnight: float, epoch_s: float, data: dict) -> dict:
    return {
        "patient_id": pid,
        "kind": kind,
        "time_utc": t_utc,
        "device_id": "seed",
        "time_s": t_utc - midnight,
        "epoch_s": epoch_s,
        "data": json.dumps(data),
    }
