"""GENEActiv `.bin` files (pages decoded by the core's `GeneactivPageDecoder`; the text
header is read here). The header gives the device's UTC offset ("Time Zone:GMT -04:00") and
the calibration the page values need."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ... import _core, timebase
from ...errors import FormatError
from .base import DeviceRecording, read_file_pieces

PAGE_MARK = b"Recorded Data"


def sniff(head: bytes) -> bool:
    return head.startswith(b"Device Identity") and (b"GENEActiv" in head[:2048] or PAGE_MARK in head)


def read_header(path: Path) -> tuple[dict[str, str], int]:
    """(key → value of the header lines, byte offset of the first page)."""
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    i = head.find(PAGE_MARK)
    if i < 0:
        raise FormatError(f'{path.name}: a GENEActiv header without any "Recorded Data" page')
    kv: dict[str, str] = {}
    for line in head[:i].decode("latin-1").splitlines():
        if ":" in line:
            k, v = line.split(":", 1)
            kv.setdefault(k.strip(), v.strip().strip("\x00"))
    return kv, i


class GeneactivRecording(DeviceRecording):
    def __init__(self, path: str | Path, tz: str | None = None) -> None:
        super().__init__(path)
        self.header, self._start = read_header(self.path)
        h = self.header
        try:
            self._cal = (
                [float(h[f"{a} gain"]) for a in "xyz"],
                [float(h[f"{a} offset"]) for a in "xyz"],
                float(h.get("Volts") or 0),
                float(h.get("Lux") or 0),
            )
        except (KeyError, ValueError) as exc:
            raise FormatError(f"{self.path.name}: the GENEActiv calibration block is incomplete ({exc})") from None
        rate_text = h.get("Measurement Frequency", "").replace("Hz", "").strip()
        rng = h.get("Accelerometer Range", "")
        offset = timebase.parse_offset(h.get("Time Zone", ""))
        self.meta = self._make_meta(
            device_offset_s=offset,
            tz=tz,
            format="geneactiv",
            device=f"GENEActiv {h.get('Device Model', '')}".strip(),
            serial=h.get("Device Unique Serial Code", ""),
            rate_hz=float(rate_text) if rate_text else float("nan"),
            range_g=float(rng.split(" to ")[-1]) if " to " in rng else None,
            gyro_range_dps=None,
            has_gyro=False,
            channels=["acc", "temperature_c", "light"],
            extra={
                "declared_pages": int(h["Number of Pages"]) if h.get("Number of Pages", "").isdigit() else None,
                "firmware": h.get("Device Firmware Version", ""),
                "device_location": h.get("Device Location Code", ""),
                "light_units": "lux",
            },
        )

    def _pieces(self) -> Iterator[dict[str, Any]]:
        gain, offset, volts, lux = self._cal
        dec = _core.GeneactivPageDecoder(gain, offset, volts, lux, self._start)
        yield from read_file_pieces(self.path, dec, start=self._start)
        declared = self.meta.extra.get("declared_pages") if hasattr(self, "meta") else None
        if declared is not None and dec.units < declared:
            yield {
                "time_ns": [],
                "acc_g": None,
                "issues": [
                    {
                        "unit": "page",
                        "index": dec.units,
                        "byte_offset": -1,
                        "message": f"the header declares {declared} pages but the file ends after {dec.units} (truncated file)",
                    }
                ],
            }
