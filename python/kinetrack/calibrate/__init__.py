"""kinetrack.calibrate: device profiles (counts → SI) and the procedures that fit them.

- `load_profile(name_or_path) -> Profile`; `Profile.apply(counts) -> Calibrated`
- `startup_calibration(time_s, acc_m_s2, gyr_rad_s, window_s)` → gyro bias, "down", rest test
- `six_position_calibration(profile, mean_acc | recording arrays) -> Profile`
- `temperature_calibration(profile, time_s, acc_m_s2, gyr_rad_s, temp_c) -> Profile`

All arithmetic is in the Rust core (`kinetrack._core.calib_*`); see docs/profiles.md and
docs/calibration.md.
"""

from .profile import Calibrated, Profile, builtin_profiles, load_profile
from .six_position import SixPositionResult, StaticPoses, find_static_poses, fit_six_position, six_position_calibration
from .startup import CalibrationWarning, StartupResult, startup_calibration
from .temperature import TemperatureResult, fit_temperature, temperature_calibration

__all__ = [
    "Calibrated",
    "CalibrationWarning",
    "Profile",
    "SixPositionResult",
    "StartupResult",
    "StaticPoses",
    "TemperatureResult",
    "builtin_profiles",
    "find_static_poses",
    "fit_six_position",
    "fit_temperature",
    "load_profile",
    "six_position_calibration",
    "startup_calibration",
    "temperature_calibration",
]
