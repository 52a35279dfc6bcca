"""Parmay Matrix `.BIN` files (decoded by the core's `MatrixPacketDecoder`). Packet times are
unix-epoch seconds (UTC); the patient's zone comes from the caller. A packet failing its CRC
is dropped and reported; the others are read."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ... import _core
from .base import DeviceRecording, read_file_pieces

log = logging.getLogger(__name__)


def sniff(head: bytes) -> bool:
    return len(head) >= 516 and head[512:516] == b"MDTC"


class MatrixRecording(DeviceRecording):
    def __init__(self, path: str | Path, tz: str | None = None) -> None:
        super().__init__(path)
        with open(self.path, "rb") as fh:
            self._head = fh.read(_core.MATRIX_HEADER_LEN)
        h = _core.matrix_header(self._head)
        remarks = self._head[:512].rstrip(b"\x00 \xff").decode("latin-1")
        self._packets_seen = 0
        pieces = self._pieces_raw()
        first = next(pieces, None)
        pieces.close()
        has_gyro = bool(first is not None and first.get("gyr_dps") is not None and len(first["gyr_dps"]))
        self.meta = self._make_meta(
            device_offset_s=0.0,
            tz=tz,
            format="matrix",
            device="Parmay Matrix",
            serial="",
            rate_hz=self._nominal_rate(),
            range_g=h["acc_range_g"],
            gyro_range_dps=h["gyro_range_dps"] if has_gyro else None,
            has_gyro=has_gyro,
            channels=["acc", "gyr", "temperature_c"] if has_gyro else ["acc", "temperature_c"],
            extra={"declared_packets": h["declared_packets"], "remarks": remarks},
        )

    def _nominal_rate(self) -> float:
        """The header stores no rate: the packets' rate rounded to the device's settings
        (12.5, 25, 50, 100 Hz), as the maker's tools do."""
        pieces = self._pieces_raw()
        try:
            for piece in pieces:
                t = piece["time_ns"]
                if len(t) > 10:
                    measured = (len(t) - 1) / ((t[-1] - t[0]) / 1e9)
                    return min((12.5, 25.0, 50.0, 100.0), key=lambda r: abs(r - measured))
        finally:
            pieces.close()
        return float("nan")

    def _pieces_raw(self) -> Iterator[dict[str, Any]]:
        dec = _core.MatrixPacketDecoder(self._head)
        for piece in read_file_pieces(self.path, dec, start=_core.MATRIX_HEADER_LEN, read_bytes=1 << 18):
            self._packets_seen = dec.units
            yield piece

    def _pieces(self) -> Iterator[dict[str, Any]]:
        yield from self._pieces_raw()
        declared = self.meta.extra["declared_packets"] if hasattr(self, "meta") else None
        if declared is not None and self._packets_seen != declared:
            log.warning(
                "%s: the header declares %d packets, the file holds %d", self.path.name, declared, self._packets_seen
            )
