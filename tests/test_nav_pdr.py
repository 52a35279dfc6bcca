"""Step-and-heading against closed forms: a trunk bouncing with a known excursion per step,
heading from the orientation."""

from __future__ import annotations

import numpy as np
import pytest

from kinetrack import _core

G = 9.80665


def bouncing_walk(yaw_rad=0.0, step_s=0.55, amp_m=0.02, n_steps=16, rate_hz=400.0):
    t = np.arange(0, n_steps * step_s, 1 / rate_hz)
    w = 2 * np.pi / step_s
    a_up = -amp_m * w * w * np.sin(w * t)  # z = A sin(ωt): excursion 2A per step
    # Sensor frame x up, y right, z forward (Mobilise-D); yaw turns the walking direction.
    q_up = np.array([np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0])  # sensor z → earth x... (rotate about y)
    qz = np.array([np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2)])
    q = _core.quat_mul(qz[None], q_up[None])[0] if hasattr(_core, "quat_mul") else _mul(qz, q_up)
    quat = np.tile(q, (len(t), 1))
    acc_earth = np.column_stack([np.zeros_like(t), np.zeros_like(t), a_up + G])
    conj = quat * [1, -1, -1, -1]
    acc = _core.quat_rotate(conj, acc_earth)
    ic = np.arange(n_steps + 1) * step_s
    return t, quat, acc, ic[ic <= t[-1]]


def _mul(a, b):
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


def test_step_length_is_the_pendulum_formula_of_the_true_excursion():
    t, quat, acc, ic = bouncing_walk()
    out = _core.nav_step_heading(t, quat, acc, ic, sensor_height_m=0.95, k_factor=1.25)
    h = 0.04
    expected = 1.25 * 2 * np.sqrt(2 * 0.95 * h - h * h)
    # Interior steps: the 1 Hz high-pass on the velocity (as Mobilise-D) passes a 1.8 Hz bounce
    # at 99 %; the first and last two steps carry the filter's edge transient.
    np.testing.assert_allclose(out["excursion_m"][2:-2], h, rtol=0.02)
    np.testing.assert_allclose(out["step_length_m"][2:-2], expected, rtol=0.02)
    # Track: straight, total distance = sum of step lengths.
    assert np.linalg.norm(out["pos_m"][-1, :2]) == pytest.approx(out["step_length_m"].sum(), rel=1e-9)


@pytest.mark.parametrize("yaw_deg", [0.0, 90.0, -135.0])
def test_heading_follows_the_sensor_forward_axis(yaw_deg):
    t, quat, acc, ic = bouncing_walk(yaw_rad=np.deg2rad(yaw_deg))
    out = _core.nav_step_heading(t, quat, acc, ic, sensor_height_m=0.95)
    d = out["pos_m"][-1, :2]
    # Sensor z (forward) rotated by q_up points along earth −x... the walking direction is the
    # forward axis's horizontal projection, whatever it is, turned by the yaw.
    base = _core.quat_rotate(quat[:1], np.array([[0.0, 0.0, 1.0]]))[0, :2]
    ang = np.arctan2(d[1], d[0]) - np.arctan2(base[1], base[0])
    assert abs(np.angle(np.exp(1j * ang))) < 1e-6
    np.testing.assert_allclose(out["heading_rad"], np.arctan2(base[1], base[0]), atol=1e-9)


def test_pauses_are_not_steps_and_bad_input_is_named():
    t, quat, acc, ic = bouncing_walk()
    close = np.sort(np.append(ic, ic[3] + 1e-3))  # two contacts 1 ms apart: not two steps
    out = _core.nav_step_heading(t, quat, acc, close, sensor_height_m=0.95)
    assert len(out["step_length_m"]) == len(ic) - 1
    paused = np.delete(ic, [5, 6])  # 1.65 s without a contact: a pause, not a step
    out = _core.nav_step_heading(t, quat, acc, paused, sensor_height_m=0.95)
    assert len(out["step_length_m"]) == len(ic) - 1 - 3
    with pytest.raises(_core.CoreError, match="strictly increasing"):
        _core.nav_step_heading(t, quat, acc, ic[::-1].copy(), sensor_height_m=0.95)
    with pytest.raises(_core.CoreError, match="mm instead of m"):
        _core.nav_step_heading(t, quat, acc, ic, sensor_height_m=950.0)


def test_qc_flags_clipped_steps_and_counts_skipped_contacts():
    # Bounce peak: g + A ω² = 9.81 + 0.02 (2π / 0.55)² ≈ 12.42 m/s² on the sensor's up axis.
    t, quat, acc, ic = bouncing_walk()
    peak = np.abs(acc).max()
    out = _core.nav_step_heading(t, quat, acc, ic, sensor_height_m=0.95, acc_range_m_s2=0.99 * peak)
    # Each step is one full bounce period, so each reaches ≥ 98 % of that range.
    assert out["clipped"].all()
    assert not _core.nav_step_heading(t, quat, acc, ic, sensor_height_m=0.95, acc_range_m_s2=1.1 * peak)[
        "clipped"
    ].any()
    none = _core.nav_step_heading(t, quat, acc, ic, sensor_height_m=0.95)
    assert not none["clipped"].any()  # range unknown: no flags
    # Both contacts' samples: 0.55 s at 400 Hz + 1 (± 1 where a contact falls between samples).
    assert np.all(np.abs(none["n_samples"] - 221) <= 1)
    paused = np.delete(ic, [5, 6])
    close = np.sort(np.append(paused, paused[2] + 1e-3))
    q = _core.nav_step_heading(t, quat, acc, close, sensor_height_m=0.95)
    assert (q["skipped_pauses"], q["skipped_short"]) == (1, 1)
    with pytest.raises(_core.CoreError, match="acc_range_m_s2"):
        _core.nav_step_heading(t, quat, acc, ic, sensor_height_m=0.95, acc_range_m_s2=-1.0)


@pytest.mark.parametrize("step_s, speed_m_s", [(0.55, 1.2), (1.1, 0.6)])
def test_simulated_walk_with_turns_excursion_and_heading(step_s, speed_m_s):
    """The simulator's trunk walk (sway in pitch, roll and yaw, three turns; sensor x forward):
    the measured excursion is the true vertical motion z = −A cos φ − B cos 2φ (A = 25 mm,
    B = 5 mm at the step frequency f) after the 1 Hz zero-phase high-pass on the velocity, whose
    power gain 1 / (1 + (1 Hz / f)⁸) applies to each harmonic — at a slow 0.91 Hz step (the
    thesis's Fig. 6-1 walk) that keeps only 39 % of the true 50 mm; and each step's heading is
    the direction the trunk actually moved."""
    from kinetrack.sim import scenario

    m = scenario("walking", seed=3, walk_s=40.0, n_turns=3, rate_hz=200.0, step_period_s=step_s, speed_m_s=speed_m_s)
    ic = np.array([e["time_s"] for e in m.events if e["type"] == "step"])
    out = _core.nav_step_heading(m.time_s, m.quat, m.acc_m_s2, ic, sensor_height_m=1.0, forward_x=1.0, forward_z=0.0)
    f = 1.0 / step_s
    g1, g2 = 1 / (1 + (1 / f) ** 8), 1 / (1 + (1 / (2 * f)) ** 8)
    phase = np.linspace(0, 2 * np.pi, 10001)
    expected = np.ptp(-g1 * 0.025 * np.cos(phase) - g2 * 0.005 * np.cos(2 * phase))
    # The gait fades in and out over the first and last step.
    np.testing.assert_allclose(out["excursion_m"][2:-2], expected, rtol=0.005)
    start = np.column_stack([np.interp(out["step_start_s"], m.time_s, m.pos_m[:, i]) for i in range(2)])
    end = np.column_stack([np.interp(out["step_end_s"], m.time_s, m.pos_m[:, i]) for i in range(2)])
    moved = np.arctan2(end[:, 1] - start[:, 1], end[:, 0] - start[:, 0])
    err = np.angle(np.exp(1j * (out["heading_rad"] - moved)))
    assert np.abs(np.rad2deg(err[1:-1])).max() < 3.0  # the ±3° pelvis yaw sway, averaged over a step
