"""ActiGraph `.gt3x` files: a zip archive with `info.txt` (read here) and either `log.bin`
(current devices; decoded by the core's `Gt3xLogDecoder`, idle-sleep periods filled with the
last sample and flagged `filled`) or the older layout's `activity.bin` (`Gt3xActivityBinDecoder`).
Members are streamed out of the archive, never extracted whole."""

from __future__ import annotations

import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ... import _core, timebase
from ...errors import FormatError
from .base import FIRST_READ_BYTES, READ_BYTES, DeviceRecording

#: .NET ticks (100 ns since 0001-01-01) of 1970-01-01.
TICKS_AT_UNIX_EPOCH = 621_355_968_000_000_000
#: Counts per g by serial prefix when info.txt has no "Acceleration Scale" (format documentation).
SCALE_BY_SERIAL = {"NEO": 341.0, "CLE": 341.0, "MRA": 341.0, "MOS": 256.0, "TAS": 256.0}


def sniff_zip(names: list[str]) -> bool:
    return "info.txt" in names and ("log.bin" in names or "activity.bin" in names)


def ticks_to_ns(ticks: int) -> int:
    return (ticks - TICKS_AT_UNIX_EPOCH) * 100


class Gt3xRecording(DeviceRecording):
    def __init__(self, path: str | Path, tz: str | None = None) -> None:
        super().__init__(path)
        try:
            archive = zipfile.ZipFile(self.path)
        except zipfile.BadZipFile as exc:
            raise FormatError(f"{self.path.name}: not a readable .gt3x archive ({exc})") from None
        # The open archive is lent to the _pieces that _make_meta starts, so the archive's
        # directory is read once (that member stream outlives this close).
        self._archive: zipfile.ZipFile | None = archive
        try:
            with archive:
                try:
                    info_text = archive.read("info.txt").decode("utf-8-sig", errors="replace")
                except KeyError as exc:
                    raise FormatError(f"{self.path.name}: not a readable .gt3x archive ({exc})") from None
                self._read_info(info_text, archive.namelist(), tz)
        finally:
            self._archive = None

    def _read_info(self, info_text: str, names: list[str], tz: str | None) -> None:
        self.info = {k.strip(): v.strip() for k, v in (ln.split(":", 1) for ln in info_text.splitlines() if ":" in ln)}
        info = self.info
        self.layout = "log.bin" if "log.bin" in names else "activity.bin"
        try:
            self.rate_hz = int(float(info["Sample Rate"]))
        except (KeyError, ValueError):
            raise FormatError(f'{self.path.name}: info.txt has no usable "Sample Rate"') from None
        serial = info.get("Serial Number", "")
        scale = info.get("Acceleration Scale")
        self.scale = float(scale) if scale else SCALE_BY_SERIAL.get(serial[:3], 256.0)
        offset = timebase.parse_offset(info.get("TimeZone", ""))
        amax = info.get("Acceleration Max")
        self.meta = self._make_meta(
            device_offset_s=offset,
            tz=tz,
            format="gt3x",
            device=f"ActiGraph {info.get('Device Type', '')}".strip(),
            serial=serial,
            rate_hz=float(self.rate_hz),
            range_g=float(amax) if amax else (6.0 if self.scale == 341.0 else 8.0),
            gyro_range_dps=None,
            has_gyro=False,
            channels=["acc", "filled"] if self.layout == "log.bin" else ["acc"],
            extra={
                "layout": self.layout,
                "firmware": info.get("Firmware", ""),
                "acceleration_scale_counts_per_g": self.scale,
                "subject": info.get("Subject Name", ""),
                "limb": info.get("Limb", ""),
            },
        )

    def _pieces(self) -> Iterator[dict[str, Any]]:
        if self.layout == "log.bin":
            dec: Any = _core.Gt3xLogDecoder(self.rate_hz, self.scale)
        else:
            try:
                start_ns = ticks_to_ns(int(self.info["Start Date"]))
            except (KeyError, ValueError):
                raise FormatError(f'{self.path.name}: info.txt has no usable "Start Date"') from None
            dec = _core.Gt3xActivityBinDecoder(start_ns, float(self.rate_hz), self.scale)
        archive = self._archive or zipfile.ZipFile(self.path)
        with archive as z, z.open(self.layout) as fh:
            size = FIRST_READ_BYTES
            while True:
                data = fh.read(size)
                if not data:
                    break
                yield dec.feed(data)
                size = READ_BYTES
        yield dec.finish()
