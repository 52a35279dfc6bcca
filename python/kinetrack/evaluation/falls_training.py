"""Training and evaluation data of the fall detector (SisFall layout): leave-one-trial-out
self-calibration, labelled candidates (full rate and as the thesis device would have measured
them) and the stream-level evaluation of a model. The training recipes, the leave-subjects-out
evaluation and the operating point are `evaluation.falls_cv`."""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import numpy as np

from .. import _core
from ..analyse.falls import detect_falls
from ..constants import GRAVITY_M_S2 as _G

# --- training / evaluation data (SisFall layout) ------------------------------------------

MIN_CALIBRATION_POSES = 6
CALIBRATION_METHOD = "leave-one-trial-out"


def _pose_trials(stream, time_s, poses) -> np.ndarray:
    """Trial holding each static pose (-1 if it runs over a trial boundary: not one recording)."""
    if not len(poses):
        return np.zeros(0, np.int64)
    k0 = trial_of(stream, poses.start_time_s)
    k1 = trial_of(stream, poses.stop_time_s)
    return np.where(k0 == k1, k0, -1)


def calibrate_trials(stream, time_s, acc_m_s2, gyr_rad_s) -> tuple[np.ndarray, dict]:
    """The accelerometer samples (time_s on the stream's clock: the stream itself, or its
    thesis-device reduction) corrected trial by trial, each trial with a six-position fit
    (core `calib_static_segments` + `calib_fit_six_position`, the fit `kinetrack calibrate`
    does) over the static poses of the subject's OTHER trials only — like a calibration from
    other recordings of the same worn device: unsupervised, and never the trial's own data
    (so never a fall's own post-fall lying pose). A trial whose other trials hold fewer than
    MIN_CALIBRATION_POSES poses (or degenerate ones) is left as read; the report says which.

    The correction acc_true = T (acc − b) is applied by the core (`calib_correct_acc`)."""
    from ..calibrate.six_position import find_static_poses, fit_six_position

    time_s = np.asarray(time_s, np.float64)
    acc = np.asarray(acc_m_s2, np.float64)
    poses = find_static_poses(time_s, acc, gyr_rad_s)
    pose_trial = _pose_trials(stream, time_s, poses)
    usable = pose_trial >= 0
    sample_trial = trial_of(stream, time_s)
    out = acc.copy()
    fits: dict[bytes, object] = {}
    per_trial, before, after = [], [], []
    for k, name in enumerate(stream.trials):
        use = usable & (pose_trial != k)
        key = use.tobytes()
        if key not in fits:
            fit = None
            if use.sum() >= MIN_CALIBRATION_POSES:
                try:
                    fit = fit_six_position(poses.mean_acc_m_s2[use], "diagonal")
                except _core.CoreError:
                    fit = None  # the other trials' poses do not determine offset and scale
            fits[key] = fit
        fit = fits[key]
        rec = {"trial": name, "calibrated": fit is not None, "n_poses": int(use.sum())}
        own = poses.mean_acc_m_s2[usable & (pose_trial == k)]
        if fit is not None:
            rows = sample_trial == k
            out[rows] = _core.calib_correct_acc(acc[rows], fit.offset_m_s2, fit.matrix)
            rec.update(offset_m_s2=fit.offset_m_s2.tolist(), scale=np.diag(fit.matrix).tolist())
            if len(own):
                # The trial's own poses are held out of its fit: an out-of-sample check.
                before.append(np.linalg.norm(own, axis=1) - _G)
                after.append(np.linalg.norm(_core.calib_correct_acc(own, fit.offset_m_s2, fit.matrix), axis=1) - _G)
        per_trial.append(rec)
    n_cal = sum(r["calibrated"] for r in per_trial)

    def rms(parts):
        return float(np.sqrt(np.mean(np.concatenate(parts) ** 2))) if parts else None

    report = {
        "subject": stream.subject,
        "method": CALIBRATION_METHOD,
        "calibrated": n_cal > 0,
        "n_poses": int(usable.sum()),
        "trials": len(per_trial),
        "trials_calibrated": int(n_cal),
        "uncalibrated_trials": [r["trial"] for r in per_trial if not r["calibrated"]],
        "held_out_pose_rms_before_m_s2": rms(before),
        "held_out_pose_rms_after_m_s2": rms(after),
        "per_trial": per_trial,
    }
    return out, report


def self_calibrate(stream):
    """The full-rate stream with its accelerometer calibrated leave-one-trial-out
    (`calibrate_trials`); returns (stream, report). The detector's input contract is calibrated
    samples; SisFall's are the nominal count conversion, and its boards read up to 0.16 g off
    on one axis (|a| at rest 1.07 g sitting, 0.85 g lying for SA01/SA03/SA04), which shifts
    every |a| feature by the posture. If no trial can be calibrated the stream itself is
    returned (and the report says so)."""
    import dataclasses

    acc, report = calibrate_trials(stream, stream.time_s, stream.acc_m_s2, stream.gyr_rad_s)
    if not report["calibrated"]:
        return stream, report
    return dataclasses.replace(stream, acc_m_s2=acc), report


def describe_calibration(report: dict) -> str:
    """One line for the benchmark's and the training script's logs."""
    head = f"{report['subject']}: accelerometer calibrated {report['method']}"
    if not report["calibrated"]:
        why = (
            f"only {report['n_poses']} usable static poses"
            if report["n_poses"] < MIN_CALIBRATION_POSES
            else f"{report['n_poses']} static poses: without each trial's own, too few or too alike "
            f"to determine offset and scale"
        )
        return f"{report['subject']}: NOT calibrated ({why}; used as read)"
    line = f"{head}: {report['trials_calibrated']}/{report['trials']} trials, {report['n_poses']} static poses"
    if report["held_out_pose_rms_before_m_s2"] is not None:
        line += (
            f", held-out poses' ||a|-g| rms {report['held_out_pose_rms_before_m_s2']:.3f} -> "
            f"{report['held_out_pose_rms_after_m_s2']:.3f} m/s²"
        )
    return line


@dataclass
class SubjectCandidates:
    subject: str
    elderly: bool
    time_s: np.ndarray
    features: np.ndarray
    label: np.ndarray  # 1 fall impact, 0 ADL, -1 other candidate inside a fall trial (unused)
    trial_index: np.ndarray  # trial holding the candidate, -1 if none
    stream: object = field(repr=False, default=None)


def random_rotation(seed: int) -> np.ndarray:
    """A uniformly random rotation matrix (from a random unit quaternion)."""
    q = np.random.default_rng(seed).normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def reduce_stream(stream, seed: int = 0, rotation: np.ndarray | None = None, calibrate: bool = True):
    """(time_s, acc_m_s2, gyr_rad_s, calibration report) as the thesis device would have
    measured the stream as read (uncalibrated); `rotation` re-mounts the sensor first (which
    axes clip depends on the mounting). With `calibrate` the reduced samples are then
    calibrated leave-one-trial-out from the reduced stream's own static poses — what the
    thesis hardware itself would see (`calibrate_trials`); the report is None without it."""
    from ..sim import thesis_device

    acc, gyr = stream.acc_m_s2, stream.gyr_rad_s
    if rotation is not None:
        acc, gyr = acc @ rotation.T, gyr @ rotation.T
    t, a, g, _ = thesis_device.reduce(stream.time_s, acc, gyr, seed=seed)
    report = None
    if calibrate:
        a, report = calibrate_trials(stream, t, a, g)
    return t, a, g, report


def trial_of(stream, times: np.ndarray) -> np.ndarray:
    k = np.searchsorted(stream.start_s, times, side="right") - 1
    k = np.clip(k, 0, len(stream.start_s) - 1)
    inside = (times >= stream.start_s[k]) & (times < stream.end_s[k])
    return np.where(inside, k, -1)


VARIANTS = ("full", "thesis", "thesis-remounted")


def subject_candidates(
    stream, as_thesis_device: bool = False, seed: int = 0, remount: bool = False, calibrated=None
) -> SubjectCandidates:
    """Candidates of one subject's concatenated stream (`stream` as read; `calibrated`: its
    full-rate `self_calibrate`d version, computed if not given), labelled: in each fall trial the impact
    is the candidate with the largest full-fidelity peak (on thesis-device data: the candidate
    nearest that instant); the other candidates of a fall trial are left out (a stumble before
    the fall is neither a fall nor an ADL); every candidate in an ADL trial is negative.
    `remount`: the thesis-device reduction of the stream turned to a random mounting (training
    augmentation: clipping at ±1.7 g per axis makes the clipped |a| depend on the mounting)."""
    if calibrated is None:
        calibrated = self_calibrate(stream)[0]
    # The impact is found on the uncapped peak; the features keep the detector's own cap.
    stream, raw = calibrated, stream
    full = detect_falls(stream.time_s, stream.acc_m_s2, stream.gyr_rad_s, model=None, acc_cap_m_s2=1e9)
    k_full = trial_of(stream, full.candidate_time_s)
    is_fall = stream.is_fall
    impact_t = {}
    for k in np.flatnonzero(is_fall):
        sel = np.flatnonzero(k_full == k)
        if len(sel):
            impact_t[k] = full.candidate_time_s[sel[np.argmax(full.candidate_features[sel, 0])]]
    if as_thesis_device:
        rot = random_rotation(zlib.crc32(stream.subject.encode()) + seed) if remount else None
        t, a, g, _ = reduce_stream(raw, seed, rot)
        res = detect_falls(t, a, g, model=None)
    else:
        res = detect_falls(stream.time_s, stream.acc_m_s2, stream.gyr_rad_s, model=None)
    k = trial_of(stream, res.candidate_time_s)
    label = np.zeros(len(k), np.int64)
    for i, (ki, ti) in enumerate(zip(k, res.candidate_time_s)):
        if ki >= 0 and is_fall[ki]:
            label[i] = -1
    for ki, ti in impact_t.items():
        sel = np.flatnonzero(k == ki)
        if len(sel):
            j = sel[np.argmin(np.abs(res.candidate_time_s[sel] - ti))]
            if abs(res.candidate_time_s[j] - ti) <= 1.5:
                label[j] = 1
    return SubjectCandidates(
        stream.subject, stream.elderly, res.candidate_time_s, res.candidate_features, label, k, stream
    )


def evaluate_stream(stream, model, as_thesis_device: bool = False, seed: int = 0, calibrated=None, **params) -> dict:
    """Run the detector over the stream (as read; calibrated leave-one-trial-out here, at full
    rate or after the thesis-device reduction; `calibrated` = the full-rate `self_calibrate`d
    stream if already at hand); score per trial: a fall trial is detected if a fall alarm's
    impact lies inside it; alarms inside ADL trials are false alarms."""
    if as_thesis_device:
        t, a_read, g, _ = reduce_stream(stream, seed, calibrate=False)
        a, calibration = calibrate_trials(stream, t, a_read, g)
    else:
        if calibrated is None:
            calibrated, calibration = self_calibrate(stream)
        else:
            calibration = None
        t, a, g = calibrated.time_s, calibrated.acc_m_s2, calibrated.gyr_rad_s
    res = detect_falls(t, a, g, model=model, **params)
    alarm_t = np.array([e["time_s"] for e in res.falls])
    k = trial_of(stream, alarm_t) if len(alarm_t) else np.zeros(0, np.int64)
    is_fall = stream.is_fall
    hit = np.zeros(len(is_fall), bool)
    hit[k[k >= 0]] = True
    adl = ~is_fall
    adl_hours = float(np.sum((stream.end_s - stream.start_s)[adl])) / 3600.0
    false_alarms = int(np.sum(adl[k[k >= 0]])) if len(k) else 0
    clip = None
    if as_thesis_device:
        from ..sim import thesis_device

        # On the samples as the part delivered them (at its rails), before calibration.
        clip = {ch: (n / len(g)).tolist() for ch, n in thesis_device.clipped_counts(a_read, g).items()}
    return {
        "falls": int(is_fall.sum()),
        "falls_detected": int(np.sum(hit & is_fall)),
        "adl_trials": int(adl.sum()),
        "adl_trials_clean": int(np.sum(adl & ~hit)),
        "false_alarms": false_alarms,
        "adl_hours": adl_hours,
        "clip_fraction": clip,
        "missed": [stream.trials[i] for i in np.flatnonzero(is_fall & ~hit)],
        "alarmed_adl": [stream.trials[i] for i in np.flatnonzero(adl & hit)],
        "false_alarm_list": [
            {
                "trial": stream.trials[ki],
                "code": stream.codes[ki],
                "time_in_trial_s": round(float(e["time_s"] - stream.start_s[ki]), 3),
                "probability": round(float(e["confidence"]), 4),
            }
            for e, ki in zip(res.falls, k)
            if ki >= 0 and adl[ki]
        ],
        "calibration": calibration,
    }


def variant_candidates(stream, calibrated=None) -> dict:
    """{(subject, variant): SubjectCandidates} for the training variants of the stream as read
    (each variant calibrated leave-one-trial-out on its own samples)."""
    if calibrated is None:
        calibrated = self_calibrate(stream)[0]
    return {
        (stream.subject, "full"): subject_candidates(stream, calibrated=calibrated),
        (stream.subject, "thesis"): subject_candidates(stream, as_thesis_device=True, calibrated=calibrated),
        (stream.subject, "thesis-remounted"): subject_candidates(
            stream, as_thesis_device=True, remount=True, calibrated=calibrated
        ),
    }
