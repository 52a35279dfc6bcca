"""CPU seconds per role of the scale-out rig, from /proc, so `bench serve_scale` can say which
process runs out of CPU first: the load generator (this process's main thread, which paces and
submits the chunks), ingest (this process's other threads: raw log, chunk index commits,
JetStream publishes), nats-server, PostgreSQL (the postmaster and all its backends) and the
workers. The engines are found by the TCP port they listen on (127.0.0.1 in the benchmark);
a role whose process cannot be found is reported as None, not as zero."""

from __future__ import annotations

import os
import threading
from pathlib import Path
from urllib.parse import urlsplit

TICK_HZ = os.sysconf("SC_CLK_TCK")
ROLES = ("generator", "ingest", "nats", "postgres", "workers")


def _stat_cpu_s(path: Path) -> float | None:
    """utime + stime of a /proc/<pid>[/task/<tid>]/stat file, in seconds (None: gone)."""
    try:
        fields = path.read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / TICK_HZ


def listener_pid(port: int) -> int | None:
    """The pid of the process listening on TCP `port` (IPv4 or IPv6), from /proc/net/tcp* and
    the processes' socket fds; None when none is found (or not permitted)."""
    inodes = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            if f[3] == "0A" and int(f[1].rsplit(":", 1)[1], 16) == port:  # 0A = LISTEN
                inodes.add(f[9])
    if not inodes:
        return None
    targets = {f"socket:[{i}]" for i in inodes}
    for pid in (p for p in os.listdir("/proc") if p.isdigit()):
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                if os.readlink(f"/proc/{pid}/fd/{fd}") in targets:
                    return int(pid)
        except OSError:
            continue
    return None


def descendants(pid: int) -> list[int]:
    """`pid` and every live process below it."""
    children: dict[int, list[int]] = {}
    for p in (p for p in os.listdir("/proc") if p.isdigit()):
        try:
            ppid = int(Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(p))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += children.get(p, [])
    return out


def url_port(url: str) -> int | None:
    try:
        return urlsplit(url.replace("postgresql+psycopg://", "postgresql://")).port
    except ValueError:
        return None


class RoleCpu:
    """Snapshots of each role's CPU seconds; `since(snapshot)` gives the differences. Create it
    on the thread that generates the load (its CPU is the generator's)."""

    def __init__(self, nats_url: str, database_url: str, worker_pids) -> None:
        self.generator_tid = threading.get_native_id()
        self.worker_pids = worker_pids  # callable → the workers' pids now
        port = url_port(nats_url)
        self.nats_pid = listener_pid(port) if port else None
        port = url_port(database_url)
        self.pg_pid = listener_pid(port) if port else None

    def snapshot(self) -> dict[str, float | None]:
        me = Path("/proc/self/task")
        threads = {int(t): _stat_cpu_s(me / t / "stat") for t in os.listdir(me)}
        gen = threads.get(self.generator_tid) or 0.0
        total = _stat_cpu_s(Path("/proc/self/stat")) or 0.0
        pg = None
        if self.pg_pid is not None:  # backends come and go: sum the live ones and the postmaster
            pg = sum(_stat_cpu_s(Path(f"/proc/{p}/stat")) or 0.0 for p in descendants(self.pg_pid))
        nats = _stat_cpu_s(Path(f"/proc/{self.nats_pid}/stat")) if self.nats_pid is not None else None
        workers = [_stat_cpu_s(Path(f"/proc/{p}/stat")) for p in self.worker_pids()]
        names = {t.native_id: t.name for t in threading.enumerate()}
        by_thread: dict[str, float] = {}
        for tid, cpu in threads.items():
            if tid != self.generator_tid and cpu:
                name = names.get(tid, "other").split(" ")[0]
                name = "Thread" if name.startswith("Thread-") else name  # unnamed: one group
                by_thread[name] = by_thread.get(name, 0.0) + cpu
        return {
            "threads": by_thread,
            "generator": gen,
            "ingest": total - gen,
            "nats": nats,
            "postgres": pg,
            "workers": sum(w or 0.0 for w in workers),
        }

    @staticmethod
    def per_chunk_ms(before: dict, after: dict, chunks: int) -> dict[str, float | None]:
        """ms of CPU per chunk of each role between two snapshots."""
        out = {}
        for role in ROLES:
            a, b = before.get(role), after.get(role)
            out[role] = None if a is None or b is None else round(1e3 * (b - a) / max(1, chunks), 3)
        return out

    @staticmethod
    def ingest_threads_ms(before: dict, after: dict, chunks: int) -> dict[str, float]:
        """ms of CPU per chunk of this process's threads other than the generator, by name
        (the ingest role's parts: its commit thread, the NATS client's event loop, ...)."""
        a, b = before.get("threads", {}), after.get("threads", {})
        return {k: round(1e3 * (v - a.get(k, 0.0)) / max(1, chunks), 3) for k, v in sorted(b.items())}


def bottleneck(per_chunk_ms: dict[str, float | None], chunks_per_s: float, cores: int) -> dict:
    """The role with the most CPU per chunk other than the load generator, its share of the
    rig's CPU per chunk, and the devices (1 chunk/s each) the machine's cores would carry if
    nothing but the rig ran (cores × 1000 ms / all roles' ms per chunk)."""
    known = {r: v for r, v in per_chunk_ms.items() if v is not None}
    rig = {r: v for r, v in known.items() if r != "generator"}
    total = sum(known.values())
    name = max(rig, key=rig.get) if rig else None
    return {
        "bottleneck": name,
        "bottleneck_ms_per_chunk": rig.get(name) if name else None,
        "bottleneck_share": round(rig[name] / total, 3) if name and total else None,
        "rig_ms_per_chunk": round(total, 3),
        "rig_cores_busy": round(total * chunks_per_s / 1e3, 3),
        "devices_if_alone": round(cores * 1e3 / total, 1) if total else None,
    }
