//! Tick unwrapping and loss accounting from the device's 512 Hz counter.
//!
//! The counter is 16 bits, so consecutive ticks are compared modulo 2^16: a step is always read
//! forward (0..65535 ticks). A device never steps back, so a "backwards" tick is read as a long
//! step; the format cannot tell the two apart (see docs/wire-thesis.md).
//!
//! A gap is an interval clearly longer than the recent typical one: longer than `gap_factor`
//! times the typical interval, the mean of the last `TICK_HISTORY` non-zero intervals that are
//! not gaps by their own median. The median ignores the odd gap and follows a device whose rate
//! drifts (the thesis ADC's conversion time depends on the input level); the mean undoes the
//! counter's quantisation: at 200 Hz the intervals are 2 or 3 ticks (typical 2.56, threshold
//! 3.84 with the default 1.5), one lost frame gives 5 or 6.
//!
//! A damaged tick (undetectable by framing) would otherwise shift all later time by a full
//! wrap: its step and the next one add up to 65536 plus the true span. So a gap is held as
//! *suspect*; if the next tick sits where the frame before the gap predicts (the two steps
//! together span at most 1 + `gap_factor` typical intervals), the middle tick was an outlier:
//! time continues from the frame before it and the gap is withdrawn. For a real gap the two
//! steps span more, and even where they do not the time is the same (no wrap is involved);
//! only the counter differs. The outlier frame's own time is repaired by the decoder, which holds
//! a suspect frame back until the next one decides (`Step::outlier_between`).

use serde::{Deserialize, Serialize};

use super::DecoderStats;

/// Intervals kept for the typical interval.
pub const TICK_HISTORY: usize = 16;

/// What one tick step found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Step {
    /// Unwrapped tick of this frame.
    pub unwrapped: i64,
    /// The frame before this one was a tick outlier: the unwrapped ticks of its neighbours (the
    /// frame before it and this one). Its own time must lie strictly between them.
    pub outlier_between: Option<(i64, i64)>,
    /// The step into this frame is a suspect gap: the next frame decides whether this frame's
    /// tick is damaged, so the decoder holds it until then.
    pub suspect: bool,
}

/// Running state of the tick unwrapper and gap detector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TickState {
    /// Raw tick of the last decoded frame (None before the first).
    pub last_tick: Option<u16>,
    /// Its unwrapped value.
    pub last_unwrapped: i64,
    /// Raw and unwrapped tick of the frame before it (for the outlier test).
    pub prev_tick: u16,
    pub prev_unwrapped: i64,
    /// The step into the last frame was a gap that lost this many frames, pending the outlier
    /// test on the next frame.
    pub suspect_missing: Option<u64>,
    /// Ring buffer of the most recent non-zero intervals, ticks.
    pub history: [u32; TICK_HISTORY],
    /// Non-zero intervals seen so far (the ring's write position is this modulo its length).
    pub n_intervals: u64,
    /// Typical interval, ticks (0 until the first interval): see `typical`. Refreshed on every
    /// interval while the ring fills, then once per `TICK_HISTORY` intervals: it moves slowly
    /// and sorting per frame would cost more than decoding it.
    pub typical_ticks: f64,
}

impl Default for TickState {
    fn default() -> Self {
        TickState {
            last_tick: None,
            last_unwrapped: 0,
            prev_tick: 0,
            prev_unwrapped: 0,
            suspect_missing: None,
            history: [0; TICK_HISTORY],
            n_intervals: 0,
            typical_ticks: 0.0,
        }
    }
}

impl TickState {
    /// The unwrapped tick of the next frame; counts wraps, duplicates, gaps, missing frames and
    /// tick outliers.
    #[inline]
    pub(crate) fn step(
        &mut self,
        tick: u16,
        gap_factor: f64,
        warmup: u64,
        stats: &mut DecoderStats,
    ) -> Step {
        let Some(last) = self.last_tick else {
            self.last_tick = Some(tick);
            self.last_unwrapped = tick as i64;
            return Step {
                unwrapped: self.last_unwrapped,
                outlier_between: None,
                suspect: false,
            };
        };
        let step = tick.wrapping_sub(last);
        let unwrapped = self.last_unwrapped + step as i64;
        if let Some(missing) = self.suspect_missing.take() {
            let span = tick.wrapping_sub(self.prev_tick);
            if span > 0 && span as f64 <= (1.0 + gap_factor) * self.typical_ticks {
                stats.tick_outliers += 1;
                stats.gaps = stats.gaps.saturating_sub(1);
                stats.missing_frames = stats.missing_frames.saturating_sub(missing);
                // Continue from the frame before the outlier, as if it had not been there.
                let before = self.prev_unwrapped;
                let unwrapped = before + span as i64;
                self.last_tick = Some(self.prev_tick);
                self.last_unwrapped = before;
                return Step {
                    unwrapped: self.advance(tick, unwrapped, stats),
                    outlier_between: Some((before, unwrapped)),
                    suspect: false,
                };
            }
        }
        if step == 0 {
            stats.duplicate_ticks += 1;
        } else {
            self.interval(step as u32, gap_factor, warmup, stats);
        }
        Step {
            unwrapped: self.advance(tick, unwrapped, stats),
            outlier_between: None,
            suspect: self.suspect_missing.is_some(),
        }
    }

    /// End of input: a gap still awaiting its outlier test stays a gap.
    pub(crate) fn settle(&mut self) {
        self.suspect_missing = None;
    }

    #[inline]
    fn advance(&mut self, tick: u16, unwrapped: i64, stats: &mut DecoderStats) -> i64 {
        self.prev_tick = self.last_tick.unwrap_or(tick);
        self.prev_unwrapped = self.last_unwrapped;
        self.last_tick = Some(tick);
        self.last_unwrapped = unwrapped;
        // Unwrapped ticks start at the first raw tick (< 2^16), so whole 2^16 are the wraps.
        stats.tick_wraps = (unwrapped >> 16) as u64;
        unwrapped
    }

    #[inline]
    fn interval(&mut self, step: u32, gap_factor: f64, warmup: u64, stats: &mut DecoderStats) {
        // Multiply, not divide, on the per-frame path; the ratio is only needed for a gap.
        let typical = self.typical_ticks;
        if self.n_intervals >= warmup && typical > 0.0 && step as f64 > gap_factor * typical {
            stats.gaps += 1;
            // A gap of k typical intervals lost k − 1 frames; at least one by definition.
            let ratio = step as f64 / typical;
            let missing = (ratio.round() as u64).saturating_sub(1).max(1);
            stats.missing_frames += missing;
            self.suspect_missing = Some(missing);
        }
        let slot = (self.n_intervals % TICK_HISTORY as u64) as usize;
        self.history[slot] = step;
        self.n_intervals += 1;
        if self.n_intervals <= TICK_HISTORY as u64 || slot == TICK_HISTORY - 1 {
            self.typical_ticks = self.typical(gap_factor);
        }
    }

    /// Mean of the ring's intervals that are not gaps by its own median. The median rejects
    /// gaps; the mean of the rest undoes the counter's quantisation (2.56 ticks at 200 Hz rather
    /// than 2 or 3), which the lost-frame estimate needs.
    fn typical(&self, gap_factor: f64) -> f64 {
        let n = (self.n_intervals as usize).min(TICK_HISTORY);
        let mut sorted = [0u32; TICK_HISTORY];
        sorted[..n].copy_from_slice(&self.history[..n]);
        let s = &mut sorted[..n];
        s.sort_unstable();
        let median = if n % 2 == 1 {
            s[n / 2] as f64
        } else {
            (s[n / 2 - 1] as f64 + s[n / 2] as f64) / 2.0
        };
        let (sum, count) = s
            .iter()
            .filter(|&&v| v as f64 <= gap_factor * median)
            .fold((0.0, 0u32), |(a, c), &v| (a + v as f64, c + 1));
        sum / count as f64
    }

    pub(crate) fn validate(&self) -> crate::Result<()> {
        if !(self.typical_ticks.is_finite() && self.typical_ticks >= 0.0) {
            return Err(crate::Error::state(format!(
                "thesis decoder state: typical_ticks is {}, must be finite and ≥ 0",
                self.typical_ticks
            )));
        }
        if self.last_unwrapped < 0 || self.prev_unwrapped < 0 {
            return Err(crate::Error::state(
                "thesis decoder state: unwrapped ticks must be ≥ 0",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(ticks: &[u16]) -> (Vec<i64>, DecoderStats) {
        let mut st = TickState::default();
        let mut stats = DecoderStats::default();
        let out = ticks
            .iter()
            .map(|&t| st.step(t, 1.5, 4, &mut stats).unwrapped)
            .collect();
        (out, stats)
    }

    #[test]
    fn unwraps_across_the_16_bit_wrap() {
        let (u, s) = run(&[65500, 65517, 65534, 15, 32, 49]);
        assert_eq!(u, vec![65500, 65517, 65534, 65551, 65568, 65585]);
        assert_eq!((s.tick_wraps, s.gaps, s.duplicate_ticks), (1, 0, 0));
    }

    #[test]
    fn tick_ffff_then_zero_is_one_step() {
        let (u, s) = run(&[0xFFFE, 0xFFFF, 0, 1]);
        assert_eq!(u, vec![65534, 65535, 65536, 65537]);
        assert_eq!(s.tick_wraps, 1);
    }

    #[test]
    fn gap_at_30_hz_with_irregular_intervals() {
        // Intervals 14..20 (irregular like the thesis ADC), then one frame missing (31).
        let steps = [17u16, 14, 20, 16, 19, 15, 18, 31, 17, 14];
        let mut t = vec![100u16];
        for s in steps {
            t.push(t.last().unwrap() + s);
        }
        let (_, s) = run(&t);
        assert_eq!((s.gaps, s.missing_frames), (1, 1));
    }

    #[test]
    fn gap_at_200_hz_with_quantised_intervals() {
        // 200 Hz on a 512 Hz counter: intervals 2 or 3; a lost frame gives 5, three lost give 10.
        let steps = [3u16, 2, 3, 2, 3, 3, 2, 3, 5, 2, 3, 3, 10, 2, 3];
        let mut t = vec![0u16];
        for s in steps {
            t.push(t.last().unwrap() + s);
        }
        let (_, s) = run(&t);
        assert_eq!((s.gaps, s.missing_frames), (2, 1 + 3));
    }

    fn steady(n: usize, start: u16) -> Vec<u16> {
        (0..n).map(|i| start.wrapping_add(17 * i as u16)).collect()
    }

    #[test]
    fn a_damaged_tick_does_not_shift_later_time() {
        for (start, flip) in [
            (1000u16, 0x8000u16),
            (40000, 0x8000),
            (1000, 0x0020),
            (1000, 0x0400),
        ] {
            let mut t = steady(20, start);
            t[10] ^= flip;
            let (u, s) = run(&t);
            let truth: Vec<i64> = (0..20).map(|i| start as i64 + 17 * i).collect();
            assert_eq!(u[..10], truth[..10], "start {start} flip {flip:#x}");
            assert_eq!(u[11..], truth[11..], "start {start} flip {flip:#x}");
            assert_eq!(
                (s.tick_outliers, s.gaps, s.missing_frames),
                (1, 0, 0),
                "flip {flip:#x}"
            );
            assert_eq!(s.tick_wraps, 0);
        }
    }

    #[test]
    fn a_real_gap_is_not_an_outlier() {
        // Two frames lost, then steady: the span over the gap is 4 intervals.
        let mut t = steady(20, 1000);
        t.drain(10..12);
        let (u, s) = run(&t);
        assert_eq!(u[10], 1000 + 17 * 12);
        assert_eq!((s.tick_outliers, s.gaps, s.missing_frames), (0, 1, 2));
    }

    #[test]
    fn duplicates_are_counted_not_gaps() {
        let (u, s) = run(&[10, 27, 44, 44, 61, 78, 95, 112]);
        assert_eq!(u[3], 44);
        assert_eq!((s.duplicate_ticks, s.gaps), (1, 0));
    }

    #[test]
    fn a_rate_change_is_learned_within_a_window() {
        // 30 Hz, then the device slows to 15 Hz: only the first few slow intervals are gaps.
        let mut t = vec![0u16];
        for _ in 0..20 {
            t.push(t.last().unwrap() + 17);
        }
        for _ in 0..60 {
            t.push(t.last().unwrap() + 34);
        }
        let (_, s) = run(&t);
        // The median follows once most of the ring holds the new interval: at most two refreshes.
        assert!(
            s.gaps >= 1 && s.gaps <= 2 * TICK_HISTORY as u64,
            "gaps {}",
            s.gaps
        );
    }
}
