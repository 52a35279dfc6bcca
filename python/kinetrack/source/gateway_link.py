"""A gateway's WebSocket to the server's ingest (`/api/v1/ingest/ws`, serve/API.md § Ingest over
WebSocket), shared by the uploaders of all devices the gateway serves (a care home's gateway:
several sensors, one connection). The hello carries every device's token; each uploader sends
its chunk with `send` and blocks for that chunk's own answer. Chunks of several devices handed
over while a frame is in flight go out together in the next frame (whoever sends first carries
the others' chunks: no thread of its own), each signed for its device and acknowledged on its
own. A broken connection is re-opened (with a new nonce) by the next `send`."""

from __future__ import annotations

import contextlib
import json
import threading


class Retry(Exception):
    """Try again later (link down, server busy or out of space)."""


class Refused(Exception):
    """The server refused; `fatal` when it is the token (retrying will not help)."""

    def __init__(self, msg: str, fatal: bool = False) -> None:
        super().__init__(msg)
        self.fatal = fatal


class NoWebSocket(Exception):
    """The server (or a proxy before it) refused the WebSocket handshake: use HTTP."""


class _Item:
    __slots__ = ("slot", "device_id", "stream", "chunk", "data", "result", "done")

    def __init__(self, slot, device_id, stream, chunk, data) -> None:
        self.slot, self.device_id, self.stream, self.chunk, self.data = slot, device_id, stream, chunk, data
        self.result = None
        self.done = False


class WsLink:
    def __init__(self, url: str, tokens: list[str], timeout_s: float = 10.0, verify: bool | str = True) -> None:
        from ..serve.ingest_wire import chunk_key

        self.url = "ws" + url[4:] if url.startswith("http") else url
        self.tokens, self.keys = list(tokens), [chunk_key(t) for t in tokens]
        self.timeout_s, self.verify = timeout_s, verify
        self.ws = None
        self.nonce = ""
        self.refused: dict[int, str] = {}  # slot → why its token was refused at the hello
        self.frames = 0  # frames sent (a frame may carry several devices' chunks)
        self._stack = contextlib.ExitStack()
        self._cv = threading.Condition()
        self._waiting: list[_Item] = []
        self._busy = False

    def slot(self, token: str) -> int:
        return self.tokens.index(token)

    # -- connection ----------------------------------------------------------------------------
    def _ssl(self):
        if not self.url.startswith("wss://"):
            return None
        import ssl

        ctx = ssl.create_default_context(cafile=self.verify if isinstance(self.verify, str) else None)
        if self.verify is False:
            ctx.check_hostname, ctx.verify_mode = False, ssl.CERT_NONE
        return ctx

    def _connect(self) -> None:
        from websockets.exceptions import InvalidStatus, WebSocketException
        from websockets.sync.client import connect

        try:
            # compression off: IMU bytes barely compress, and deflate would cost both ends CPU
            conn = connect(self.url, open_timeout=self.timeout_s, ssl=self._ssl(), max_size=None, compression=None)
            self.ws = self._stack.enter_context(conn)
        except InvalidStatus:
            raise NoWebSocket(self.url) from None
        except WebSocketException as exc:
            raise Retry(f"WebSocket: {exc}") from None
        try:
            self.ws.send(json.dumps({"type": "hello", "tokens": self.tokens}))
            welcome = json.loads(self.ws.recv(timeout=self.timeout_s))
        except (WebSocketException, TimeoutError, ValueError) as exc:
            self.close()
            raise Retry(f"WebSocket hello: {exc}") from None
        self.refused = {
            d["slot"]: (d.get("problem") or {}).get("detail", "refused")
            for d in welcome.get("devices") or []
            if "device_id" not in d
        }
        if "nonce" not in welcome or len(self.refused) == len(self.tokens):
            self.close()
            detail = next(iter(self.refused.values()), None) or (welcome.get("problem") or {}).get("detail")
            raise Refused(f"the device token was refused: {detail}", fatal=True)
        self.nonce = welcome["nonce"]

    def close(self) -> None:
        if self.ws is not None:
            try:
                self._stack.close()
            except Exception:  # noqa: BLE001 - closing a broken connection
                pass
            self.ws = None

    # -- sending -------------------------------------------------------------------------------
    def send(self, slot: int, device_id: str, stream: str, chunk, data: bytes) -> dict:
        """Send one chunk (`chunk`: seq, offset, sha256 hex) of the device in `slot`; its answer
        (`stored`/`duplicate` with `ack_seq`, or `refused` with the problem). Raises Retry,
        Refused or NoWebSocket."""
        item = _Item(slot, device_id, stream, chunk, data)
        with self._cv:
            self._waiting.append(item)
            while not item.done and self._busy:
                self._cv.wait()
            if not item.done:  # nobody is sending: carry everything waiting, this one included
                batch, self._waiting, self._busy = self._waiting, [], True
        if not item.done:
            results: list = [Retry("the frame was not sent")] * len(batch)
            try:
                results = self._roundtrip(batch)
            except Exception as exc:  # noqa: BLE001 - every carried chunk gets the failure (OSError: link down)
                results = [exc] * len(batch)
            finally:
                with self._cv:
                    for it, r in zip(batch, results):
                        it.result, it.done = r, True
                    self._busy = False
                    self._cv.notify_all()
        if isinstance(item.result, Exception):
            raise item.result
        return item.result

    def _roundtrip(self, batch: list[_Item]) -> list:
        from websockets.exceptions import WebSocketException

        from ..serve.ingest_wire import MAX_FRAME_CHUNKS, encode_chunk, encode_frame, sign_wire

        if self.ws is None:
            self._connect()
        out: list = []
        for i in range(0, len(batch), MAX_FRAME_CHUNKS):
            part, parts = batch[i : i + MAX_FRAME_CHUNKS], []
            for it in part:
                c = it.chunk
                if it.slot in self.refused:
                    continue
                sig = sign_wire(self.keys[it.slot], it.device_id, it.stream, c.seq, c.offset, c.sha256, self.nonce)
                sha = bytes.fromhex(c.sha256)
                parts.append(encode_chunk(it.slot, it.stream, c.seq, c.offset, it.data, sha, sig))
            answers = iter(())
            if parts:
                try:
                    self.ws.send(encode_frame(parts))
                    self.frames += 1
                    answer = json.loads(self.ws.recv(timeout=self.timeout_s))
                except (WebSocketException, TimeoutError, ValueError) as exc:
                    self.close()
                    raise Retry(f"WebSocket: {type(exc).__name__}: {exc}") from None
                if answer.get("type") != "acks":
                    raise Refused(f"the server refused the frame: {answer.get('problem', answer)}")
                answers = iter(answer["acks"])
            for it in part:
                if it.slot in self.refused:
                    out.append(Refused(f"the device token was refused: {self.refused[it.slot]}", fatal=True))
                else:
                    out.append(next(answers))
        return out
