# Type stubs of the Rust binding (crates/kinetrack-py). One section per binding file.
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

class CoreError(ValueError): ...

# --- quat.rs ---
def quat_to_scalar_last(quat: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
def quat_from_scalar_last(quat: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
def quat_enu_to_ned(quat: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
def quat_ned_to_enu(quat: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
def quat_rotate(quat: npt.ArrayLike, vec: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
def quat_from_gravity(acc: npt.ArrayLike) -> npt.NDArray[np.float64]: ...

# --- wire.rs ---
THESIS_FRAME_LEN: int
THESIS_SYNC: int
THESIS_DATA_MAX: int
THESIS_TICK_HZ: float
THESIS_DATA_FIELDS: tuple[str, ...]

def encode_thesis(ticks: npt.ArrayLike, data: npt.ArrayLike) -> bytes: ...
def decode_thesis(
    data: bytes | bytearray | memoryview, **params: Any
) -> tuple[dict[str, npt.NDArray[Any]], dict[str, int]]: ...

class ThesisDecoder:
    def __init__(self, **params: Any) -> None: ...
    def feed(self, data: bytes | bytearray | memoryview) -> dict[str, npt.NDArray[Any]]: ...
    def finish(self) -> dict[str, npt.NDArray[Any]]: ...
    def stats(self) -> dict[str, int]: ...
    def params(self) -> dict[str, Any]: ...
    def get_state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...

# --- wire_imu.rs ---
IMU_FRAME_LEN: int
IMU_DATA_FIELDS: list[str]

def encode_imu(
    time_us: npt.ArrayLike, sensor_id: npt.ArrayLike, data: npt.ArrayLike, first_seq: int = 0
) -> bytes: ...
def decode_imu(data: bytes | bytearray | memoryview) -> tuple[dict[str, npt.NDArray[Any]], dict[str, int]]: ...

class ImuDecoder:
    """Streaming decoder of the framed IMU format (docs/wire-imu.md)."""

    def __init__(self) -> None: ...
    def feed(self, data: bytes | bytearray | memoryview) -> dict[str, npt.NDArray[Any]]: ...
    def finish(self) -> dict[str, npt.NDArray[Any]]: ...
    def stats(self) -> dict[str, int]: ...
    def get_state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...

# --- orient.rs ---
class ThesisFilter:
    """The thesis attitude filter (Nelson 2005); variant "published" or "fixed" (default)."""

    def __init__(self, variant: str = "fixed", **params: Any) -> None: ...
    @property
    def variant(self) -> str: ...
    def update(
        self, time_s: float, gyr: npt.ArrayLike, acc: npt.ArrayLike
    ) -> dict[str, Any]: ...
    def run(
        self, time_s: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike
    ) -> dict[str, npt.NDArray[Any]]: ...
    def params(self) -> dict[str, Any]: ...
    def get_state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...
    def reset(self) -> None: ...

# --- orient_filters.rs ---
class _OrientationFilter:
    def run(self, time_s: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike) -> dict[str, npt.NDArray[Any]]:
        """Returns quat (N,4), gyr_bias_rad_s (N,3), rest (N,) bool, inclination_std_rad (N,)."""
    def update(self, dt_s: float, gyr_rad_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def params(self) -> dict[str, Any]: ...
    def get_state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...

class KinetrackFilter(_OrientationFilter):
    def __init__(self, **params: Any) -> None: ...

class MahonyFilter(_OrientationFilter):
    def __init__(self, *, kp_per_s: float = ..., ki_per_s2: float = ...) -> None: ...

class MadgwickFilter(_OrientationFilter):
    def __init__(self, *, beta_rad_s: float = ...) -> None: ...

def smooth_orientation(time_s: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike, **params: Any) -> dict[str, npt.NDArray[Any]]: ...
def kinetrack_filter_defaults() -> dict[str, Any]: ...
def orientation_errors(quat_est: npt.ArrayLike, quat_ref: npt.ArrayLike) -> dict[str, npt.NDArray[np.float64]]: ...
def quat_advance(quat: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, latency_s: float) -> npt.NDArray[np.float64]: ...

# --- calib.rs ---
# Device profiles cross as JSON text (kinetrack.calibrate.Profile keeps the document). Counts are
# (N, 9) integers 0..65535 in the packet's data-field order. Limits left as None take the core's
# defaults (start-up: window 5 s, gyro std ≤ 0.02 rad/s, acc std ≤ 0.1 m/s², ||a| − g| ≤ 0.5 m/s²;
# segments: window 1 s, ≥ 2 s long, gyro std ≤ 0.03 rad/s, acc std ≤ 0.1 m/s²).
def calib_profile_normalize(profile_json: str) -> str:
    """Validate (errors name the field) and return the profile with defaults filled in."""
def calib_apply(profile_json: str, counts: npt.ArrayLike) -> dict[str, Any]:
    """counts (N, 9) → {acc_m_s2 (N,3), gyr_rad_s (N,3), temp_c (N,3) per gyro axis,
    clipped (N,9) bool: ADC rail or beyond the sensor's range}."""
def calib_profile_with_acc_correction(profile_json: str, offset_m_s2: npt.ArrayLike,
                                      matrix: npt.ArrayLike) -> str:
    """Fold acc_true = matrix @ (acc − offset_m_s2) into the profile (unit-diagonal misalignment)."""
def calib_profile_with_gyro_bias(profile_json: str, bias_rad_s: npt.ArrayLike,
                                 slope_rad_s_per_c: npt.ArrayLike | None = None,
                                 curvature_rad_s_per_c2: npt.ArrayLike | None = None) -> str:
    """Remove a residual gyro bias (about gyr.temp_ref_c) measured on this profile's output."""
def calib_fit_six_position(mean_acc_m_s2: npt.ArrayLike, model: str = "auto") -> dict[str, Any]:
    """Per-pose means (K,3) m/s² → {model, offset_m_s2 (3,), matrix (3,3) upper triangular,
    residual_m_s2 (K,), residual_rms_m_s2, residual_max_m_s2, initial_rms_m_s2, condition,
    iterations, n_poses, max_condition}; model "auto" | "diagonal" (≥ 6 poses) | "full" (≥ 9)."""
def calib_fit_temperature(temp_c: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, degree: int = 1,
                          ref_c: float = 25.0) -> dict[str, Any]:
    """Rest samples temp_c (N,3), gyr_rad_s (N,3) → {degree, ref_c, bias_rad_s, slope_rad_s_per_c,
    curvature_rad_s_per_c2, residual_rms_rad_s, initial_rms_rad_s, temp_min_c, temp_max_c, n}."""
def calib_startup(time_s: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike,
                  window_s: float | None = None, gyr_std_max_rad_s: float | None = None,
                  acc_std_max_m_s2: float | None = None,
                  acc_norm_tol_m_s2: float | None = None) -> dict[str, Any]:
    """First window_s seconds → {n, window_s, gyr_mean_rad_s, gyr_std_rad_s, acc_mean_m_s2,
    acc_std_m_s2, acc_norm_m_s2, down (3,) gravity direction in the sensor frame, quat (4,),
    at_rest, reasons (list[str]), limits (dict)}."""
def calib_static_segments(time_s: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike,
                          window_s: float | None = None, min_duration_s: float | None = None,
                          gyr_std_max_rad_s: float | None = None,
                          acc_std_max_m_s2: float | None = None) -> dict[str, Any]:
    """Static segments → {start (list[int]), stop (one past the end), duration_s (K,),
    mean_acc_m_s2 (K,3), mean_gyr_rad_s (K,3), std_acc_m_s2 (K,3)}."""

# --- nav.rs ---

# --- analyse_gait.rs ---

def detect_initial_contacts(time_s: npt.ArrayLike, acc: npt.ArrayLike, gyr: npt.ArrayLike, quat: npt.ArrayLike,
                            **params: Any) -> npt.NDArray[np.int64]:
    """Initial contacts (sample indices, increasing) of a trunk / lower-back sensor; quat is
    sensor→ENU. params: cutoff_hz, min_peak_m_s2, min_prominence_m_s2, min_step_s, max_step_s,
    min_contacts_in_run (see ic_default_params())."""
def ic_default_params() -> dict[str, Any]: ...

# --- analyse_classify.rs ---
