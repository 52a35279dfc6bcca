"""Ground truth of the motion scenarios: self-consistent, and shaped like the motions they name."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core
from kinetrack.errors import KinetrackError
from kinetrack.sim import LABELS, SCENARIOS, sample, scenario
from kinetrack.sim import rotation as rot

G = 9.80665

SHORT = {
    "rest": dict(duration_s=20.0),
    "four-rotations": dict(rest_s=5.0, final_rest_s=3.0),
    "walking": dict(walk_s=25.0, n_turns=2),
    "sit-stand-lie": dict(hold_s=4.0),
    "fall": dict(walk_s=6.0, lie_s=5.0),
    "foot": {},
    "patient-day": dict(day_fraction=0.002, rate_hz=4000.0),
}


@pytest.fixture(scope="module", params=sorted(SCENARIOS))
def motion(request):
    return scenario(request.param, seed=3, **SHORT[request.param])


def _qmul(a, b):  # oracle, written independently of kinetrack.sim.rotation
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _angle_between(q1, q2):
    d = np.abs(np.sum(q1 * q2, axis=-1))
    return 2.0 * np.arccos(np.clip(d, 0.0, 1.0))


def _small_angle(qa, qb):
    """Rotation angle between unit quaternions, accurate for tiny angles (no arccos)."""
    d = _qmul(qa * np.array([[1.0], [-1.0], [-1.0], [-1.0]]), qb)
    return 2.0 * np.arcsin(np.clip(np.linalg.norm(d[1:], axis=0), 0.0, 1.0))


def test_integrating_true_gyro_reproduces_true_quaternion(motion):
    # One RK4 step of q̇ = ½ q ⊗ (0, ω) from every true quaternion (ω linear between samples).
    # Rotation errors add at most linearly, so the sum of the one-step errors bounds the drift of
    # integrating the gyro over the whole scenario.
    q, w, h = motion.quat[:-1].T, motion.gyr_rad_s.T, 1.0 / motion.rate_hz
    w0, w1 = w[:, :-1], w[:, 1:]
    wm = 0.5 * (w0 + w1)

    def f(qq, ww):
        return 0.5 * _qmul(qq, np.vstack([np.zeros(ww.shape[1]), ww]))

    k1 = f(q, w0)
    k2 = f(q + 0.5 * h * k1, wm)
    k3 = f(q + 0.5 * h * k2, wm)
    k4 = f(q + h * k3, w1)
    q_next = q + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    q_next /= np.linalg.norm(q_next, axis=0)
    drift_bound = _small_angle(q_next, motion.quat[1:].T).sum()
    assert drift_bound < 2e-5, f"{motion.name}: gyro integration may drift {drift_bound:.2e} rad"


def test_integrating_free_acceleration_reproduces_velocity_and_position(motion):
    t, a, v, p = motion.time_s, motion.acc_earth_m_s2, motion.vel_m_s, motion.pos_m
    h = np.diff(t)[:, None]
    v_int = v[0] + np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * h * (a[1:] + a[:-1]), axis=0)])
    p_int = p[0] + np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * h * (v[1:] + v[:-1]), axis=0)])
    # tolerance = the oracle's own trapezoid error at the sharpest impact (fall, 60 m/s² in 0.1 s)
    assert np.max(np.abs(v_int - v)) < 5e-4, motion.name
    assert np.max(np.abs(p_int - p)) < 1e-4, motion.name


def test_specific_force_is_rotated_free_acceleration_plus_gravity(motion):
    # peer: the core's quaternion rotation (sensor → earth)
    idx = np.linspace(0, len(motion) - 1, 400).astype(int)
    f_earth = _core.quat_rotate(motion.quat[idx], motion.acc_m_s2[idx])
    np.testing.assert_allclose(f_earth, motion.acc_earth_m_s2[idx] + [0, 0, G], atol=1e-9)


def test_unit_quaternions_labels_and_start_at_rest(motion):
    np.testing.assert_allclose(np.linalg.norm(motion.quat, axis=1), 1.0, atol=1e-12)
    assert set(np.unique(motion.labels)) <= set(LABELS)
    rest_s = motion.options.get("rest_s", motion.duration_s)
    still = motion.time_s <= min(rest_s, 3.0)
    assert np.abs(motion.gyr_rad_s[still]).max() < 1e-12
    assert np.abs(motion.vel_m_s[still]).max() < 1e-12
    np.testing.assert_allclose(np.linalg.norm(motion.acc_m_s2[still], axis=1), G, atol=1e-9)
    times = [e["time_s"] for e in motion.events]
    assert times == sorted(times) and all(e["type"] for e in motion.events)


def test_rotation_helpers_match_core():
    rng = np.random.default_rng(1)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    v = rng.normal(size=(50, 3))
    np.testing.assert_allclose(rot.rotate(q, v), _core.quat_rotate(q, v), atol=1e-12)
    np.testing.assert_allclose(rot.rotate_inv(q, rot.rotate(q, v)), v, atol=1e-12)


def _inclination_deg(quat):
    """Angle between the sensor z axis (trunk up when standing) and earth up."""
    z_earth = rot.rotate(quat, np.array([0.0, 0.0, 1.0]))
    return np.degrees(np.arccos(np.clip(z_earth[..., 2], -1, 1)))


def test_rest_tilt():
    m = scenario("rest", duration_s=2.0, tilt_deg=30.0, tilt_axis=(0, 1, 0))
    assert _inclination_deg(m.quat[0]) == pytest.approx(30.0, abs=1e-9)
    np.testing.assert_allclose(m.acc_m_s2[0], [-G * np.sin(np.radians(30)), 0, G * np.cos(np.radians(30))], atol=1e-9)


def test_four_rotations_roughly_90_deg_about_different_axes_and_return():
    m = scenario("four-rotations", seed=5, rest_s=5.0, final_rest_s=2.0)
    rots = [e for e in m.events if e["type"] == "rotation"]
    assert len(rots) == 4
    for e in rots:
        assert 70.0 < abs(e["angle_deg"]) < 110.0
    axes = np.array([e["axis_sensor"] for e in rots])
    for a in axes:  # not exactly along a coordinate axis
        assert np.max(np.abs(a)) < 0.9999
    assert abs(axes[0] @ axes[1]) < 0.5 and abs(axes[1] @ axes[3]) < 0.5
    assert _angle_between(m.quat[0], m.quat[-1]) < 1e-9
    mid = m.time_s.searchsorted(rots[1]["time_s"])  # between rotations, far from the start
    assert np.degrees(_angle_between(m.quat[0], m.quat[mid])) > 45
    assert m.labels[0] == "rest" and m.labels[-1] == "rest" and "handheld" in m.labels


def test_walking_steps_sway_and_progress():
    m = scenario("walking", seed=2, walk_s=30.0, n_turns=2)
    steps = np.array([e["time_s"] for e in m.events if e["type"] == "step"])
    np.testing.assert_allclose(np.diff(steps), 1.1, atol=1e-9)
    assert len(steps) == pytest.approx(30 / 1.1, abs=1)
    walking = m.labels == "walking"
    # vertical specific force oscillates at the step frequency (mid-walk window, standing = 1 g)
    win = walking & (m.time_s > steps[2]) & (m.time_s < steps[-3])
    az = m.acc_earth_m_s2[win, 2]
    spec = np.abs(np.fft.rfft(az - az.mean()))
    freqs = np.fft.rfftfreq(len(az), 1.0 / m.rate_hz)
    assert freqs[spec.argmax()] == pytest.approx(1 / 1.1, abs=0.05)
    assert 0.5 < np.ptp(az) < 4.0  # m/s²: a fraction of a g
    incl = _inclination_deg(m.quat[walking])
    assert 0.5 < incl.max() < 15.0  # small pitch/roll sway and lean
    path = np.linalg.norm(np.diff(m.pos_m[:, :2], axis=0), axis=1).sum()
    assert path == pytest.approx(0.6 * 30, rel=0.1)
    assert np.abs(m.vel_m_s[~walking & (m.time_s > 1)]).max() < 1e-9
    turns = [e for e in m.events if e["type"] == "turn"]
    assert len(turns) == 2


def test_sit_stand_lie_trunk_angles():
    m = scenario("sit-stand-lie", seed=1, hold_s=5.0)
    incl = _inclination_deg(m.quat)
    assert incl[m.labels == "standing"].max() < 5.0
    sit = incl[m.labels == "sitting"]
    assert 15.0 < sit.min() and sit.max() < 30.0
    assert incl[m.labels == "lying"].min() > 80.0
    z = m.pos_m[:, 2]
    assert z[m.labels == "standing"].min() > 0.95 and z[m.labels == "sitting"].max() < 0.6
    order = [e["label"] for e in m.events if e["type"] == "posture"]
    assert order[0] == "standing" and "sitting" in order and "lying" in order and order[-1] == "standing"


@pytest.mark.parametrize("direction", ["forward", "sideways", "backward"])
def test_fall_impact_above_3g_then_lying_still(direction):
    m = scenario("fall", seed=4, walk_s=6.0, lie_s=5.0, direction=direction)
    impact = next(e for e in m.events if e["type"] == "impact")
    assert impact["peak_acc_m_s2"] > 3 * G
    norm = np.linalg.norm(m.acc_m_s2, axis=1)
    assert m.time_s[norm.argmax()] == pytest.approx(impact["time_s"], abs=0.06)
    lying = m.labels == "lying"
    assert lying[-1] and np.abs(m.gyr_rad_s[lying]).max() < 1e-9
    assert _inclination_deg(m.quat[-1]) > 80.0
    assert m.pos_m[-1, 2] < 0.2
    assert "walking" in m.labels and "falling" in m.labels


def test_sample_interpolates_truth_between_grid_points():
    m = scenario("walking", seed=0, walk_s=5.0)
    t = np.array([1.2345, 7.77771, 9.0])
    s = sample(m, t)
    exact = np.interp(t, m.time_s, m.pos_m[:, 0])
    np.testing.assert_allclose(s["pos_m"][:, 0], exact, atol=1e-12)
    with pytest.raises(ValueError):
        sample(m, np.array([m.duration_s + 1.0]))


def test_deterministic_and_seeded():
    a = scenario("walking", seed=7, walk_s=8.0)
    b = scenario("walking", seed=7, walk_s=8.0)
    c = scenario("walking", seed=8, walk_s=8.0)
    np.testing.assert_array_equal(a.quat, b.quat)
    assert not np.allclose(a.quat, c.quat)


def test_unknown_scenario_and_bad_options():
    with pytest.raises(KinetrackError, match="unknown scenario 'jogging'.*walking"):
        scenario("jogging")
    with pytest.raises(KinetrackError, match="walking"):
        scenario("walking", speed=3)
    with pytest.raises(KinetrackError, match="direction"):
        scenario("fall", direction="up")
