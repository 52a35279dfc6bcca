"""Axivity AX3 / AX6 `.cwa` files (decoded by the core's `CwaDecoder`). The file stores the
device's local clock with no zone, so the zone comes from the caller (`tz`) or is assumed UTC."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ... import _core
from .base import DeviceRecording, read_file_pieces

HARDWARE = {0x00: "AX3", 0x17: "AX3", 0xFF: "AX3", 0x64: "AX6"}


def sniff(head: bytes) -> bool:
    return len(head) >= 4 and head[:2] == b"MD" and int.from_bytes(head[2:4], "little") == 1020


class CwaRecording(DeviceRecording):
    def __init__(self, path: str | Path, tz: str | None = None) -> None:
        super().__init__(path)
        with open(self.path, "rb") as fh:
            head = fh.read(_core.CWA_HEADER_LEN)
        self.header = _core.cwa_header(head)
        h = self.header
        model = HARDWARE.get(h["hardware_type"], f"AX (hardware 0x{h['hardware_type']:02x})")
        self.meta = self._make_meta(
            device_offset_s=None if h["time_zone_min"] is None else 60.0 * h["time_zone_min"],
            tz=tz,
            format="cwa",
            device=f"Axivity {model}",
            serial=str(h["device_id"]),
            rate_hz=float(h["rate_hz"]),
            range_g=float(h["range_g"]),
            gyro_range_dps=h["gyro_range_dps"],
            has_gyro=h["gyro_range_dps"] is not None,
            channels=["acc", "gyr", "temperature_c", "light"]
            if h["gyro_range_dps"]
            else ["acc", "temperature_c", "light"],
            extra={
                "session_id": h["session_id"],
                "firmware_revision": h["firmware_revision"],
                "annotation": h["annotation"],
                "light_units": "raw 10-bit (OpenMovement: lux = 10 ** ((raw + 512) * 6 / 1024))",
            },
        )

    def _pieces(self) -> Iterator[dict[str, Any]]:
        dec = _core.CwaDecoder(self.header["gyro_range_dps"])
        yield from read_file_pieces(self.path, dec, start=_core.CWA_HEADER_LEN)
