"""`kinetrack bench serve`: the one-node service under simulated gateways on 127.0.0.1.

A real `kinetrack serve` subprocess (SQLite in a temp dir) and, in this process, one asyncio
client per simulated device sending signed 1-s chunks of a 100-Hz IMU stream (imu28 frames of
the simulator's walking, re-timed to 100 Hz) at real time. Steps of increasing device counts;
each step reports the server's latency from a chunk's arrival to its analysis being done with
its alerts stored and handed to the WebSocket push (p50/p99, measured in the server), the
gateways' acknowledgement latency, the server's CPU and memory per device, and whether the step
is sustained (p99 ≤ the goal and the analysis backlog bounded). Then a fall on one device among
the live ones, timed from the simulated impact to the clinician's WebSocket, and a 24-h backlog
of one device uploaded at full speed while others stream (× real time, others' p99).

The load generator shares the machine's cores with the server: its CPU is reported too.
Figures are JSON records (`metric`, `value`, `unit`, plus context) on stdout."""

from __future__ import annotations

import argparse
import asyncio
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RATE_HZ = 100.0
FRAME = 28
GOAL_P99_MS = 100.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--devices", default="50,100,200,400,700,1000", help="device counts of the steps (comma-separated)")
    p.add_argument("--step-s", type=float, default=20.0, help="measured seconds per step (after the warm-up)")
    p.add_argument("--chunk-s", type=float, default=1.0, help="gateway chunk period")
    p.add_argument(
        "--warmup-s",
        type=float,
        default=30.0,
        help="unmeasured seconds before each step (a new stream's start-up costs more)",
    )
    p.add_argument("--workers", type=int, default=2, help="server analysis threads")
    p.add_argument("--backlog-hours", type=float, default=24.0, help="backlog length of the catch-up phase (0: skip)")
    p.add_argument(
        "--background",
        type=int,
        default=None,
        help="live devices during the fall and backlog phases (default: the largest sustained step, at most 200)",
    )
    p.add_argument(
        "--stop-after-unsustained",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="stop at the first step not sustained (default; --no-stop-after-unsustained runs every step)",
    )
    p.add_argument(
        "--transport",
        choices=("http", "ws"),
        default="http",
        help="gateways upload by HTTP request per chunk, or over one WebSocket per gateway (/api/v1/ingest/ws)",
    )
    p.add_argument(
        "--devices-per-gateway",
        type=int,
        default=1,
        help="with --transport ws: devices sharing one gateway connection (one frame per period carries all)",
    )
    p.add_argument(
        "--fall",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="the fall phase (impact → clinician's socket) after the steps",
    )
    p.add_argument(
        "--server-python",
        default=None,
        metavar="PATH",
        help="run the server with this interpreter (e.g. another tree's .venv/bin/python: before/after "
        "figures with the same load generator)",
    )
    p.add_argument("--json", type=Path, default=None, help="also write the records here")
    p.add_argument(
        "--parts",
        action="store_true",
        help="only the server's parts in this process, CPU ms per chunk (ingest, analysis pool, one session)",
    )


def _emit(records: list, metric: str, value, unit: str, **ctx) -> None:
    rec = {"metric": metric, "value": value, "unit": unit, **ctx}
    records.append(rec)
    print(json.dumps(rec), flush=True)


def imu_stream(seconds: float, scenario: str = "walking", prefix_rest_s: float = 0.0):
    """(bytes, frame device times) of a continuous 100-Hz imu28 stream: the scenario re-timed
    to 100 Hz and tiled to `seconds` (ticks and frame counters continuous), optionally after
    `prefix_rest_s` of rest (so the session's start-up is over before the scenario)."""
    from .. import _core
    from ..io.recording_wire import wire_format
    from ..source.emulator import simulate_emission

    parts = []
    if prefix_rest_s > 0:
        rest, _ = simulate_emission("rest", "modern-imu", 0, None)
        parts.append(rest.data[::2])
        n_rest = int(prefix_rest_s * RATE_HZ)
        reps = int(np.ceil(n_rest / len(parts[0])))
        parts = [np.concatenate([parts[0]] * reps)[:n_rest]]
    em, _ = simulate_emission(scenario, "modern-imu", 0, None)
    base = em.data[::2]
    if seconds <= 0:  # the scenario once, after the rest
        data = np.concatenate([*parts, base])
    else:
        n = int(seconds * RATE_HZ)
        reps = max(1, int(np.ceil(n / len(base))))
        data = np.concatenate([*parts, *([base] * reps)])[:n]
    m = len(data)
    ticks = (np.arange(m, dtype=np.int64) * int(1e6 / RATE_HZ) + 1000) % (1 << 32)
    words = wire_format("imu28").words_from_counts(data).astype(np.int64)
    raw = bytes(_core.encode_imu(ticks, np.full(m, em.sensor_id, dtype=np.int64), words, 0))
    return raw, np.arange(m) / RATE_HZ


def _proc_cpu_s(pid: int, tid: int | None = None) -> float:
    """CPU seconds of a process, or of one of its threads (`tid`; the main thread's is the pid)."""
    with open(f"/proc/{pid}/stat" if tid is None else f"/proc/{pid}/task/{tid}/stat") as f:
        parts = f.read().rsplit(")", 1)[1].split()
    return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")


def _proc_rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return 0.0


class Device:
    def __init__(self, did: str, pid: str, token: str) -> None:
        self.did, self.pid, self.token = did, pid, token
        self.key = hashlib.sha256(token.encode()).digest()
        self.seq = 0
        self.offset = 0
        self.stream = "bench"
        self.conn: RawHttp | None = None

    def headers(self, seq: int, offset: int, data: bytes) -> dict:
        import hmac

        sha = hashlib.sha256(data).hexdigest()
        sent = f"{time.time():.3f}"
        msg = f"{self.did}\n{self.stream}\n{seq}\n{offset}\n{sha}\n{sent}".encode()
        return {
            "Authorization": f"Bearer {self.token}",
            "Content-Type": "application/octet-stream",
            "X-Kinetrack-Offset": str(offset),
            "X-Kinetrack-SHA256": sha,
            "X-Kinetrack-Sent-At": sent,
            "X-Kinetrack-Signature": hmac.new(self.key, msg, hashlib.sha256).hexdigest(),
        }


async def _register(client, d: Device, start_utc: str) -> None:
    r = await client.put(
        f"/api/v1/devices/{d.did}/streams/{d.stream}",
        json={"start_utc": start_utc, "profile": "modern-imu", "placement": "lower_back"},
        headers={"Authorization": f"Bearer {d.token}"},
    )
    r.raise_for_status()


class RawHttp:
    """One keep-alive HTTP/1.1 connection per simulated gateway, written by hand: httpx's pool
    scans all its connections per request, which made the load generator — not the server —
    the bottleneck at a few hundred devices."""

    def __init__(self, host: str, port: int) -> None:
        self.host, self.port = host, port
        self.reader = self.writer = None

    async def post(self, path: str, body: bytes, headers: dict) -> int:
        for attempt in range(2):
            try:
                if self.writer is None:
                    self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
                head = f"POST {path} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\nContent-Length: {len(body)}\r\n"
                head += "".join(f"{k}: {v}\r\n" for k, v in headers.items()) + "\r\n"
                self.writer.write(head.encode() + body)
                await self.writer.drain()
                status_line = await self.reader.readline()
                status = int(status_line.split()[1])
                length = 0
                while True:
                    line = await self.reader.readline()
                    if line in (b"\r\n", b""):
                        break
                    if line.lower().startswith(b"content-length:"):
                        length = int(line.split(b":")[1])
                await self.reader.readexactly(length)
                return status
            except (OSError, ValueError, IndexError, asyncio.IncompleteReadError):
                if self.writer is not None:
                    self.writer.close()
                self.reader = self.writer = None
                if attempt:
                    raise
        return 0


async def _live(client, d: Device, raw: bytes, chunk_s: float, t0: float, until: float, acks: list, lag: list) -> None:
    """Send 1 chunk per period at real time (a phase offset per device spreads the load)."""
    from .serve_ws import Pacer

    per = int(chunk_s * RATE_HZ) * FRAME
    pace = Pacer(d.did, chunk_s, t0, until, lag)
    while await pace.next():
        start = (d.seq % max(1, len(raw) // per)) * per
        data = raw[start : start + per]
        a = time.monotonic()
        try:
            status = await d.conn.post(
                f"/api/v1/devices/{d.did}/streams/{d.stream}/chunks/{d.seq}", data, d.headers(d.seq, d.offset, data)
            )
            if status == 200:
                acks.append(time.monotonic() - a)
                d.seq += 1
                d.offset += len(data)
        except Exception:  # noqa: BLE001 - an overloaded server: counted as a missing ack
            pass


def _live_tasks(url, client, devs, raw, args, t0, until, acks, lag) -> list:
    """The live senders of `devs` over the chosen transport (as tasks)."""
    if args.transport == "http":
        return [asyncio.create_task(_live(client, d, raw, args.chunk_s, t0, until, acks, lag)) for d in devs]
    from .serve_ws import Slices, gateway_live

    if getattr(args, "_slices", None) is None:
        args._slices = Slices(raw, args.chunk_s)
    k = max(1, args.devices_per_gateway)
    return [
        asyncio.create_task(gateway_live(url, devs[i : i + k], args._slices, args.chunk_s, t0, until, acks, lag))
        for i in range(0, len(devs), k)
    ]


async def _post(client, path: str, data: bytes, d: Device, seq: int, offset: int, tries: int = 100) -> None:
    """Send until acknowledged (an overloaded server may drop a connection; re-sending is idempotent)."""
    import httpx

    for _ in range(tries):
        try:
            if await d.conn.post(path, data, d.headers(seq, offset, data)) == 200:
                return
        except (httpx.HTTPError, OSError, ValueError, asyncio.IncompleteReadError):
            pass
        await asyncio.sleep(0.5)
    raise RuntimeError(f"chunk {seq} of {d.did} was not acknowledged after {tries} tries")


def run(args: argparse.Namespace) -> int:
    if args.parts:
        from .serve_parts import run_parts

        records: list = []
        run_parts(_emit, records)
        if args.json:
            args.json.write_text(json.dumps(records, indent=1))
        return 0
    return asyncio.run(_main(args))


async def _main(args) -> int:
    import httpx

    from ..serve.auth import hash_password, new_token
    from ..serve.config import ServeConfig
    from ..serve.storage import open_storage

    steps = [int(x) for x in str(args.devices).split(",") if x.strip()]
    n_max = max(steps) + 2
    records: list = []
    tmp = Path(tempfile.mkdtemp(prefix="kt-bench-serve-"))
    data_dir = tmp / "data"
    data_dir.mkdir()
    st = open_storage(ServeConfig(data_dir).db_url)
    st.create_user("admin", hash_password("bench-admin-pw"), "admin", "bench")
    devices = []
    for i in range(n_max):
        pid, did = f"p{i:05d}", f"d{i:05d}"
        st.create_patient(pid, f"Bench {i}", "UTC", "lower_back", "modern-imu")
        token, h = new_token("ktd")
        st.create_device(did, pid, "", h)
        devices.append(Device(did, pid, token))
    st.engine.dispose()
    print(f"bench serve: generating streams ({args.step_s:g} s steps, {n_max} devices)", file=sys.stderr)
    raw, _ = imu_stream(1200.0)  # 20 min: the live devices never wrap around within a run
    port_file = tmp / "port"
    log = open(tmp / "server.log", "wb")
    server = subprocess.Popen(
        [
            args.server_python or sys.executable,
            "-m",
            "kinetrack",
            "serve",
            "--data",
            str(data_dir),
            "--port",
            "0",
            "--port-file",
            str(port_file),
            "--workers",
            str(args.workers),
        ],
        stdout=log,
        stderr=log,
    )
    try:
        while not port_file.exists():
            if server.poll() is not None:
                raise RuntimeError((tmp / "server.log").read_text()[-2000:])
            await asyncio.sleep(0.05)
        port = int(port_file.read_text())
        url = f"http://127.0.0.1:{port}"
        for d in devices:
            d.conn = RawHttp("127.0.0.1", port)
        limits = httpx.Limits(max_connections=512, max_keepalive_connections=512)
        async with httpx.AsyncClient(base_url=url, timeout=30.0, limits=limits) as client:
            adm = (
                await client.post("/api/v1/auth/login", json={"username": "admin", "password": "bench-admin-pw"})
            ).json()["token"]
            ah = {"Authorization": f"Bearer {adm}"}
            start_utc = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
            registered = 0
            sustained = 0
            rss0 = _proc_rss_mb(server.pid)
            for n in steps:
                for i in range(registered, n, 32):  # a few at a time: a burst of hundreds drops connections
                    await asyncio.gather(*[_register(client, d, start_utc) for d in devices[i : min(n, i + 32)]])
                registered = max(registered, n)
                acks: list = []
                lag: list = []
                t0 = time.monotonic()
                warm_until = t0 + args.warmup_s
                until = warm_until + args.step_s
                tasks = _live_tasks(url, client, devices[:n], raw, args, t0, until, acks, lag)
                await asyncio.sleep(max(0.0, warm_until - time.monotonic()))
                await client.get("/api/v1/metrics", params={"reset": "true"}, headers=ah)
                acks.clear()
                lag.clear()
                cpu0, my0, w0 = _proc_cpu_s(server.pid), time.process_time(), time.monotonic()
                loop0 = _proc_cpu_s(server.pid, server.pid)
                await asyncio.gather(*tasks)
                wall = time.monotonic() - w0
                await asyncio.sleep(1.0)  # let the last chunks' analysis finish
                m = (await client.get("/api/v1/metrics", headers=ah)).json()
                cpu = (_proc_cpu_s(server.pid) - cpu0) / wall
                loop_cpu_s = _proc_cpu_s(server.pid, server.pid) - loop0
                gen_cpu = (time.process_time() - my0) / wall
                rss = _proc_rss_mb(server.pid)
                p99 = m["latency_p99_ms"]
                ack = np.asarray(acks) * 1e3
                expected = n * args.step_s / args.chunk_s
                ok = (
                    p99 is not None
                    and p99 <= GOAL_P99_MS
                    and m["analysis_backlog"] < max(10, n // 10)
                    and m["latency_samples"] >= 0.95 * expected
                )
                ctx = {
                    "devices": n,
                    "rate_hz": RATE_HZ,
                    "chunk_s": args.chunk_s,
                    "workers": args.workers,
                    "transport": args.transport,
                    "devices_per_gateway": args.devices_per_gateway if args.transport == "ws" else 1,
                }
                _emit(records, "latency_p50_ms", m["latency_p50_ms"], "ms", **ctx)
                _emit(records, "latency_p99_ms", p99, "ms", **ctx)
                _emit(records, "ack_latency_p99_ms", float(np.percentile(ack, 99)) if ack.size else None, "ms", **ctx)
                _emit(
                    records,
                    "chunks_analysed_per_s",
                    m["latency_samples"] / args.step_s,
                    "1/s",
                    expected=n / args.chunk_s,
                    **ctx,
                )
                _emit(records, "server_cpu_cores", cpu, "cores", **ctx)
                _emit(records, "server_cpu_per_device", cpu / n * 1e3, "millicores", **ctx)
                analysed = max(1, m["latency_samples"])
                _emit(
                    records,
                    "server_cpu_ms_per_chunk",
                    cpu * wall / analysed * 1e3,
                    "ms",
                    note="CPU time, load-independent",
                    **ctx,
                )
                _emit(
                    records,
                    "server_loop_cpu_ms_per_chunk",
                    loop_cpu_s / analysed * 1e3,
                    "ms",
                    note="the event-loop thread alone: HTTP or WebSocket, routing, checks, acks, pushes",
                    **ctx,
                )
                _emit(records, "load_average_1min", os.getloadavg()[0], "", cores=os.cpu_count(), **ctx)
                _emit(records, "server_rss_per_device", (rss - rss0) / n * 1024, "KiB", rss_mb=rss, **ctx)
                _emit(
                    records,
                    "generator_cpu_cores",
                    gen_cpu,
                    "cores",
                    send_lag_p99_s=float(np.percentile(lag, 99)) if lag else None,
                    **ctx,
                )
                _emit(records, "sustained", bool(ok), "bool", **ctx)
                if ok:
                    sustained = n
                elif args.stop_after_unsustained:
                    break
            _emit(
                records,
                "devices",
                sustained,
                "devices",
                goal_p99_ms=GOAL_P99_MS,
                rate_hz=RATE_HZ,
                note="largest sustained step",
            )
            bg = args.background if args.background is not None else min(200, sustained or min(steps))
            if args.fall:
                await _fall_phase(client, url, adm, ah, devices, bg, raw, args, records, start_utc)
            if args.backlog_hours > 0:
                await _backlog_phase(client, url, ah, devices, bg, raw, args, records, start_utc)
    finally:
        server.terminate()
        try:
            server.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
        log.close()
    if args.json:
        args.json.write_text(json.dumps(records, indent=1))
    return 0


async def _fall_phase(client, url, adm, ah, devices, bg, raw, args, records, start_utc) -> None:
    """One device falls (after 60 s of rest) among `bg` live ones: impact → clinician's socket."""
    import websockets

    fall_dev = devices[-1]
    fall_dev.stream = "fall"
    fraw, _ = imu_stream(0, "fall", prefix_rest_s=60.0)
    impact_s, decided_s = None, None
    from ..analyse.falls import FallStream
    from ..session import Session, SessionSettings

    # The detector's own decision on these bytes (independent of the server): impact and decision times.
    s = Session(profile="modern-imu", settings=SessionSettings(placement="lower_back", analyse=False))
    o = s.feed_bytes(fraw)
    ev = FallStream().update(o.samples.time_s, o.samples.acc_m_s2, o.samples.gyr_rad_s)
    if ev:
        impact_s, decided_s = float(ev[0]["time_s"]), float(ev[0]["decided_s"])
    await _register(client, fall_dev, start_utc)
    ws = await websockets.connect(url.replace("http", "ws") + f"/api/v1/ws?token={adm}")
    await ws.recv()
    await ws.send(json.dumps({"type": "subscribe", "topics": ["alerts"]}))
    await ws.recv()
    duration = len(fraw) / FRAME / RATE_HZ
    t0 = time.monotonic()
    until = t0 + duration + 2 * args.chunk_s
    bg_tasks = _live_tasks(url, client, devices[:bg], raw, args, t0, until, [], [])
    per = int(args.chunk_s * RATE_HZ) * FRAME

    async def fall_sender():
        k = 0
        while k * per < len(fraw):
            due = t0 + (k + 1) * args.chunk_s
            await asyncio.sleep(max(0.0, due - time.monotonic()))
            data = fraw[k * per : (k + 1) * per]
            await _post(client, f"/api/v1/devices/{fall_dev.did}/streams/fall/chunks/{k}", data, fall_dev, k, k * per)
            k += 1

    sender = asyncio.create_task(fall_sender())
    got = None
    while time.monotonic() < until + 10:
        try:
            m = json.loads(await asyncio.wait_for(ws.recv(), 1.0))
        except asyncio.TimeoutError:
            continue
        if m.get("type") == "alert" and m["alert"]["rule"] == "fall" and m["alert"]["patient_id"] == fall_dev.pid:
            got = time.monotonic()
            break
    await sender
    await asyncio.gather(*bg_tasks)
    await ws.close()
    ctx = {"devices_live": bg, "chunk_s": args.chunk_s}
    if got is None or impact_s is None:
        _emit(records, "fall_to_socket_s", None, "s", note="no fall alert on the socket", **ctx)
        return
    # device time t reaches the server at t0 + (chunk containing t ends); impact at wall t0 + impact_s
    latency = got - (t0 + impact_s)
    _emit(records, "fall_to_socket_s", latency, "s", **ctx)
    _emit(
        records, "fall_decision_delay_s", decided_s - impact_s, "s", note="the detector's own post-impact window", **ctx
    )
    _emit(
        records,
        "fall_to_socket_goal_s",
        decided_s - impact_s + args.chunk_s + 0.5,
        "s",
        note="decision + chunk period + 0.5 s",
        **ctx,
    )


async def _backlog_phase(client, url, ah, devices, bg, raw, args, records, start_utc) -> None:
    """One device uploads `backlog_hours` at full speed while `bg` others stream live."""
    d = devices[-2]
    d.stream = "backlog"
    print(f"bench serve: generating a {args.backlog_hours:g}-h backlog", file=sys.stderr)
    braw, _ = imu_stream(args.backlog_hours * 3600.0)
    await _register(client, d, start_utc)
    from ..source.uploader import DEFAULT_MAX_CHUNK_BYTES

    chunk = DEFAULT_MAX_CHUNK_BYTES // FRAME * FRAME  # as the gateway's uploader cuts a backlog
    await client.get("/api/v1/metrics", params={"reset": "true"}, headers=ah)
    t0 = time.monotonic()
    stop_live = [False]
    acks: list = []

    async def live_until_done():
        while not stop_live[0]:
            now = time.monotonic()
            await asyncio.gather(*_live_tasks(url, client, devices[:bg], raw, args, now, now + 10.0, acks, []))

    bg_tasks = [asyncio.create_task(live_until_done())]
    seq = 0
    for off in range(0, len(braw), chunk):
        data = braw[off : off + chunk]
        await _post(client, f"/api/v1/devices/{d.did}/streams/backlog/chunks/{seq}", data, d, seq, off)
        seq += 1
    uploaded = time.monotonic() - t0
    last = seq - 1
    while True:
        s = (await client.get(f"/api/v1/patients/{d.pid}/status", headers=ah)).json()
        if (s.get("analysed_seq") or -1) >= last:
            break
        await asyncio.sleep(0.5)
    done = time.monotonic() - t0
    m = (await client.get("/api/v1/metrics", params={"exclude_patient": d.pid}, headers=ah)).json()
    stop_live[0] = True
    await asyncio.gather(*bg_tasks)
    hours = args.backlog_hours
    ctx = {"backlog_h": hours, "devices_live": bg, "bytes": len(braw)}
    _emit(records, "backlog_upload_x_realtime", hours * 3600 / uploaded, "x", upload_s=uploaded, **ctx)
    _emit(records, "backlog_analysed_x_realtime", hours * 3600 / done, "x", done_s=done, **ctx)
    _emit(records, "others_latency_p99_during_backlog_ms", m["latency_p99_ms"], "ms", **ctx)
