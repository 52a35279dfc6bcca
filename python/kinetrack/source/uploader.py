"""The gateway's uploader: sends a recording's raw bytes (raw.bin, written to disk first by the
recorder) to `kinetrack serve` in sequenced chunks, and keeps doing so across link failures and
restarts. Protocol: kinetrack/serve/API.md § Ingest.

The spool is the recording itself: nothing is deleted, and what is not yet acknowledged is the
byte range after the last acknowledged chunk. A chunk is cut (seq, offset, length, SHA-256) when
it is first sent and written to a journal (`chunks.jsonl`, fsynced) before the request, so a
re-send after a restart carries exactly the same bytes under the same seq (the server answers
`duplicate` for what it already holds). Online, a chunk is cut every `chunk_s` (default 1 s); after
an outage the backlog goes out oldest first in chunks of up to `max_chunk_bytes` (64 KiB), with exponential
backoff while the server is unreachable or refuses (507 disk full, 5xx). A heartbeat tells the
server the gateway is alive even when the sensor sends nothing.

On start the uploader also finishes earlier recordings in the same spool directory whose upload
state says they are not fully acknowledged (the gateway was restarted), oldest first.

Transport: when the server offers it (`/devices/self` → `ingest.websocket`), chunks go over one
long-lived WebSocket (no HTTP request per chunk; API.md § Ingest over WebSocket), else — or
when the WebSocket handshake is refused — by HTTP POST. Both carry the same chunks from the same
journal, and either answer (`ack_seq`) drives the same re-send logic; registration and
heartbeats are HTTP requests."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx

from ..errors import KinetrackError
from .gateway_link import NoWebSocket, WsLink
from .gateway_link import Refused as _Refused
from .gateway_link import Retry as _Retry

log = logging.getLogger("kinetrack.uploader")

DEFAULT_CHUNK_S = 1.0
MIN_CHUNK_S = 0.1
DEFAULT_MAX_CHUNK_BYTES = 64 * 1024  # a backlog chunk: ≈ 23 s of 100-Hz imu28, one analysis piece on the server
HEARTBEAT_S = 10.0
BACKOFF_S = (0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0)
TRANSPORTS = ("auto", "ws", "http")
STATE = "upload.json"
JOURNAL = "chunks.jsonl"


def sign(token: str, device_id: str, stream: str, seq: int, offset: int, sha: str, sent_at: str) -> str:
    """HMAC-SHA256 keyed by SHA-256(token) (the server keeps only that hash)."""
    import hmac

    key = hashlib.sha256(token.encode()).digest()
    msg = f"{device_id}\n{stream}\n{seq}\n{offset}\n{sha}\n{sent_at}".encode()
    return hmac.new(key, msg, hashlib.sha256).hexdigest()


@dataclass
class Chunk:
    seq: int
    offset: int
    length: int
    sha256: str


@dataclass
class StreamSpool:
    """One recording's upload state: its raw file, the journal of cut chunks, the server's ack."""

    recording: Path
    state_dir: Path
    stream: str
    start_utc: str | None
    profile: str | None
    placement: str | None
    live: bool = False  # still being written by the recorder
    chunks: list[Chunk] = field(default_factory=list)
    ack_seq: int = -1
    registered: bool = False
    done: bool = False

    @property
    def raw(self) -> Path:
        return self.recording / "raw.bin"

    @property
    def cut_end(self) -> int:
        return self.chunks[-1].offset + self.chunks[-1].length if self.chunks else 0

    @property
    def acked_end(self) -> int:
        if self.ack_seq < 0:
            return 0
        c = self.chunks[self.ack_seq] if self.ack_seq < len(self.chunks) else self.chunks[-1]
        return c.offset + c.length

    def size(self) -> int:
        try:
            return self.raw.stat().st_size
        except FileNotFoundError:
            return 0

    def load(self) -> None:
        self.state_dir.mkdir(parents=True, exist_ok=True)
        j = self.state_dir / JOURNAL
        if j.exists():
            for line in j.read_text().splitlines():
                try:
                    d = json.loads(line)
                except ValueError:
                    break  # a torn last line (crash mid-write): the chunk was never sent
                if d["seq"] != len(self.chunks):
                    break
                self.chunks.append(Chunk(d["seq"], d["offset"], d["length"], d["sha256"]))
        st = self.state_dir / STATE
        if st.exists():
            d = json.loads(st.read_text())
            self.ack_seq = min(int(d.get("ack_seq", -1)), len(self.chunks) - 1)
            self.done = bool(d.get("done", False))
        self.save()

    def save(self) -> None:
        tmp = self.state_dir / (STATE + ".tmp")
        tmp.write_text(
            json.dumps(
                {
                    "recording": str(self.recording),
                    "stream": self.stream,
                    "start_utc": self.start_utc,
                    "profile": self.profile,
                    "placement": self.placement,
                    "ack_seq": self.ack_seq,
                    "done": self.done,
                    "cut_end": self.cut_end,
                }
            )
        )
        tmp.replace(self.state_dir / STATE)

    def cut(self, max_bytes: int) -> Chunk | None:
        """Cut the next chunk from the bytes written but not yet cut (journalled before use)."""
        start = self.cut_end
        end = min(self.size(), start + max_bytes)
        if end <= start:
            return None
        data = self.read(start, end - start)
        c = Chunk(len(self.chunks), start, len(data), hashlib.sha256(data).hexdigest())
        with open(self.state_dir / JOURNAL, "a") as f:
            f.write(json.dumps(c.__dict__) + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.chunks.append(c)
        return c

    def read(self, offset: int, length: int) -> bytes:
        with open(self.raw, "rb") as f:
            f.seek(offset)
            return f.read(length)


class Uploader:
    """Runs in its own thread (`start`/`stop`); `stats` counts what happened."""

    def __init__(
        self,
        url: str,
        token: str,
        spool_dir: Path,
        *,
        chunk_s: float = DEFAULT_CHUNK_S,
        max_chunk_bytes: int = DEFAULT_MAX_CHUNK_BYTES,
        heartbeat_s: float = HEARTBEAT_S,
        timeout_s: float = 10.0,
        verify: bool | str = True,
        backoff_s: tuple[float, ...] = BACKOFF_S,
        transport: str = "auto",
        link: WsLink | None = None,
    ) -> None:
        if not chunk_s >= MIN_CHUNK_S:
            raise KinetrackError(f"the chunk period must be ≥ {MIN_CHUNK_S} s, got {chunk_s}")
        if not url.startswith(("http://", "https://")):
            raise KinetrackError(f"--upload must be an http(s) URL, got {url!r}")
        if transport not in TRANSPORTS:
            raise KinetrackError(f"the upload transport is one of {', '.join(TRANSPORTS)}, not {transport!r}")
        self.transport = transport
        self.url = url.rstrip("/")
        self.timeout_s, self.verify = timeout_s, verify
        self._ws_path: str | None = None  # the server's WebSocket ingest, if it offers one
        # A gateway serving several devices passes one WsLink (made with all their tokens) to
        # each device's uploader: their chunks then share its frames. Otherwise one of its own.
        self._link, self._own_link = link, link is None
        self.used = None  # the transport the last chunk went by: "ws" or "http"
        self.token = token
        self.spool_dir = Path(spool_dir)
        self.chunk_s, self.max_chunk_bytes, self.heartbeat_s = chunk_s, max_chunk_bytes, heartbeat_s
        self.backoff_s = tuple(backoff_s)
        self.client = httpx.Client(base_url=self.url, timeout=timeout_s, verify=verify)
        self.device_id: str | None = None
        self.streams: list[StreamSpool] = []
        self.stop_event = threading.Event()
        self._finish = threading.Event()
        self._thread: threading.Thread | None = None
        self.stats = {"sent": 0, "duplicate": 0, "retries": 0, "refused": 0, "bytes": 0, "heartbeats": 0}
        self.last_error: str | None = None
        self.online = False

    # -- setup ---------------------------------------------------------------------------------
    def _headers(self) -> dict:
        return {"Authorization": f"Bearer {self.token}"}

    def add_recording(self, recording: Path, live: bool) -> StreamSpool:
        recording = Path(recording)
        meta = {}
        if (recording / "meta.json").exists():
            meta = json.loads((recording / "meta.json").read_text())
        start = meta.get("start_time_utc")
        stream = _stream_name(recording, start)
        sp = StreamSpool(
            recording,
            self.spool_dir / stream,
            stream,
            start,
            meta.get("device"),
            meta.get("placement"),
            live=live,
        )
        sp.load()
        self.streams.append(sp)
        return sp

    def add_unfinished(self, exclude: Path | None = None) -> int:
        """Earlier recordings of this spool directory not fully acknowledged (oldest first)."""
        found = []
        if self.spool_dir.exists():
            for st in sorted(self.spool_dir.glob(f"*/{STATE}")):
                d = json.loads(st.read_text())
                rec = Path(d["recording"])
                if d.get("done") or (exclude is not None and rec.resolve() == Path(exclude).resolve()):
                    continue
                if (rec / "raw.bin").exists():
                    found.append(rec)
        for rec in found:
            self.add_recording(rec, live=False)
        return len(found)

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="uploader", daemon=True)
        self._thread.start()

    def stop(self, drain_s: float = 0.0) -> None:
        """Stop; with `drain_s` > 0, first try that long to send what is left."""
        if drain_s > 0:
            for sp in self.streams:
                sp.live = False
            self._finish.set()
            deadline = time.monotonic() + drain_s
            while time.monotonic() < deadline and not self.idle():
                time.sleep(0.05)
        self.stop_event.set()
        if self._thread is not None:
            self._thread.join(timeout=15)
        self.client.close()
        if self._link is not None and self._own_link:
            self._link.close()

    def idle(self) -> bool:
        return all(sp.done or (sp.ack_seq == len(sp.chunks) - 1 and sp.cut_end >= sp.size()) for sp in self.streams)

    # -- protocol ------------------------------------------------------------------------------
    def _whoami(self) -> None:
        r = self.client.get("/api/v1/devices/self", headers=self._headers())
        if r.status_code == 401:
            raise _Refused("the device token was refused (revoked or wrong)", fatal=True)
        r.raise_for_status()
        me = r.json()
        self.device_id = me["device_id"]
        self._ws_path = (me.get("ingest") or {}).get("websocket") if self.transport != "http" else None
        if self.transport == "ws" and self._ws_path is None:
            raise _Refused("the server offers no WebSocket ingest (use --upload-transport http)", fatal=True)

    def _register(self, sp: StreamSpool) -> None:
        body = {"start_utc": sp.start_utc, "profile": sp.profile, "placement": sp.placement}
        r = self.client.put(f"/api/v1/devices/{self.device_id}/streams/{sp.stream}", json=body, headers=self._headers())
        self._check(r)
        # The server's durable state is the truth: resend everything after its ack (a chunk it
        # holds already is answered `duplicate`).
        sp.ack_seq = min(int(r.json()["ack_seq"]), len(sp.chunks) - 1)
        sp.registered = True
        sp.save()

    def _send(self, sp: StreamSpool, c: Chunk) -> dict:
        data = sp.read(c.offset, c.length)
        if hashlib.sha256(data).hexdigest() != c.sha256:
            raise _Refused(f"{sp.raw} changed under chunk {c.seq}: the recording was modified", fatal=True)
        if self._ws_path is not None:
            if self._link is None:
                self._link = WsLink(self.url + self._ws_path, [self.token], self.timeout_s, self.verify)
            try:
                ans = self._link.send(self._link.slot(self.token), self.device_id, sp.stream, c, data)
            except NoWebSocket:  # the handshake was refused (this server or its proxy): HTTP
                self._ws_path = None
                if self.transport == "ws":
                    raise _Refused("the server refused the WebSocket ingest", fatal=True) from None
                return self._send(sp, c)
            self.used = "ws"
            if ans["status"] == "refused":  # the problem the HTTP upload would have answered
                p = ans["problem"]
                self._refuse(p["status"], f"{p['code']}: {p['detail']}")
        else:
            ans = self._post(sp, c, data)
            self.used = "http"
        self.stats["sent" if ans["status"] == "stored" else "duplicate"] += 1
        self.stats["bytes"] += len(data)
        return ans

    def _post(self, sp: StreamSpool, c: Chunk, data: bytes) -> dict:
        sent = f"{time.time():.3f}"
        headers = {
            **self._headers(),
            "Content-Type": "application/octet-stream",
            "X-Kinetrack-Offset": str(c.offset),
            "X-Kinetrack-SHA256": c.sha256,
            "X-Kinetrack-Sent-At": sent,
            "X-Kinetrack-Signature": sign(self.token, self.device_id, sp.stream, c.seq, c.offset, c.sha256, sent),
        }
        r = self.client.post(
            f"/api/v1/devices/{self.device_id}/streams/{sp.stream}/chunks/{c.seq}", content=data, headers=headers
        )
        self._check(r)
        return r.json()

    def _check(self, r: httpx.Response) -> None:
        if r.status_code >= 400:
            self._refuse(r.status_code, r.text[:300])

    def _refuse(self, status: int, detail: str) -> None:
        """A refusal: final for this chunk (401/403: for the token) or retried later (507, 5xx)."""
        if status in (401, 403, 409, 413, 422):
            raise _Refused(f"{status}: {detail}", fatal=status in (401, 403))
        self.stats["refused"] += 1
        raise _Retry(f"{status}: {detail}")

    def heartbeat(self) -> None:
        spool = sum(max(0, sp.size() - sp.acked_end) for sp in self.streams)
        r = self.client.post(
            f"/api/v1/devices/{self.device_id}/heartbeat",
            json={
                "gateway_time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                "spool_bytes": spool,
                "connected": True,
            },
            headers=self._headers(),
        )
        self._check(r)
        self.stats["heartbeats"] += 1

    # -- loop ----------------------------------------------------------------------------------
    def _next(self) -> tuple[StreamSpool, Chunk] | None:
        """The oldest unacknowledged chunk (cut now if needed), oldest recording first."""
        now = time.monotonic()
        for sp in self.streams:
            if sp.done:
                continue
            if sp.ack_seq + 1 < len(sp.chunks):
                return sp, sp.chunks[sp.ack_seq + 1]
            due = not sp.live or self._finish.is_set() or now - getattr(sp, "_last_cut", 0.0) >= self.chunk_s
            # A backlog (more than one period of data waiting) goes out at once, in big chunks.
            if sp.size() - sp.cut_end > 0 and due:
                c = sp.cut(self.max_chunk_bytes)
                sp._last_cut = now  # type: ignore[attr-defined]
                if c is not None:
                    return sp, c
            if not sp.live and sp.cut_end >= sp.size() and sp.ack_seq == len(sp.chunks) - 1:
                sp.done = True
                sp.save()
                continue
            if sp.live:
                return None  # the live stream waits for its next period; later ones wait behind it
        return None

    def _run(self) -> None:
        backoff = 0
        last_hb = 0.0
        while not self.stop_event.is_set():
            try:
                if self.device_id is None:
                    self._whoami()
                for sp in self.streams:
                    if not sp.registered and (sp.raw.exists() or not sp.live):
                        if sp.start_utc is None and (sp.recording / "meta.json").exists():
                            sp.start_utc = json.loads((sp.recording / "meta.json").read_text()).get("start_time_utc")
                        self._register(sp)
                if time.monotonic() - last_hb >= self.heartbeat_s:
                    self.heartbeat()
                    last_hb = time.monotonic()
                nxt = self._next() if all(sp.registered for sp in self.streams if sp.raw.exists()) else None
                if nxt is None:
                    self.stop_event.wait(min(0.05, self.chunk_s / 4))
                    continue
                sp, c = nxt
                ans = self._send(sp, c)
                sp.ack_seq = max(sp.ack_seq, min(int(ans["ack_seq"]), len(sp.chunks) - 1))
                sp.save()
                self.online, backoff, self.last_error = True, 0, None
            except _Refused as exc:
                self.last_error = str(exc)
                log.error("upload refused: %s", exc)
                if exc.fatal:
                    self.stop_event.wait(self.backoff_s[-1])
                else:
                    self.stop_event.wait(self.backoff_s[min(backoff, len(self.backoff_s) - 1)])
                    backoff += 1
            except (_Retry, httpx.HTTPError, OSError, ValueError, KeyError) as exc:
                self.online = False
                self.last_error = f"{type(exc).__name__}: {exc}"
                self.stats["retries"] += 1
                self.stop_event.wait(self.backoff_s[min(backoff, len(self.backoff_s) - 1)])
                backoff += 1


def _stream_name(recording: Path, start_utc: str | None = None) -> str:
    """A stable, URL-safe stream name: the recording folder's name and a hash of its path."""
    import re

    name = re.sub(r"[^0-9A-Za-z._-]", "_", recording.name)[:40].lstrip("._-") or "rec"
    h = hashlib.sha256(str(recording.resolve()).encode()).hexdigest()[:8]
    return f"{name}-{h}"


def add_upload_args(p) -> None:
    """`kinetrack record` options of the gateway role."""
    p.add_argument(
        "--upload", default=None, metavar="URL", help="also upload raw chunks to a kinetrack server (gateway)"
    )
    p.add_argument(
        "--device-token", default=None, metavar="TOKEN", help="the device token (or env KINETRACK_DEVICE_TOKEN)"
    )
    p.add_argument(
        "--chunk-s", type=float, default=DEFAULT_CHUNK_S, metavar="S", help="upload period (0.1 s ... ; default 1 s)"
    )
    p.add_argument(
        "--spool", type=Path, default=None, metavar="DIR", help="upload state (default: .kinetrack-upload next to -o)"
    )
    p.add_argument(
        "--upload-transport",
        choices=TRANSPORTS,
        default="auto",
        help="auto: the server's WebSocket ingest when offered, else HTTP (default)",
    )
    p.add_argument("--upload-drain", type=float, default=10.0, metavar="S", help="at the end, try S s to send the rest")


def start_from_args(args) -> Uploader | None:
    """The running uploader for `record --upload`, or None without --upload."""
    if not getattr(args, "upload", None):
        return None
    token = args.device_token or os.environ.get("KINETRACK_DEVICE_TOKEN")
    if not token:
        raise KinetrackError("--upload needs --device-token (or KINETRACK_DEVICE_TOKEN)")
    spool = args.spool or Path(args.out).resolve().parent / ".kinetrack-upload"
    up = Uploader(args.upload, token, spool, chunk_s=args.chunk_s, transport=getattr(args, "upload_transport", "auto"))
    up.add_unfinished(exclude=args.out)
    up.add_recording(Path(args.out), live=True)
    up.start()
    return up
