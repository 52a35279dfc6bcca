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

def encode_imu(time_us: npt.ArrayLike, sensor_id: npt.ArrayLike, data: npt.ArrayLike, first_seq: int = 0) -> bytes: ...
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
    def update(self, time_s: float, acc_m_s2: npt.ArrayLike, gyr_rad_s: npt.ArrayLike) -> dict[str, Any]: ...
    def run(
        self, time_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike, gyr_rad_s: npt.ArrayLike
    ) -> dict[str, npt.NDArray[Any]]: ...
    def params(self) -> dict[str, Any]: ...
    def get_state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...
    def reset(self) -> None: ...

# --- orient_filters.rs ---
class _OrientationFilter:
    def run(
        self, time_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike, gyr_rad_s: npt.ArrayLike
    ) -> dict[str, npt.NDArray[Any]]:
        """Returns quat (N,4), gyr_bias_rad_s (N,3), rest (N,) bool, inclination_std_rad (N,)."""
    def update(self, dt_s: float, acc_m_s2: npt.ArrayLike, gyr_rad_s: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def params(self) -> dict[str, Any]: ...
    def get_state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...

class KinetrackFilter(_OrientationFilter):
    def __init__(self, **params: Any) -> None: ...

class MahonyFilter(_OrientationFilter):
    def __init__(self, *, kp_per_s: float = ..., ki_per_s2: float = ...) -> None: ...

class MadgwickFilter(_OrientationFilter):
    def __init__(self, *, beta_rad_s: float = ...) -> None: ...

def smooth_orientation(
    time_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, **params: Any
) -> dict[str, npt.NDArray[Any]]: ...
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

def calib_correct_acc(acc_m_s2: npt.ArrayLike, offset_m_s2: npt.ArrayLike, matrix: npt.ArrayLike) -> np.ndarray:
    """matrix · (acc − offset) per row, for samples already in m/s² (N, 3)."""

def calib_profile_with_acc_correction(profile_json: str, offset_m_s2: npt.ArrayLike, matrix: npt.ArrayLike) -> str:
    """Fold acc_true = matrix @ (acc − offset_m_s2) into the profile (unit-diagonal misalignment)."""

def calib_profile_with_gyro_bias(
    profile_json: str,
    bias_rad_s: npt.ArrayLike,
    slope_rad_s_per_c: npt.ArrayLike | None = None,
    curvature_rad_s_per_c2: npt.ArrayLike | None = None,
) -> str:
    """Remove a residual gyro bias (about gyr.temp_ref_c) measured on this profile's output."""

def calib_fit_six_position(mean_acc_m_s2: npt.ArrayLike, model: str = "auto") -> dict[str, Any]:
    """Per-pose means (K,3) m/s² → {model, offset_m_s2 (3,), matrix (3,3) upper triangular,
    residual_m_s2 (K,), residual_rms_m_s2, residual_max_m_s2, initial_rms_m_s2, condition,
    iterations, n_poses, max_condition}; model "auto" | "diagonal" (≥ 6 poses) | "full" (≥ 9)."""

def calib_fit_temperature(
    temp_c: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, degree: int = 1, ref_c: float = 25.0
) -> dict[str, Any]:
    """Rest samples temp_c (N,3), gyr_rad_s (N,3) → {degree, ref_c, bias_rad_s, slope_rad_s_per_c,
    curvature_rad_s_per_c2, residual_rms_rad_s, initial_rms_rad_s, temp_min_c, temp_max_c, n}."""

def calib_startup(
    time_s: npt.ArrayLike,
    acc_m_s2: npt.ArrayLike,
    gyr_rad_s: npt.ArrayLike,
    window_s: float | None = None,
    gyr_std_max_rad_s: float | None = None,
    acc_std_max_m_s2: float | None = None,
    acc_norm_tol_m_s2: float | None = None,
) -> dict[str, Any]:
    """First window_s seconds → {n, window_s, gyr_mean_rad_s, gyr_std_rad_s, acc_mean_m_s2,
    acc_std_m_s2, acc_norm_m_s2, down (3,) gravity direction in the sensor frame, quat (4,),
    at_rest, reasons (list[str]), limits (dict)}."""

def calib_static_segments(
    time_s: npt.ArrayLike,
    acc_m_s2: npt.ArrayLike,
    gyr_rad_s: npt.ArrayLike,
    window_s: float | None = None,
    min_duration_s: float | None = None,
    gyr_std_max_rad_s: float | None = None,
    acc_std_max_m_s2: float | None = None,
) -> dict[str, Any]:
    """Static segments → {start (list[int]), stop (one past the end), duration_s (K,),
    mean_acc_m_s2 (K,3), mean_gyr_rad_s (K,3), std_acc_m_s2 (K,3)}."""

# --- nav.rs ---

def nav_double_integrate(
    time_s: npt.ArrayLike, quat: npt.ArrayLike, acc_m_s2: npt.ArrayLike
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The thesis baseline: (vel_m_s, pos_m) (N,3) from q ⊗ f ⊗ q* − g ẑ integrated twice."""

def nav_detect_stance(
    time_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, **params: float
) -> dict[str, np.ndarray]:
    """Adaptive SHOE zero-velocity detector → {stance (N,) bool, still (N,) bool, statistic (N,),
    threshold (N,)}. params: window_s, sigma_acc_m_s2, sigma_gyr_rad_s, context_s, alpha, floor,
    ceiling, min_stance_s."""

def nav_zupt(
    time_s: npt.ArrayLike,
    acc_m_s2: npt.ArrayLike,
    gyr_rad_s: npt.ArrayLike,
    stance: npt.ArrayLike,
    still: npt.ArrayLike,
    smooth: bool = True,
    **params: float,
) -> dict[str, np.ndarray]:
    """ZUPT/ZARU error-state filter (RTS-smoothed if smooth) → {pos_m, vel_m_s, gyr_bias_rad_s (N,3),
    quat (N,4)}. params: acc_noise_m_s2, gyr_noise_rad_s, gyr_bias_walk_rad_s, zupt_sigma_m_s,
    zaru_sigma_rad_s, init_tilt_sigma_rad, init_bias_sigma_rad_s."""

def nav_stride(
    time_s: npt.ArrayLike,
    acc_m_s2: npt.ArrayLike,
    gyr_rad_s: npt.ArrayLike,
    stance: npt.ArrayLike,
    still: npt.ArrayLike,
    **params: float | bool,
) -> dict[str, Any]:
    """Stride-wise zero-velocity integration (tilt re-levelled at each stance, velocity drift
    removed per swing, jerk-weighted) → {pos_m, vel_m_s, gyr_bias_rad_s (N,3), quat (N,4),
    unanchored_start_s, unanchored_end_s (float: before the first / after the last stance,
    integrated as still; NaN without stance)}.
    params: jerk_ref_m_s3 (0 = linear drift removal), relevel, tilt_window_s."""

def nav_foot(
    time_s: npt.ArrayLike,
    acc_m_s2: npt.ArrayLike,
    gyr_rad_s: npt.ArrayLike,
    detector: dict[str, float] | None = None,
    stride: dict[str, float | bool] | None = None,
) -> dict[str, Any]:
    """nav_detect_stance + nav_stride in one call → {stance, still (N,) bool, pos_m, vel_m_s,
    gyr_bias_rad_s (N,3), quat (N,4), unanchored_start_s, unanchored_end_s}; detector / stride:
    their parameter dicts."""

class StrideIntegrator:
    """Streaming nav_stride: push returns the samples of each segment it closes (at a stance
    after 30 s), finish the rest; resuming from get_state equals running straight through. Each
    chunk gets nav_stride's input checks; a push that raises leaves the state unchanged."""
    def __init__(self, **params: float | bool) -> None: ...
    def push(
        self,
        time_s: npt.ArrayLike,
        acc_m_s2: npt.ArrayLike,
        gyr_rad_s: npt.ArrayLike,
        stance: npt.ArrayLike,
        still: npt.ArrayLike,
    ) -> dict[str, np.ndarray]: ...
    def finish(self) -> dict[str, np.ndarray]: ...
    def get_params(self) -> dict[str, Any]: ...
    def get_state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...

class ZuptFilter:
    """Streaming ZUPT filter levelled from acc0_m_s2 (a still sample), starting at the origin."""
    def __init__(self, acc0_m_s2: npt.ArrayLike, gyr_bias_rad_s: npt.ArrayLike, **params: float) -> None: ...
    def update_batch(
        self,
        time_s: npt.ArrayLike,
        acc_m_s2: npt.ArrayLike,
        gyr_rad_s: npt.ArrayLike,
        stance: npt.ArrayLike,
        still: npt.ArrayLike,
    ) -> dict[str, np.ndarray]: ...
    def get_params(self) -> dict[str, float]: ...
    def get_state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...

def nav_dominant_direction_rate(
    time_s: npt.ArrayLike,
    pos_m: npt.ArrayLike,
    anchor_s: npt.ArrayLike,
    max_deviation_rad: float = 0.26,
    min_stride_m: float = 0.3,
    min_votes: int = 5,
) -> float | None: ...
def nav_rotate_track(
    time_s: npt.ArrayLike, pos_m: npt.ArrayLike, t0_s: float, rate_rad_s: float
) -> npt.NDArray[np.float64]: ...
def nav_close_loop(
    time_s: npt.ArrayLike, pos_m: npt.ArrayLike, max_rate_rad_s: float = 0.05
) -> tuple[float, npt.NDArray[np.float64]]: ...

# --- nav_pdr.rs ---

def nav_step_heading(
    time_s: npt.ArrayLike,
    quat: npt.ArrayLike,
    acc_m_s2: npt.ArrayLike,
    ic_time_s: npt.ArrayLike,
    **params: float | None,
) -> dict[str, Any]:
    """Step-and-heading → {step_start_s, step_end_s, step_length_m, heading_rad, excursion_m (K,),
    n_samples (K,) int, clipped (K,) bool, skipped_pauses, skipped_short (int), pos_m (N,3)}.
    params: sensor_height_m, k_factor, highpass_hz, max_step_s, min_step_s, forward_x/y/z,
    acc_range_m_s2 (None: unknown, no clipping flags)."""

def pdr_default_params() -> dict[str, Any]: ...

# --- analyse_gait.rs ---

def detect_initial_contacts(
    time_s: npt.ArrayLike, acc: npt.ArrayLike, gyr: npt.ArrayLike, quat: npt.ArrayLike, **params: Any
) -> npt.NDArray[np.int64]:
    """Initial contacts (sample indices, increasing) of a trunk / lower-back sensor; quat is
    sensor→ENU. params: cutoff_hz, min_peak_m_s2, min_prominence_m_s2, min_step_s, max_step_s,
    min_contacts_in_run (see ic_default_params())."""

def ic_default_params() -> dict[str, Any]: ...
def walking_bouts(ic_time_s: npt.ArrayLike, **params: Any) -> dict[str, np.ndarray]:
    """Mobilise-D walking bouts (max_break_s=3, min_strides=4): columns first_ic, last_ic,
    n_steps, n_strides, start_s, end_s, duration_s, cadence_spm (mean over strides of
    120 / stride duration, the Mobilise-D / INDIP definition), step/stride_time_mean_s,
    step/stride_time_cv_pct, step_time_asymmetry_pct."""

def bout_lengths(
    bout_start_s: npt.ArrayLike,
    bout_end_s: npt.ArrayLike,
    step_start_s: npt.ArrayLike,
    step_end_s: npt.ArrayLike,
    step_length_m: npt.ArrayLike,
    step_clipped: npt.ArrayLike,
) -> dict[str, np.ndarray]:
    """Per bout: distance_m (sum of the lengths of the steps inside it; NaN without any),
    walking_speed_m_s = distance / duration, stride_length_m = 2 × mean step length,
    n_length_steps, n_clipped_steps (steps at the accelerometer's range)."""

def detect_turns(
    time_s: npt.ArrayLike, gyr: npt.ArrayLike, quat: npt.ArrayLike, **params: Any
) -> dict[str, np.ndarray]:
    """Turns (El-Gohary / Mobilise-D) from the yaw rate about the vertical; quat is sensor→ENU.
    Columns start_s, end_s, duration_s, angle_deg (signed, + counter-clockwise), peak_rate_deg_s.
    params: cutoff_hz 0.5, min_peak_rate_deg_s 15, bound_rate_deg_s 5, min_gap_s 0.05,
    min_duration_s 0.5, max_duration_s 10, min_angle_deg 45."""

def turns_per_bout(
    turn_start_s: npt.ArrayLike,
    turn_end_s: npt.ArrayLike,
    turn_angle_deg: npt.ArrayLike,
    bout_start_s: npt.ArrayLike,
    bout_end_s: npt.ArrayLike,
) -> dict[str, np.ndarray]:
    """Per bout (a turn belongs to the bout holding its midpoint): n_turns, turn_duration_mean_s,
    turn_angle_mean_deg (|angle|, NaN without turns). NaN times or angles, or a turn or bout
    ending before it starts, are a CoreError naming it."""

def classify_posture(time_s: npt.ArrayLike, acc: npt.ArrayLike, **params: Any) -> dict[str, np.ndarray]:
    """Per epoch: index, posture (0 lying, 1 sitting, 2 standing, 3 upright_moving),
    inclination_deg, acc_std_m_s2, n_samples. params: epoch_s, upright_axis, lying_deg,
    sitting_deg, moving_acc_std_m_s2, min_posture_s."""

def postural_transitions(
    index: npt.ArrayLike, posture: npt.ArrayLike, **params: Any
) -> tuple[npt.NDArray[np.int64], dict[str, np.ndarray]]:
    """(smoothed posture with 4 = transition, {start_s, end_s, from, to})."""

def refine_transitions(
    fine_start_s: npt.ArrayLike,
    fine_inclination_deg: npt.ArrayLike,
    fine_epoch_s: float,
    transitions: dict[str, np.ndarray],
    **params: Any,
) -> dict[str, np.ndarray]:
    """Transitions timed on a fine inclination series; params search_s, level_s, guard_s, band_deg.
    from/to must be stable postures 0 lying, 1 sitting, 2 standing (else a CoreError)."""

def enmo_epochs(time_s: npt.ArrayLike, acc: npt.ArrayLike, epoch_s: float = 5.0) -> dict[str, np.ndarray]: ...
def intensity_bands(enmo_mg: npt.ArrayLike, cut_points_mg: npt.ArrayLike) -> npt.NDArray[np.int64]: ...
def least_most_active(values: npt.ArrayLike, window: int) -> dict[str, float] | None: ...
def condition_bouts(
    flags: npt.ArrayLike, epoch_s: float, min_s: float, min_fraction: float
) -> npt.NDArray[np.int64]: ...

class NonwearAccumulator:
    """Non-wear block statistics gathered chunk by chunk; params block_s 900, window_blocks 4,
    std_max_mg 13, range_max_mg 50, min_still_axes 2. State: the blocks so far (a JSON-able
    dict index, n, sum, sum_sq, min, max)."""
    def __init__(self, **params: Any) -> None: ...
    def add(self, time_s: npt.ArrayLike, acc: npt.ArrayLike) -> None: ...
    def result(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]: ...
    def params(self) -> dict[str, Any]: ...
    def get_state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...

class ChangeDetector:
    def __init__(self, **params: Any) -> None: ...
    def run(self, values: npt.ArrayLike) -> dict[str, np.ndarray]: ...
    def get_state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...
    def params(self) -> dict[str, Any]: ...

# --- analyse_classify.rs ---
class TreeModel:
    """Tree-ensemble classifier from its JSON weight file's text (kinetrack-tree-ensemble)."""
    def __init__(self, json_text: str) -> None: ...
    @property
    def feature_names(self) -> list[str]: ...
    @property
    def classes(self) -> list[int]: ...
    @property
    def n_trees(self) -> int: ...
    @property
    def metadata(self) -> dict[str, Any]: ...
    def predict_proba(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """(M, K) features → (M, C) class probabilities (mean of leaf distributions)."""

class FallDetector:
    """Streaming fall detector; without a model it only reports candidates. params:
    trigger_m_s2, peak_search_s, refractory_s, pre_s, post_s, acc_cap_m_s2, high_acc_m_s2,
    max_dt_s, alarm_probability, long_lie_s, lying_angle_rad, upright_angle_rad, gravity_tau_s,
    walking_std_min_m_s2, walking_std_max_m_s2, walking_min_s, activity_tau_s, upright_tau_s,
    free_fall_fraction, end_window_s, horizontal_angle_rad, rest_gyr_rad_s, rest_acc_m_s2,
    rest_min_s. The model reads any subset of feature_names(), by name."""
    def __init__(self, model: TreeModel | None = None, **params: float) -> None: ...
    @staticmethod
    def feature_names() -> list[str]: ...
    def run(self, time_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike, gyr_rad_s: npt.ArrayLike) -> dict[str, Any]:
        """→ {candidate_time_s (M,), candidate_features (M, 15), candidate_probability (M,) (NaN
        without a model), events: [{kind: "fall"|"long_lie", time_s, decided_s, confidence}]}."""
    def params(self) -> dict[str, Any]: ...
    def get_state(self) -> dict[str, Any]: ...
    def set_state(self, state: dict[str, Any]) -> None: ...

def activity_windows(
    time_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, **params: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(centre_s (W,), features (W, 43), columns activity_feature_names()). params:
    walking_std_min_m_s2, walking_std_max_m_s2, walking_steady_max_rad, window_s, step_s,
    context_s, long_window_s, long_context_s, still_std_max_m_s2, still_run_min_windows, half_s,
    smooth_windows, viterbi (bool), activity_mean_s, transition_min_s, transition_mean_s,
    emission_floor, max_dt_s (activity_default_params())."""

def classify_activity(
    time_s: npt.ArrayLike, acc_m_s2: npt.ArrayLike, gyr_rad_s: npt.ArrayLike, model: TreeModel, **params: float
) -> dict[str, Any]:
    """→ {label (N,) int64 HAPT code, centre_s (W,), probability (W, C) (window probabilities
    averaged over ±smooth_windows), classes list[int]}. Labels: the most probable window
    sequence under the postural-transition physics (viterbi=True, default) or the argmax of the
    averaged probabilities; each sample takes its nearest window's label."""

def decode_activity(
    time_s: npt.ArrayLike, centre_s: npt.ArrayLike, probability: npt.ArrayLike, classes: list[int], **params: float
) -> dict[str, Any]:
    """classify_activity's decoding step alone, from window probabilities (W, C) at centres (W,):
    the same dict."""

def activity_feature_names() -> list[str]: ...
def activity_names() -> list[str]: ...
def activity_default_params() -> dict[str, Any]: ...
