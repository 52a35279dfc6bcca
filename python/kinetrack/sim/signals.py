"""Smooth scalar signals carried with their exact first and second time derivatives.

Every trajectory of the simulator is built from these, so angular rate and acceleration are
exact derivatives of orientation and position (no finite differences), and the ground truth is
self-consistent by construction. Building blocks are C² (the quintic smoothstep has zero first and
second derivative at both ends), so specific force is continuous everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Sig:
    """f(t), f'(t), f''(t) sampled on a common time grid (arrays of equal shape)."""

    v: np.ndarray
    d1: np.ndarray
    d2: np.ndarray

    @staticmethod
    def const(t: np.ndarray, value: float) -> Sig:
        z = np.zeros_like(t)
        return Sig(z + value, z, z.copy())

    def __add__(self, other: Sig | float) -> Sig:
        if isinstance(other, Sig):
            return Sig(self.v + other.v, self.d1 + other.d1, self.d2 + other.d2)
        return Sig(self.v + other, self.d1, self.d2)

    __radd__ = __add__

    def __neg__(self) -> Sig:
        return Sig(-self.v, -self.d1, -self.d2)

    def __sub__(self, other: Sig | float) -> Sig:
        return self + (-other)

    def __rsub__(self, other: float) -> Sig:
        return (-self) + other

    def __mul__(self, other: Sig | float) -> Sig:
        if isinstance(other, Sig):
            return Sig(
                self.v * other.v,
                self.d1 * other.v + self.v * other.d1,
                self.d2 * other.v + 2.0 * self.d1 * other.d1 + self.v * other.d2,
            )
        return Sig(self.v * other, self.d1 * other, self.d2 * other)

    __rmul__ = __mul__

    def sin(self) -> Sig:
        s, c = np.sin(self.v), np.cos(self.v)
        return Sig(s, c * self.d1, c * self.d2 - s * self.d1**2)

    def cos(self) -> Sig:
        s, c = np.sin(self.v), np.cos(self.v)
        return Sig(c, -s * self.d1, -s * self.d2 - c * self.d1**2)

    def integral(self, t: np.ndarray) -> Sig:
        """∫f dt from t[0] (value 0 there); derivatives are f and f' exactly.

        The value uses the trapezoid rule with the Euler–Maclaurin end correction, which is
        fourth-order accurate because f' is known exactly.
        """
        h = np.diff(t)
        step = 0.5 * h * (self.v[1:] + self.v[:-1]) - h**2 / 12.0 * (self.d1[1:] - self.d1[:-1])
        value = np.concatenate([[0.0], np.cumsum(step)])
        return Sig(value, self.v.copy(), self.d1.copy())


def smoothstep(t: np.ndarray, t0: float, duration_s: float) -> Sig:
    """Quintic 0→1 over [t0, t0 + duration_s]: 10u³ − 15u⁴ + 6u⁵ (C² at both ends)."""
    if duration_s <= 0:
        raise ValueError(f"smoothstep duration_s must be > 0, got {duration_s}")
    u = np.clip((t - t0) / duration_s, 0.0, 1.0)
    inside = (t > t0) & (t < t0 + duration_s)
    v = u**3 * (10.0 + u * (-15.0 + 6.0 * u))
    d1 = np.where(inside, 30.0 * u**2 * (1.0 - u) ** 2 / duration_s, 0.0)
    d2 = np.where(inside, 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / duration_s**2, 0.0)
    return Sig(v, d1, d2)


def ramp_sequence(t: np.ndarray, start_value: float, moves: list[tuple[float, float, float]]) -> Sig:
    """A level that starts at `start_value` and moves by smoothsteps.

    `moves` are (t0_s, duration_s, target_value); each move goes from the previous target to the
    new one. Moves must not overlap (each starts after the previous one ended).
    """
    out = Sig.const(t, start_value)
    level = start_value
    end_prev = -np.inf
    for t0, dur, target in moves:
        if t0 < end_prev - 1e-12:
            raise ValueError(f"ramp moves overlap: move at {t0} s starts before {end_prev} s")
        out = out + (target - level) * smoothstep(t, t0, dur)
        level = target
        end_prev = t0 + dur
    return out


def linear_phase(t: np.ndarray, t0: float, rate_rad_s: float) -> Sig:
    """θ(t) = rate·(t − t0): the phase of a steady oscillation."""
    z = np.zeros_like(t)
    return Sig(rate_rad_s * (t - t0), z + rate_rad_s, z.copy())
