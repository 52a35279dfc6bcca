"""The one settings file of a batch (TOML): validated against the known keys and types, with
defaults filled in, echoed into the output, and hashed so a recording done with the same
settings is not done again.

    [session]               # how each recording is analysed
    placement = "lower_back"
    with_falls = true
    tz = "Europe/London"    # the patients' zone; default: the zone the file states (else UTC)
    [read]
    chunk_samples = 60000   # samples per block fed to the session (bounds memory)
    [output]
    html = true             # one report.html per person
    [columns]               # only for generic CSV / Parquet files (kinetrack.io.devices.ColumnMap)
    acc = ["ax", "ay", "az"]
    time = "timestamp"
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..errors import KinetrackError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

SCHEMA: dict[str, dict[str, tuple[type | tuple[type, ...], Any]]] = {
    "session": {
        "placement": ((str, type(None)), "lower_back"),
        "with_falls": (bool, True),
        "tz": ((str, type(None)), None),
        "profile": (str, "modern-imu"),
    },
    "read": {"chunk_samples": (int, 60_000)},
    "output": {"html": (bool, True)},
}


@dataclass(frozen=True)
class BatchSettings:
    session: dict[str, Any] = field(default_factory=dict)
    read: dict[str, Any] = field(default_factory=dict)
    output: dict[str, Any] = field(default_factory=dict)
    columns: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if d["columns"] is None:
            d.pop("columns")
        return d

    @property
    def digest(self) -> str:
        """sha256 of the resolved settings (canonical JSON): equal settings, equal digest."""
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()


def _check(section: str, values: dict[str, Any]) -> dict[str, Any]:
    spec = SCHEMA[section]
    unknown = sorted(set(values) - set(spec))
    if unknown:
        raise KinetrackError(f"settings [{section}]: unknown keys {unknown}; known: {sorted(spec)}")
    out = {}
    for key, (typ, default) in spec.items():
        v = values.get(key, default)
        if not isinstance(v, typ) or (typ is int and isinstance(v, bool)):
            names = " or ".join(t.__name__ for t in (typ if isinstance(typ, tuple) else (typ,)))
            raise KinetrackError(f"settings [{section}] {key} must be {names}; got {v!r}")
        out[key] = v
    return out


def parse_settings(data: dict[str, Any]) -> BatchSettings:
    """BatchSettings from a parsed TOML table (errors name the section and key)."""
    unknown = sorted(set(data) - set(SCHEMA) - {"columns"})
    if unknown:
        raise KinetrackError(f"settings: unknown sections {unknown}; known: {sorted([*SCHEMA, 'columns'])}")
    for sec in SCHEMA:
        if not isinstance(data.get(sec, {}), dict):
            raise KinetrackError(f"settings [{sec}] must be a table")
    s = {sec: _check(sec, data.get(sec, {})) for sec in SCHEMA}
    if s["read"]["chunk_samples"] < 1000:
        raise KinetrackError("settings [read] chunk_samples must be at least 1000")
    if s["session"]["tz"] is not None:
        from ..timebase import check_zone

        check_zone(s["session"]["tz"])
    if s["session"]["placement"] is not None:
        from ..session.settings import known_placements

        if s["session"]["placement"] not in known_placements():
            raise KinetrackError(
                f"settings [session] placement {s['session']['placement']!r} is not one of {list(known_placements())}"
            )
    cols = data.get("columns")
    if cols is not None:
        from ..io.devices import ColumnMap

        ColumnMap.from_dict(cols)  # validates
        cols = dict(cols)
    return BatchSettings(session=s["session"], read=s["read"], output=s["output"], columns=cols)


def load_settings(path: str | Path | None) -> BatchSettings:
    """The settings in a TOML file, or the defaults for None."""
    if path is None:
        return parse_settings({})
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise KinetrackError(f"{p}: not valid TOML ({exc})") from None
    return parse_settings(data)
