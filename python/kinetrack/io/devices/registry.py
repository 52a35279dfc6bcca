"""Which reader opens a file, decided from its content (never its extension): a table of
formats, each with a test on the file's first bytes (or, for zip archives, its member names)
and the class that reads it."""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...errors import FormatError
from . import cwa, geneactiv, gt3x, matrix, table
from .base import DeviceRecording

HEAD_BYTES = 4096


class UnknownFormatError(FormatError):
    """A file none of the readers recognises."""


@dataclass(frozen=True)
class DeviceFormat:
    name: str
    description: str
    sniff: Callable[[bytes, Path], bool]
    open: Callable[..., DeviceRecording]


def _zip_names(path: Path) -> list[str]:
    try:
        with zipfile.ZipFile(path) as z:
            return z.namelist()
    except (zipfile.BadZipFile, OSError):
        return []


FORMATS: tuple[DeviceFormat, ...] = (
    DeviceFormat("cwa", "Axivity AX3/AX6 .cwa", lambda h, p: cwa.sniff(h), cwa.CwaRecording),
    DeviceFormat(
        "gt3x",
        "ActiGraph .gt3x (log.bin or activity.bin)",
        lambda h, p: h[:4] == b"PK\x03\x04" and gt3x.sniff_zip(_zip_names(p)),
        gt3x.Gt3xRecording,
    ),
    DeviceFormat("geneactiv", "GENEActiv .bin", lambda h, p: geneactiv.sniff(h), geneactiv.GeneactivRecording),
    DeviceFormat("matrix", "Parmay Matrix .BIN", lambda h, p: matrix.sniff(h), matrix.MatrixRecording),
    DeviceFormat(
        "actilife_csv", "ActiLife RAW CSV export", lambda h, p: table.sniff_actilife(h), table.ActiLifeCsvRecording
    ),
)


def detect_format(path: str | Path) -> str:
    """The name of the format of the file at `path`, from its content."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no such file: {p}")
    with open(p, "rb") as fh:
        head = fh.read(HEAD_BYTES)
    for f in FORMATS:
        if f.sniff(head, p):
            return f.name
    if table.sniff_parquet(head):
        return "parquet"
    if head and all(32 <= b < 127 or b in (9, 10, 13) for b in head[:1024]):
        return "csv"
    raise UnknownFormatError(
        f"{p.name}: not a format kinetrack reads (looked for: "
        + ", ".join(f.description for f in FORMATS)
        + ", CSV or Parquet with a column map); first bytes "
        + head[:8].hex(" ")
    )


def open_device_file(
    path: str | Path, *, tz: str | None = None, columns: table.ColumnMap | dict[str, Any] | None = None
) -> DeviceRecording:
    """Open a research-device file (format from its content). `tz`: the patient's IANA zone
    (places a device clock that states no zone, and decides where days are cut); `columns`:
    the column map a generic CSV / Parquet file needs."""
    name = detect_format(path)
    if name in ("csv", "parquet"):
        if columns is None:
            raise FormatError(
                f"{Path(path).name}: a {name.upper()} file needs a column map (which columns hold time and "
                "acceleration, and their units): pass columns={...} or --columns FILE.toml"
            )
        return table.TableRecording(path, columns, tz=tz, kind=name)
    fmt = next(f for f in FORMATS if f.name == name)
    return fmt.open(path, tz=tz)
