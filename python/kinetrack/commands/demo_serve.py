"""`kinetrack demo-serve -o DIR`: the monitoring service end to end on this machine. Starts
`kinetrack serve` on 127.0.0.1 (SQLite + raw files in DIR/data), three simulated patients on
emulated devices through gateways — two in-process gateways (the uploader tailing a recording
that a simulated device fills in real time) and one as a user would run it: `kinetrack emulate`
on a pseudo-terminal recorded by `kinetrack record --upload URL --device-token T` — and a
clinician's WebSocket subscribed to alerts. The third patient falls; the demo prints when the
alert reached the socket, acknowledges it, prints the patients' states and ends by itself."""

from __future__ import annotations

import argparse
import asyncio
import json
import secrets
import subprocess
import sys
import threading
import time
from pathlib import Path

FALL_TIMEOUT_S = 150.0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo-serve", help="server + simulated patients through gateways; one falls", description=__doc__
    )
    p.add_argument("-o", "--out", required=True, type=Path, metavar="DIR", help="output directory (new or empty)")
    p.add_argument("--speed", type=float, default=1.0, help="emulator speed-up of the falling patient (default 1×)")
    p.set_defaults(func=run)


def _kt(*args: str) -> list[str]:
    return [sys.executable, "-m", "kinetrack", *args]


class SimGateway(threading.Thread):
    """An in-process gateway: a simulated device's bytes written to raw.bin at their send
    times (as the recorder would), uploaded by the real `Uploader`."""

    def __init__(self, rec: Path, scenario: str, seed: int, url: str, token: str, spool: Path, stop: threading.Event):
        super().__init__(daemon=True, name=f"gateway-{rec.name}")
        from ..source.emulator import simulate_emission
        from ..source.uploader import Uploader

        em, _ = simulate_emission(scenario, "thesis-nelson2005", seed, None)
        self.raw, self.send_s = em.encode(), em.send_s - em.send_s[0]
        self.frame = em.frame_bytes
        rec.mkdir(parents=True)
        start = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        meta = {"start_time_utc": start, "device": "thesis-nelson2005", "placement": "lower_back"}
        (rec / "meta.json").write_text(json.dumps(meta))
        self.rec, self.stop = rec, stop
        self.up = Uploader(url, token, spool, chunk_s=1.0)
        self.up.add_recording(rec, live=True)

    def run(self) -> None:
        self.up.start()
        t0 = time.monotonic()
        written = 0
        with open(self.rec / "raw.bin", "ab") as f:
            while written < len(self.raw) and not self.stop.is_set():
                k = int((self.send_s <= time.monotonic() - t0).sum())
                end = min(len(self.raw), k * self.frame)
                if end > written:
                    f.write(self.raw[written:end])
                    f.flush()
                    written = end
                self.stop.wait(0.05)


def run(args: argparse.Namespace) -> int:
    from ..errors import KinetrackError
    from ..serve.auth import hash_password, new_token
    from ..serve.config import ServeConfig
    from ..serve.storage import open_storage

    out: Path = args.out
    if out.exists() and any(out.iterdir()):
        raise KinetrackError(f"{out} is not empty; choose a new -o DIR")
    data = out / "data"
    data.mkdir(parents=True)
    # Accounts, patients and devices, as `kinetrack admin` would create them.
    st = open_storage(ServeConfig(data).db_url)
    password = secrets.token_urlsafe(12)
    st.create_user("admin", hash_password(password), "admin", "Administrator")
    st.create_user("dr_demo", hash_password(password), "clinician", "Dr Demo")
    patients = [
        ("p-anna", "Anna (walks)", "walking"),
        ("p-ben", "Ben (sits, stands, lies)", "sit-stand-lie"),
        ("p-cleo", "Cleo (falls)", "fall"),
    ]
    tokens = {}
    for pid, name, _ in patients:
        st.create_patient(pid, name, "UTC", "lower_back", "thesis-nelson2005")
        st.assign(pid, "dr_demo")
        token, h = new_token("ktd")
        st.create_device(f"dev-{pid[2:]}", pid, "demo device", h)
        tokens[pid] = token
    st.engine.dispose()
    (out / "credentials.txt").write_text(f"admin / dr_demo password: {password}\n")

    port_file = out / "server.port"
    log = open(out / "server.log", "wb")
    server = subprocess.Popen(
        _kt("serve", "--data", str(data), "--port", "0", "--port-file", str(port_file)), stdout=log, stderr=log
    )
    procs: list[subprocess.Popen] = [server]
    stop = threading.Event()
    try:
        deadline = time.monotonic() + 60
        while not port_file.exists():
            if server.poll() is not None or time.monotonic() > deadline:
                raise KinetrackError(f"the server did not start; see {out / 'server.log'}")
            time.sleep(0.05)
        url = f"http://127.0.0.1:{int(port_file.read_text())}"
        print(
            f"kinetrack demo-serve: server {url} (data in {data}; web app {url}/app/, credentials in {out / 'credentials.txt'})"
        )
        gateways = [
            SimGateway(out / "gateways" / pid, scen, i, url, tokens[pid], out / "gateways" / ".spool", stop)
            for i, (pid, _, scen) in enumerate(patients[:2])
        ]
        for g in gateways:
            g.start()
        print(
            f"  {patients[0][0]}, {patients[1][0]}: in-process gateways streaming {patients[0][2]!r} and {patients[1][2]!r}"
        )
        result = asyncio.run(_watch(url, password, out, tokens, args.speed, procs))
        print_summary(url, password, result)
        return 0 if result.get("alert") else 1
    finally:
        stop.set()
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
        log.close()


async def _watch(url: str, password: str, out: Path, tokens: dict, speed: float, procs: list) -> dict:
    """Subscribe as the clinician, start the falling patient's real gateway, wait for the alert."""
    import httpx
    import websockets

    from .demo import _read_port

    async with httpx.AsyncClient(base_url=url) as c:
        token = (await c.post("/api/v1/auth/login", json={"username": "dr_demo", "password": password})).json()["token"]
    ws = await websockets.connect(url.replace("http", "ws") + f"/api/v1/ws?token={token}")
    await ws.recv()
    await ws.send(json.dumps({"type": "subscribe", "topics": ["alerts"]}))
    await ws.recv()
    emu_log = open(out / "emulator.log", "wb")
    emu = subprocess.Popen(
        _kt("emulate", "--scenario", "fall", "--speed", f"{speed:g}", "--wait-reader"),
        stdout=subprocess.PIPE,
        stderr=emu_log,
    )
    procs.append(emu)
    port = await asyncio.to_thread(_read_port, emu, 30.0, out / "emulator.log")
    rec_log = open(out / "record.log", "wb")
    rec = subprocess.Popen(
        _kt(
            "record",
            "--port",
            port,
            "-o",
            str(out / "gateways" / "p-cleo"),
            "--placement",
            "lower_back",
            "--upload",
            url,
            "--device-token",
            tokens["p-cleo"],
            "--spool",
            str(out / "gateways" / ".spool"),
        ),
        stdout=rec_log,
        stderr=rec_log,
    )
    procs.append(rec)
    started = time.time()
    print(
        f"  p-cleo: `kinetrack emulate --scenario fall` on {port} → `kinetrack record --upload {url}` (a real gateway)"
    )
    result: dict = {"started": started}
    deadline = time.monotonic() + FALL_TIMEOUT_S
    while time.monotonic() < deadline:
        try:
            m = json.loads(await asyncio.wait_for(ws.recv(), max(0.1, deadline - time.monotonic())))
        except asyncio.TimeoutError:
            break
        if m.get("type") == "alert" and m["event"] == "new":
            a = m["alert"]
            at = time.time()
            print(
                f"  ALERT on the clinician's socket after {at - started:.1f} s: {a['patient_id']} {a['rule']} "
                f"({a['severity']}) '{a['message']}' event time {a['event_time']}"
            )
            if a["rule"] == "fall":
                result["alert"], result["at"] = a, at
                break
    await ws.close()
    if "alert" in result:
        async with httpx.AsyncClient(base_url=url) as c:
            r = await c.post(
                f"/api/v1/alerts/{result['alert']['id']}/acknowledge",
                json={"note": "called Cleo: she is fine"},
                headers={"Authorization": f"Bearer {token}"},
            )
            result["acked"] = r.json()
    return result


def print_summary(url: str, password: str, result: dict) -> None:
    import httpx

    with httpx.Client(base_url=url) as c:
        token = c.post("/api/v1/auth/login", json={"username": "admin", "password": password}).json()["token"]
        h = {"Authorization": f"Bearer {token}"}
        for p in c.get("/api/v1/patients", headers=h).json()["items"]:
            s = c.get(f"/api/v1/patients/{p['id']}/status", headers=h).json()
            print(
                f"  {p['id']:7s} {p['state']:10s} analysed seq {s.get('analysed_seq')} of {s.get('ack_seq')}, "
                f"posture {s.get('posture')}, open alerts {p['open_alerts']}"
            )
        m = c.get("/api/v1/metrics", headers=h).json()
        print(
            f"  server: {m['chunks_stored']} chunks stored, {m['chunks_analysed']} analysed, {m['alerts_raised']} alerts, "
            f"chunk arrival → analysed + pushed p50 {m['latency_p50_ms'] or 0:.1f} ms, p99 {m['latency_p99_ms'] or 0:.1f} ms"
        )
    if "acked" in result:
        a = result["acked"]
        print(f"  acknowledged by {a['acknowledged_by']} at {a['acknowledged_at']} ('{a['history'][-1]['note']}')")
    else:
        print("  no fall alert arrived within the time limit")
