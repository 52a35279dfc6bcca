"""Drift-compensated navigation of a whole recording in bounded memory (`process --navigation`).

The navigation methods (`estimate.position.estimate_position`: ZUPT for a foot, step-and-heading
for the trunk) work on arrays. A recording is streamed instead: samples are buffered up to
`max_segment_s`, and the buffer is cut in the middle of its last stretch at rest of at least
`min_rest_s` that starts after the buffer's first `max_segment_s / HARD_LIMIT` — where a foot is in stance and the trunk takes no step, so no stride is split. Rest
is the core's rest flag, the one the recording's orientation filter reports with each sample
(`Tracks.rest`, from `crate::rest` / the kinetrack filter's rest detector), so the cut and the
filter agree on what rest is. Each
segment goes through `estimate_position`; the samples after the cut start the next one. Only
when a buffer reaches `max_segment_s × HARD_LIMIT` without any rest is it cut where it is (counted
in the QC as `cuts_in_motion`). Memory is one segment's, whatever the recording's length.

The segments' summaries are joined: steps and distance walked add up; the end position chains,
each segment's track continuing from the previous one's end, turned by the difference between
the orientation's heading at the end of the previous segment and at the start of this one (the
sensor is at rest across the cut, so its heading did not change)."""

from __future__ import annotations

from typing import Any

import numpy as np

HARD_LIMIT = 2.0  # a buffer without rest is cut at this multiple of max_segment_s


def _yaw(q: np.ndarray) -> float:
    """Heading (rotation about earth z) of a scalar-first sensor→earth quaternion."""
    w, x, y, z = (float(v) for v in q)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index pairs of the True runs of `mask`."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    d = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(d[::2].tolist(), d[1::2].tolist()))


class SegmentedNavigation:
    """Feed calibrated blocks with their rest flags in time order (`add`), then `finish()` for the navigation QC
    (the same fields `estimate_position` gives, joined over the segments, plus `segments`,
    `cuts_in_motion`, `distance_walked_m` and `final_pos_m`)."""

    def __init__(
        self,
        placement: str | None,
        *,
        sensor_height_m: float | None = None,
        acc_range_m_s2: float | None = None,
        gyr_range_rad_s: float | None = None,
        max_segment_s: float = 600.0,
        min_rest_s: float = 1.0,
    ) -> None:
        if not (np.isfinite(max_segment_s) and max_segment_s > 0 and np.isfinite(min_rest_s) and min_rest_s > 0):
            raise ValueError("max_segment_s and min_rest_s must be finite and > 0")
        self.placement = placement
        self.kw = dict(sensor_height_m=sensor_height_m, acc_range_m_s2=acc_range_m_s2, gyr_range_rad_s=gyr_range_rad_s)
        self.max_segment_s = float(max_segment_s)
        self.min_rest_s = float(min_rest_s)
        self._buf: list[tuple[np.ndarray, ...]] = []
        self._qcs: list[dict[str, Any]] = []
        self._lengths: list[int] = []
        self._distance_m = 0.0
        self._end = np.zeros(3)
        self._end_yaw: float | None = None
        self._cuts_in_motion = 0
        self._failed: str | None = None
        self.peak_samples = 0  # the most samples ever buffered (the memory bound, in the QC)

    def add(self, time_s, acc_m_s2, gyr_rad_s, rest) -> None:
        """One block of calibrated samples and the orientation filter's rest flag of each
        (`Tracks.rest` of the same samples)."""
        t = np.asarray(time_s, np.float64)
        if not len(t):
            return
        rest = np.asarray(rest, bool)
        if rest.shape != t.shape:
            raise ValueError(f"rest flags {rest.shape} do not match the {t.shape} samples")
        self._buf.append((t, np.asarray(acc_m_s2, np.float64), np.asarray(gyr_rad_s, np.float64), rest))
        self.peak_samples = max(self.peak_samples, sum(len(p[0]) for p in self._buf))
        while self._buf and self._buf[-1][0][-1] - self._buf[0][0][0] >= self.max_segment_s:
            if not self._cut():
                break

    def _joined(self) -> tuple[np.ndarray, ...]:
        parts = self._buf
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(4))

    def _cut(self) -> bool:
        """Run the buffer up to its last rest stretch as a segment; False when there is none
        yet (and the buffer is under the hard limit)."""
        t, a, g, r = self._joined()
        rate_hz = (len(t) - 1) / max(t[-1] - t[0], 1e-9)
        need = max(2, int(round(self.min_rest_s * rate_hz)))
        # Only rests in the buffer's second half: a segment is then at least max_segment_s /
        # HARD_LIMIT long (each cut costs the heading chaining a little), and the rest the buffer
        # starts in (the one of the previous cut, or the filter's hold at the recording's start)
        # is never cut again.
        first = t[0] + self.max_segment_s / HARD_LIMIT
        runs = [(s, e) for s, e in _runs(r) if e - s >= need and t[s] >= first]
        if runs:
            s, e = runs[-1]
            at = (s + e) // 2
        elif t[-1] - t[0] >= self.max_segment_s * HARD_LIMIT:
            at = int(np.searchsorted(t, t[0] + self.max_segment_s))
            self._cuts_in_motion += 1
        else:
            self._buf = [(t, a, g, r)]
            return False
        self._segment(t[:at], a[:at], g[:at])
        self._buf = [(t[at:], a[at:], g[at:], r[at:])] if at < len(t) else []
        return True

    def _segment(self, t, a, g) -> None:
        from .position import estimate_position

        if len(t) < 2 or self._failed is not None:
            return
        try:
            res = estimate_position(t, a, g, self.placement, **self.kw)
        except ValueError as e:  # CoreError and KinetrackError: bad input for navigation, not a crash
            self._failed = str(e)
            return
        qc = dict(res.qc)
        self._qcs.append(qc)
        self._lengths.append(len(t))
        if not (res.ok or qc["status"] == "baseline-only"):
            return
        pos = np.asarray(res.pos_m, np.float64)
        finite = np.isfinite(pos).all(axis=1)
        if not finite.any():
            return
        pos = pos[finite]
        self._distance_m += float(np.sum(np.linalg.norm(np.diff(pos[:, :2], axis=0), axis=1)))
        turn = 0.0
        if res.quat is not None:
            quat = np.asarray(res.quat)
            if self._end_yaw is not None:
                turn = self._end_yaw - _yaw(quat[0])
            self._end_yaw = _yaw(quat[-1]) + turn
        c, s = np.cos(turn), np.sin(turn)
        d = pos[-1] - pos[0]
        self._end = self._end + np.array([c * d[0] - s * d[1], s * d[0] + c * d[1], d[2]])

    def finish(self) -> dict[str, Any]:
        if self._buf:
            t, a, g, _ = self._joined()
            self._buf = []
            self._segment(t, a, g)
        if self._failed is not None:
            return {"status": "failed", "messages": [self._failed]}
        if not self._qcs:
            return {"status": "failed", "messages": ["no samples to navigate"]}
        return self._joined_qc()

    def _joined_qc(self) -> dict[str, Any]:
        qcs, n = self._qcs, np.asarray(self._lengths, float)
        statuses = [q["status"] for q in qcs]
        status = next((s for s in ("ok", "baseline-only") if s in statuses), statuses[0])
        qc: dict[str, Any] = {"method": qcs[0]["method"], "placement": qcs[0]["placement"], "status": status}
        messages: list[str] = []
        for q in qcs:
            for m in q.get("messages", []):
                quiet = status == "ok" and ("no steps found" in m or "no stance phase" in m)
                if m not in messages and not quiet:
                    messages.append(m)
        qc["messages"] = messages
        for key in ("steps", "steps_clipped", "contact_gaps_taken_as_pauses"):
            if any(key in q for q in qcs):
                qc[key] = int(sum(q.get(key, 0) for q in qcs))
        if "steps_from" in qcs[0]:
            qc["steps_from"] = qcs[0]["steps_from"]
        if any("median_samples_per_step" in q for q in qcs):
            w = np.array([q.get("steps", 0) for q in qcs], float)
            m = np.array([q.get("median_samples_per_step", 0.0) for q in qcs], float)
            qc["median_samples_per_step"] = float(np.sum(w * m) / w.sum()) if w.sum() else 0.0
        if any("stance_fraction" in q for q in qcs):
            qc["stance_fraction"] = float(np.sum(n * [q.get("stance_fraction", 0.0) for q in qcs]) / n.sum())
        for key, q in (("unanchored_start_s", qcs[0]), ("unanchored_end_s", qcs[-1])):
            if key in q:
                qc[key] = q[key]
        qc["segments"] = len(qcs)
        qc["max_segment_s"] = self.max_segment_s
        qc["cuts_in_motion"] = self._cuts_in_motion
        qc["peak_segment_samples"] = self.peak_samples
        if status in ("ok", "baseline-only"):
            qc["distance_walked_m"] = self._distance_m
            qc["final_pos_m"] = [float(v) for v in self._end]
        return qc
