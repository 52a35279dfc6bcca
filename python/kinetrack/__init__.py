"""kinetrack: wearable inertial sensing for patient monitoring.

    import kinetrack as kt
    rec = kt.read("REC")                     # a recording: rec.meta, rec.to_pandas()
    tracks = kt.process("REC")               # orientation, position, "down" per sample
    rep = kt.report("REC", "OUT")            # daily tables, alerts, report.html
    s = kt.Session("modern-imu", kt.SessionSettings(placement="lower_back"))  # streaming

Conventions: SI units; quaternions Hamilton scalar-first [w, x, y, z] mapping sensor to earth;
earth frame ENU (z up); accelerometers report specific force (+9.81 m/s² up at rest).
See docs/api.md.
"""

from __future__ import annotations

from typing import Any

from . import _core
from .api import Recording, process, read, report
from .errors import DeviceError, FormatError, KinetrackError, ProfileError

__version__ = _core.__version__

__all__ = [
    "DeviceError",
    "FormatError",
    "KinetrackError",
    "ProfileError",
    "Recording",
    "Session",
    "SessionSettings",
    "__version__",
    "process",
    "read",
    "report",
]


def __getattr__(name: str) -> Any:
    # The session pulls in the analysis stack: imported when first asked for.
    if name in ("Session", "SessionSettings"):
        from . import session

        return getattr(session, name)
    raise AttributeError(f"module 'kinetrack' has no attribute {name!r}")
