"""A pure-Python, line-by-line port of the thesis's ``process_data.m`` (Nelson 2005, App. C.3).

It is the test oracle of the Rust ``ThesisFilter(variant="published")`` and the slow side of the
filter benchmark. It is deliberately *not* written like the Rust: it keeps the MATLAB's globals,
its scalar-last quaternions ``[x, y, z, w]``, its accumulator forms of the two IIR filters
(``w_bias`` and ``lpf_accel`` hold sums scaled by ``1/(1 − k)``), its calibration counter in
``w_bias(4)`` and its helper functions (``qmult``, ``qvrot``, ``qconj``, ``qnorm``, MATLAB's
built-in ``conj``).

Only the boundary differs from the thesis:

* input is calibrated SI (time in s, gyro in rad/s, specific force in m/s²) instead of ADC counts
  — the MATLAB's count conversions are linear, so bias subtraction in rad/s is the same;
* the MATLAB's ``g`` (units of g, compared with "down" = −k) is ``−acc / 9.81``;
* quaternions are returned scalar-first; the earth frame is z-up with −k as "down", as in the
  MATLAB.

Two guards keep a float result where MATLAB would produce NaN or a complex number: the correction
is skipped when its axis is undefined (``cross(rotz, g_lpf)`` exactly zero: 0/0 in MATLAB) and
``cos_theta`` is clamped to [−1, 1] (``sqrt`` of a negative in MATLAB). Both are documented in
``docs/thesis-filter.md``; the Rust published variant has the same two guards.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# --- the MATLAB helpers, scalar-last [x, y, z, w] --------------------------------------------


def qmult(a: list[float], b: list[float]) -> list[float]:
    """Hamilton product of scalar-last quaternions."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]


def qconj(q: list[float]) -> list[float]:
    return [-q[0], -q[1], -q[2], q[3]]


def conj(x: list[float]) -> list[float]:
    """MATLAB's built-in ``conj``: complex conjugate, the identity on real numbers."""
    return list(x)


def qnorm(q: list[float]) -> list[float]:
    n = math.sqrt(sum(v * v for v in q))
    return [v / n for v in q]


def qvrot(q: list[float], v: list[float]) -> list[float]:
    """Rotate vector v by q: the vector part of ``q ⊗ (v, 0) ⊗ q*``."""
    r = qmult(qmult(q, [v[0], v[1], v[2], 0.0]), qconj(q))
    return r[:3]


def norm(v: list[float]) -> float:
    return math.sqrt(sum(x * x for x in v))


def cross(a: list[float], b: list[float]) -> list[float]:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


# --- process_data.m ---------------------------------------------------------------------------


@dataclass
class PortOutput:
    quat: np.ndarray
    gyr_bias_rad_s: np.ndarray
    rest: np.ndarray
    vel_m_s: np.ndarray
    pos_m: np.ndarray
    acc_earth_free_m_s2: np.ndarray


class ProcessData:
    """The globals of ``capture.m`` and one call of ``process_data`` per sample."""

    def __init__(
        self,
        *,
        calibration_packets: int = 1000,
        tau_rest: int = 30,
        k_bias: float = 0.9995,
        k_accel: float = 0.7,
        still_g: float = 0.01,
        rest_low_g: float = 0.98,
        rest_high_g: float = 1.01,
        g_m_s2: float = 9.81,
    ) -> None:
        self.tau_rest = tau_rest
        self.k_bias = k_bias
        self.k_accel = k_accel
        self.still_g = still_g
        self.rest_low_g = rest_low_g
        self.rest_high_g = rest_high_g
        self.g_m_s2 = g_m_s2
        self.n_cal = calibration_packets
        # capture.m: "Initialize globals"
        self.q = [0.0, 0.0, 0.0, 1.0]
        self.vel = [0.0, 0.0, 0.0]
        self.pos = [0.0, 0.0, 0.0]
        # -1 used for calibration counter (0: no calibration phase, a kinetrack option)
        self.w_bias = [0.0, 0.0, 0.0, -1.0 if calibration_packets > 0 else 0.0]
        self.t_old: float | None = None
        self.g_old = [0.0, 0.0, 0.0]
        self.lpf_accel = [0.0, 0.0, 0.0]
        self.still_count = 0

    def _to_g(self, acc_m_s2: list[float]) -> list[float]:
        # Boundary: specific force (up at rest) → the MATLAB's "down" vector in g.
        return [-a / self.g_m_s2 for a in acc_m_s2]

    def _text_acc(self, g: list[float]) -> list[float]:
        # §4.2: a = q* g q − (0, 0, −1)·9.81 (the value the velocity line meant to integrate)
        r = qvrot(qconj(self.q), g)
        return [r[0] * self.g_m_s2, r[1] * self.g_m_s2, (r[2] + 1.0) * self.g_m_s2]

    def _bias(self) -> list[float]:
        if self.w_bias[3] < 0:
            return [0.0, 0.0, 0.0]
        return [b * (1 - self.k_bias) for b in self.w_bias[:3]]

    def process(self, time_s: float, gyr_rad_s: list[float], acc_m_s2: list[float]):
        """One packet; returns (q scalar-last, bias, rest, vel, pos, acc_free)."""
        k_bias, k_accel = self.k_bias, self.k_accel
        raw_w = [gyr_rad_s[0], gyr_rad_s[1], gyr_rad_s[2], 0.0]

        # If we're in calibration mode,
        if self.w_bias[3] < 0:
            # Accumulate gyro and accel data
            self.w_bias = [b + r for b, r in zip(self.w_bias, raw_w)]
            g = self._to_g(acc_m_s2)
            self.lpf_accel = [l + x for l, x in zip(self.lpf_accel, g)]
            # Update scratch counter variable
            self.w_bias[3] = self.w_bias[3] - 1
            # If this is the last iteration,
            if self.w_bias[3] < -self.n_cal:
                # Reset counter for use
                self.w_bias[3] = 0.0
                # Build averages
                self.w_bias = [b / self.n_cal / (1 - k_bias) for b in self.w_bias]
                self.lpf_accel = [l / self.n_cal / (1 - k_accel) for l in self.lpf_accel]
            # Initialize variables (t_old = v(1), kept on every packet here: same last value)
            self.t_old = time_s
            return (list(self.q), self._bias(), False, list(self.vel), list(self.pos), self._text_acc(g))

        # Calculate time base (ticks unwrap upstream; seconds here)
        delta_t = 0.0 if self.t_old is None else time_s - self.t_old
        self.t_old = time_s

        # Condition accel data
        g = self._to_g(acc_m_s2)
        # Update low-pass filter
        self.lpf_accel = [x + l * k_accel for x, l in zip(g, self.lpf_accel)]
        g_lpf = [l * (1 - k_accel) for l in self.lpf_accel]

        # Condition gyro data
        w = [r - b * (1 - k_bias) for r, b in zip(raw_w, self.w_bias)]
        # Update bias low-pass filter
        self.w_bias = [r + b * k_bias for r, b in zip(raw_w, self.w_bias)]

        # Integrate quaternion derivative
        dq = qmult(self.q, w)
        self.q = qnorm([qi + 0.5 * di * delta_t for qi, di in zip(self.q, dq)])

        # Update still count if acceleration vector is stable
        if norm([a - b for a, b in zip(self.g_old, g)]) < self.still_g:
            self.still_count = self.still_count + 1
        else:
            self.still_count = 0
        self.g_old = g

        # Check if acceleration vector could be just gravity
        n_lpf = norm(g_lpf)
        rest = (self.rest_low_g < n_lpf) and (n_lpf < self.rest_high_g) and (self.still_count > self.tau_rest)
        if rest:
            # Construct axis for correction rotation
            rotz = qvrot(conj(self.q), [0.0, 0.0, -1.0])
            u_hat = cross(rotz, g_lpf)
            n_u = norm(u_hat)
            if n_u > 0.0:  # guard: MATLAB gives NaN here
                u_hat = [u / n_u for u in u_hat]
                # Get angle for correction rotation
                cos_theta = sum(a * b for a, b in zip(g_lpf, rotz)) / norm(rotz) / n_lpf
                cos_theta = min(1.0, max(-1.0, cos_theta))  # guard: MATLAB goes complex
                # Build correction quaternion
                s = math.sqrt((1 - cos_theta) / 2)
                q_correct = [u_hat[0] * s, u_hat[1] * s, u_hat[2] * s, math.sqrt((1 + cos_theta) / 2)]
                # Apply correction quaternion
                self.q = qmult(q_correct, self.q)
        else:
            # Update velocity estimate — as printed: only the gravity term is scaled by Δt·9.81
            r = qvrot(qconj(self.q), g_lpf)
            grav = [0.0 * delta_t * self.g_m_s2, 0.0 * delta_t * self.g_m_s2, -1.0 * delta_t * self.g_m_s2]
            self.vel = [v + a - b for v, a, b in zip(self.vel, r, grav)]

        # Update position estimate
        self.pos = [p + v * delta_t for p, v in zip(self.pos, self.vel)]
        return (list(self.q), self._bias(), rest, list(self.vel), list(self.pos), self._text_acc(g_lpf))


def run_port(
    time_s: np.ndarray,
    acc_m_s2: np.ndarray,
    gyr_rad_s: np.ndarray,
    **options: float,
) -> PortOutput:
    """Run the port over a recording; outputs in kinetrack layout (quaternions scalar-first).
    `ProcessData.process` keeps the MATLAB function's own argument order (gyro first)."""
    proc = ProcessData(**options)  # type: ignore[arg-type]
    n = len(time_s)
    quat = np.empty((n, 4))
    bias = np.empty((n, 3))
    rest = np.empty(n, dtype=bool)
    vel = np.empty((n, 3))
    pos = np.empty((n, 3))
    acc = np.empty((n, 3))
    t_list = np.asarray(time_s, dtype=float).tolist()
    g_list = np.asarray(gyr_rad_s, dtype=float).tolist()
    a_list = np.asarray(acc_m_s2, dtype=float).tolist()
    for i in range(n):
        q, b, r, v, p, a = proc.process(t_list[i], g_list[i], a_list[i])
        quat[i] = (q[3], q[0], q[1], q[2])
        bias[i] = b
        rest[i] = r
        vel[i] = v
        pos[i] = p
        acc[i] = a
    return PortOutput(quat, bias, rest, vel, pos, acc)
