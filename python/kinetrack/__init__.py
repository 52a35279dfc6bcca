"""kinetrack: wearable inertial sensing for patient monitoring.

Conventions: SI units; quaternions Hamilton scalar-first [w, x, y, z] mapping sensor to earth;
earth frame ENU (z up); accelerometers report specific force (+9.81 m/s² up at rest).
"""

from __future__ import annotations

from . import _core
from .errors import DeviceError, FormatError, KinetrackError, ProfileError

__version__ = _core.__version__

__all__ = ["DeviceError", "FormatError", "KinetrackError", "ProfileError", "__version__"]
