"""The report's clock: `kinetrack.timebase.Clock` (device seconds on the patient's local clock:
local midnights for the days, local noons for the sleep windows, wall-clock labels). Kept as
a module so the report's imports name one place."""

from __future__ import annotations

from ...timebase import DAY_S, Clock

__all__ = ["DAY_S", "Clock"]
