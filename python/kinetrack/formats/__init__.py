"""The registry of wire formats: everything kinetrack knows about a device's byte stream, as
data. One module per format (`thesis22`, `imu28`, `wt901`) defines its `FORMAT`; `FORMATS`
lists them. Readers, writers, the emulator, the simulator, truth matching and the benchmarks
ask the entry (`wire_format(name)`) and never branch on a format's name.

Adding a format: a module here with its `FORMAT`, one line in `_MODULES`, its core decoder
(`crates/kinetrack-core/src/wire/`, bound in `crates/kinetrack-py/src/`), its count layout in
the core's `calib::profile::wire_layout`, and a device profile (docs/architecture.md).
"""

from __future__ import annotations

import importlib

from .base import CALIB_FIELDS, WireFormat

_MODULES = ("thesis22", "imu28", "wt901")

FORMATS: dict[str, WireFormat] = {}
for _name in _MODULES:
    _fmt = importlib.import_module(f"{__name__}.{_name}").FORMAT
    FORMATS[_fmt.name] = _fmt

#: A recording or profile that names no wire format predates the field (version 1): thesis22.
DEFAULT_FORMAT = "thesis22"


def wire_format(name: str | None) -> WireFormat:
    """The wire format by name; None is `DEFAULT_FORMAT`."""
    from ..errors import FormatError

    try:
        return FORMATS[name or DEFAULT_FORMAT]
    except KeyError:
        raise FormatError(f"unknown wire format {name!r} (known: {', '.join(FORMATS)})") from None


__all__ = ["CALIB_FIELDS", "DEFAULT_FORMAT", "FORMATS", "WireFormat", "wire_format"]
