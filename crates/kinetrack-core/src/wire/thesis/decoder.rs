//! Streaming decoder of the thesis packet with validated resynchronisation.
//!
//! A 22-byte window is *well-formed* when it ends in FF FF and its nine data high bytes are
//! ≤ 0x1F. A well-formed window at position p is accepted as a frame when
//!   1. the two bytes before it are FF FF (the previous packet's sync; the start of the stream
//!      counts as one), or
//!   2. the window right after it, at p + 22, is well-formed too (look-ahead): used when the
//!      sync before p was destroyed, the next packet's validity vouches for p's alignment.
//!
//! The first acceptable position wins; every other byte is skipped. While locked (the previous
//! frame ended at p) rule 1 holds by construction and only well-formedness is tested: that is
//! the fast path. Reading "until FF FF" is not enough, because FF FF also occurs inside the
//! stream: tick 0xFFFF, a tick high byte 0xFF after a sync, a data low byte 0xFF before one.
//! Rule 2 needs up to 44 bytes from p, so at most 43 bytes wait in `pending` between feeds;
//! at `finish` a window that would need look-ahead past the end is rejected, never guessed.
//!
//! Time only moves forward in the output. A frame whose tick starts a suspect gap is held back
//! until the next frame shows whether its tick was damaged (`timing`): a damaged tick whose time
//! does not fit between its neighbours gets the time midway between them (counted in
//! `tick_outliers`). A frame whose time would not
//! be later than the last frame out (a repeated tick; a damaged tick with no room to repair) is
//! dropped: its 22 bytes move from `frames` to `bytes_skipped` and `frames_dropped` counts it. So
//! one flipped bit costs at most one sample, never the order of the rest.

use serde::{Deserialize, Serialize};

use super::timing::TickState;
use super::{parse, well_formed, Frame, FRAME_LEN};
use crate::error::{Error, Result};

/// Bytes of a new chunk joined to the pending tail before the chunk is scanned in place; enough
/// for any decision that straddles the two (rule 2 looks 44 bytes ahead).
const BRIDGE: usize = 4 * FRAME_LEN;

/// Settings of the gap detector (framing has no settings: its rule is the format's).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DecoderParams {
    /// An interval longer than this many typical intervals is a gap (> 1; 1.5 sits midway
    /// between one interval and two, i.e. one lost frame).
    pub gap_factor: f64,
    /// Intervals seen before gaps are reported (the typical interval must exist first).
    pub gap_warmup_intervals: u64,
}

impl Default for DecoderParams {
    fn default() -> Self {
        DecoderParams {
            gap_factor: 1.5,
            gap_warmup_intervals: 4,
        }
    }
}

impl DecoderParams {
    pub fn validate(&self) -> Result<()> {
        if !(self.gap_factor.is_finite() && self.gap_factor > 1.0) {
            return Err(Error::value(format!(
                "gap_factor is {}; it must be a finite number > 1 (an interval this many times the \
                 typical one is a gap)",
                self.gap_factor
            )));
        }
        if self.gap_warmup_intervals == 0 {
            return Err(Error::value("gap_warmup_intervals must be at least 1"));
        }
        Ok(())
    }
}

/// Counters of everything the decoder saw. Invariant:
/// `bytes_in = 22·frames + bytes_skipped + pending_bytes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DecoderStats {
    /// Bytes fed.
    pub bytes_in: u64,
    /// Frames decoded.
    pub frames: u64,
    /// Resynchronisations: runs of bytes that had to be skipped to find the next frame.
    pub framing_errors: u64,
    /// Bytes not part of any frame (garbage, damaged frames, the truncated tail).
    pub bytes_skipped: u64,
    /// Bytes left at `finish` too few to make a frame (included in `bytes_skipped`).
    pub bytes_truncated: u64,
    /// Wraps of the 16-bit tick counter.
    pub tick_wraps: u64,
    /// Intervals clearly longer than the typical one (at least one frame lost).
    pub gaps: u64,
    /// Estimated frames lost in those gaps.
    pub missing_frames: u64,
    /// Consecutive frames with the same tick.
    pub duplicate_ticks: u64,
    /// Frames whose tick broke the sequence while their neighbours agree (a damaged tick; the
    /// gap it seemed to make is withdrawn and time continues unshifted).
    pub tick_outliers: u64,
    /// Bytes received but not yet decided (waiting for more input or `finish`).
    pub pending_bytes: u64,
    /// Framed packets dropped because their time was impossible (not after the previous
    /// frame's); their bytes are counted in `bytes_skipped`.
    pub frames_dropped: u64,
}

/// Everything the decoder carries between feeds; save it to resume exactly where it stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecoderState {
    /// Undecided bytes (fewer than two frames).
    pub pending: Vec<u8>,
    /// The two stream bytes before `pending[0]`; FF FF at the start of the stream.
    pub before: [u8; 2],
    /// The last frame ended exactly at `pending[0]`.
    pub locked: bool,
    /// A run of skipped bytes is open (its framing error already counted).
    pub skipping: bool,
    /// Stream offset of `pending[0]`.
    pub consumed: u64,
    pub ticks: TickState,
    pub stats: DecoderStats,
    /// A decoded frame held back until the next one decides its tick (counted in `frames`).
    #[serde(default)]
    pub held: Option<Frame>,
    /// Unwrapped tick of the last frame put out (output time strictly increases).
    #[serde(default)]
    pub last_out: Option<i64>,
}

impl Default for DecoderState {
    fn default() -> Self {
        DecoderState {
            pending: Vec::new(),
            before: [0xFF, 0xFF],
            locked: true,
            skipping: false,
            consumed: 0,
            ticks: TickState::default(),
            stats: DecoderStats::default(),
            held: None,
            last_out: None,
        }
    }
}

impl DecoderState {
    fn validate(&self) -> Result<()> {
        let s = &self.stats;
        crate::wire::check_byte_accounting(
            "thesis decoder",
            self.pending.len(),
            2 * FRAME_LEN - 1,
            FRAME_LEN,
            s.frames,
            s.bytes_skipped,
            s.pending_bytes,
            s.bytes_in,
            self.consumed,
        )?;
        self.ticks.validate()
    }
}

/// The streaming decoder: feed chunks of any size, then `finish`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ThesisDecoder {
    params: DecoderParams,
    st: DecoderState,
}

impl ThesisDecoder {
    pub fn new(params: DecoderParams) -> Result<Self> {
        params.validate()?;
        Ok(ThesisDecoder {
            params,
            st: DecoderState::default(),
        })
    }

    /// A decoder resuming from a saved state.
    pub fn from_state(params: DecoderParams, state: DecoderState) -> Result<Self> {
        let mut d = Self::new(params)?;
        d.set_state(state)?;
        Ok(d)
    }

    pub fn params(&self) -> &DecoderParams {
        &self.params
    }

    pub fn state(&self) -> &DecoderState {
        &self.st
    }

    pub fn set_state(&mut self, state: DecoderState) -> Result<()> {
        state.validate()?;
        self.st = state;
        Ok(())
    }

    pub fn stats(&self) -> DecoderStats {
        self.st.stats
    }

    /// Decode the frames completed by `bytes` into `out` (appended). Bytes that cannot be
    /// decided yet wait for the next call.
    pub fn feed(&mut self, bytes: &[u8], out: &mut Vec<Frame>) {
        if bytes.is_empty() {
            return;
        }
        self.st.stats.bytes_in += bytes.len() as u64;
        let mut rest = bytes;
        let mut pending = std::mem::take(&mut self.st.pending);
        if !pending.is_empty() {
            // Bridge the tail of the last chunk and the head of this one in a small buffer,
            // then continue in place, so a long chunk is never copied.
            let old = pending.len();
            let take = rest.len().min(BRIDGE);
            pending.extend_from_slice(&rest[..take]);
            let p = self.scan(&pending, false, out);
            self.advance(&pending, p);
            if p < old {
                // Undecided inside the old tail: only when the chunk was shorter than BRIDGE.
                pending.drain(..p);
                pending.extend_from_slice(&rest[take..]);
                self.keep(pending);
                return;
            }
            rest = &rest[p - old..];
            pending.clear();
        }
        let p = self.scan(rest, false, out);
        self.advance(rest, p);
        pending.extend_from_slice(&rest[p..]);
        self.keep(pending);
    }

    /// End of stream: decide the pending bytes; what cannot make a frame is truncated.
    pub fn finish(&mut self, out: &mut Vec<Frame>) {
        let pending = std::mem::take(&mut self.st.pending);
        let p = self.scan(&pending, true, out);
        if let Some(held) = self.st.held.take() {
            self.emit(held, out);
        }
        self.st.ticks.settle();
        let left = (pending.len() - p) as u64;
        let stats = &mut self.st.stats;
        stats.bytes_truncated += left;
        stats.bytes_skipped += left;
        stats.pending_bytes = 0;
        self.st.consumed += pending.len() as u64;
        // Bytes fed after `finish` continue the offsets and the tick count but follow a loss:
        // no sync is known before them.
        self.st.before = [0, 0];
        self.st.locked = false;
        self.st.skipping = false;
    }

    fn keep(&mut self, pending: Vec<u8>) {
        self.st.stats.pending_bytes = pending.len() as u64;
        self.st.pending = pending;
    }

    /// Move the stream position `p` bytes into `view` (whose first byte is at `consumed`).
    fn advance(&mut self, view: &[u8], p: usize) {
        self.st.before = match p {
            0 => self.st.before,
            1 => [self.st.before[1], view[0]],
            _ => [view[p - 2], view[p - 1]],
        };
        self.st.consumed += p as u64;
    }

    fn sync_before(&self, buf: &[u8], p: usize) -> bool {
        let (a, b) = match p {
            0 => (self.st.before[0], self.st.before[1]),
            1 => (self.st.before[1], buf[0]),
            _ => (buf[p - 2], buf[p - 1]),
        };
        a == 0xFF && b == 0xFF
    }

    /// Decode from the start of `buf` (at stream offset `consumed`) as far as it can be
    /// decided; returns how many bytes were used (decoded or skipped). `last`: no more input.
    fn scan(&mut self, buf: &[u8], last: bool, out: &mut Vec<Frame>) -> usize {
        let n = buf.len();
        let mut p = 0;
        loop {
            if self.st.locked {
                p = self.run_locked(buf, p, out);
                if p + FRAME_LEN > n {
                    return p;
                }
                self.st.locked = false;
            }
            if p + FRAME_LEN > n {
                return p;
            }
            if well_formed(window(buf, p)) {
                let next_known = p + 2 * FRAME_LEN <= n;
                if self.sync_before(buf, p)
                    || (next_known && well_formed(window(buf, p + FRAME_LEN)))
                {
                    self.st.skipping = false;
                    self.st.locked = true;
                    continue;
                }
                if !next_known && !last {
                    return p;
                }
            }
            if !self.st.skipping {
                self.st.skipping = true;
                self.st.stats.framing_errors += 1;
            }
            self.st.stats.bytes_skipped += 1;
            p += 1;
        }
    }

    /// The fast path: consecutive well-formed windows from `p`.
    #[inline]
    fn run_locked(&mut self, buf: &[u8], mut p: usize, out: &mut Vec<Frame>) -> usize {
        let base = self.st.consumed;
        let (gap_factor, warmup) = (self.params.gap_factor, self.params.gap_warmup_intervals);
        out.reserve((buf.len() - p.min(buf.len())) / FRAME_LEN);
        let start = p;
        while p + FRAME_LEN <= buf.len() {
            let w = window(buf, p);
            if !well_formed(w) {
                break;
            }
            let (tick, data) = parse(w);
            let step = self
                .st
                .ticks
                .step(tick, gap_factor, warmup, &mut self.st.stats);
            let frame = Frame {
                tick,
                tick_unwrapped: step.unwrapped,
                data,
                byte_offset: base + p as u64,
            };
            // Counted now: a held or dropped frame is taken back out in `emit`.
            self.st.stats.frames += 1;
            if let Some(mut held) = self.st.held.take() {
                if let Some((lo, hi)) = step.outlier_between {
                    // Keep a time that fits between the neighbours (the tick may be genuine,
                    // just jittered); an impossible one goes midway, or the frame is dropped
                    // when no tick fits.
                    if !(lo < held.tick_unwrapped && held.tick_unwrapped < hi) {
                        held.tick_unwrapped = if hi - lo >= 2 { lo + (hi - lo) / 2 } else { lo };
                    }
                }
                self.emit(held, out);
            }
            if step.suspect {
                self.st.held = Some(frame);
            } else {
                self.emit(frame, out);
            }
            p += FRAME_LEN;
        }
        debug_assert!(p >= start);
        p
    }

    /// Put a frame out if its time is after the last one's, else drop it (counted).
    #[inline]
    fn emit(&mut self, frame: Frame, out: &mut Vec<Frame>) {
        if self.st.last_out.is_some_and(|t| frame.tick_unwrapped <= t) {
            let s = &mut self.st.stats;
            s.frames -= 1;
            s.bytes_skipped += FRAME_LEN as u64;
            s.frames_dropped += 1;
            return;
        }
        self.st.last_out = Some(frame.tick_unwrapped);
        out.push(frame);
    }
}

#[inline(always)]
fn window(buf: &[u8], p: usize) -> &[u8; FRAME_LEN] {
    buf[p..p + FRAME_LEN]
        .try_into()
        .expect("caller checked p + FRAME_LEN <= len")
}

#[cfg(test)]
mod tests {
    use super::super::{decode, encode};
    use super::*;

    fn clean(n: usize) -> Vec<u8> {
        let ticks: Vec<u16> = (0..n).map(|i| (65000 + 17 * i as u32) as u16).collect();
        let data: Vec<[u16; 9]> = (0..n)
            .map(|i| std::array::from_fn(|k| ((i * 131 + k * 977) % 0x2000) as u16))
            .collect();
        encode(&ticks, &data).unwrap()
    }

    fn chunked(bytes: &[u8], sizes: &[usize]) -> (Vec<Frame>, DecoderStats) {
        let mut d = ThesisDecoder::default();
        let mut out = Vec::new();
        let (mut i, mut k) = (0, 0);
        while i < bytes.len() {
            let s = sizes[k % sizes.len()].min(bytes.len() - i);
            d.feed(&bytes[i..i + s], &mut out);
            i += s;
            k += 1;
        }
        d.finish(&mut out);
        (out, d.stats())
    }

    /// Five kinds of damage, applied from the end so every index is an original frame's.
    fn damaged() -> Vec<u8> {
        let mut b = clean(200);
        b.truncate(b.len() - 7); // a truncated last frame
        b[22 * 120 + 20] = 0x7F; // a destroyed sync
        b.splice(22 * 70..22 * 70, [0xFF, 0xFF, 0x01, 0xFF]); // inserted bytes
        b.drain(22 * 40 + 3..22 * 40 + 9); // dropped bytes
        b[22 * 10 + 4] = 0x9A; // high byte out of range
        b
    }

    #[test]
    fn one_byte_at_a_time_equals_all_at_once() {
        let b = damaged();
        let all = decode(&b);
        for sizes in [
            &[1usize][..],
            &[2],
            &[3, 1, 50],
            &[21, 22, 23],
            &[43, 44, 45],
            &[1000],
        ] {
            assert_eq!(chunked(&b, sizes), all, "chunk sizes {sizes:?}");
        }
        // Frames 10, 40, 120 (and 199, truncated) are lost; 70 follows the inserted bytes.
        assert_eq!(
            (all.1.framing_errors, all.1.frames, all.1.bytes_truncated),
            (4, 196, 15)
        );
    }

    #[test]
    fn resume_from_saved_state_equals_straight_run() {
        let b = damaged();
        let straight = decode(&b);
        for cut in [1, 21, 22, 23, 250, 887, 1546, 2000, b.len() - 3] {
            let mut d = ThesisDecoder::default();
            let mut out = Vec::new();
            d.feed(&b[..cut], &mut out);
            let saved = serde_json::to_string(d.state()).unwrap();
            let state: DecoderState = serde_json::from_str(&saved).unwrap();
            let mut r = ThesisDecoder::from_state(DecoderParams::default(), state).unwrap();
            r.feed(&b[cut..], &mut out);
            r.finish(&mut out);
            assert_eq!((out, r.stats()), straight, "cut at {cut}");
        }
    }

    #[test]
    fn stats_account_for_every_byte() {
        let b = damaged();
        let (frames, s) = decode(&b);
        assert_eq!(s.frames, frames.len() as u64);
        assert_eq!(s.bytes_in, b.len() as u64);
        assert_eq!(
            s.bytes_in,
            22 * s.frames + s.bytes_skipped + s.pending_bytes
        );
        assert_eq!((s.pending_bytes, s.bytes_truncated), (0, 15));
    }

    #[test]
    fn inconsistent_state_is_refused() {
        let mut d = ThesisDecoder::default();
        let mut out = Vec::new();
        d.feed(&clean(3)[..30], &mut out);
        let mut st = d.state().clone();
        st.pending.push(0);
        let e = ThesisDecoder::from_state(DecoderParams::default(), st).unwrap_err();
        assert!(e.message.contains("pending"), "{}", e.message);
        let mut st = d.state().clone();
        st.pending = vec![0; 60];
        st.stats.pending_bytes = 60;
        assert!(d.set_state(st).is_err());
    }

    #[test]
    fn one_flipped_bit_costs_at_most_one_sample_and_never_the_order() {
        // Every bit of frame 30 (tick, data, sync), at 30 Hz-like steps of 17 ticks.
        let b = clean(60);
        let (truth, _) = decode(&b);
        let at = 22 * 30;
        for bit in 0..22 * 8 {
            let mut d = b.clone();
            d[at + bit / 8] ^= 1 << (bit % 8);
            let (frames, s) = decode(&d);
            let t: Vec<i64> = frames.iter().map(|f| f.tick_unwrapped).collect();
            assert!(t.windows(2).all(|w| w[1] > w[0]), "bit {bit}: {t:?}");
            assert!(
                frames.len() >= truth.len() - 1,
                "bit {bit}: {}",
                frames.len()
            );
            for f in &frames {
                let want = truth
                    .iter()
                    .find(|g| g.byte_offset == f.byte_offset)
                    .unwrap();
                if f.byte_offset != at as u64 {
                    assert_eq!(f, want, "bit {bit}: an undamaged frame changed");
                } else if bit < 16 {
                    // A damaged tick's time stays between its true neighbours.
                    assert!(
                        (f.tick_unwrapped - want.tick_unwrapped).abs() < 17,
                        "bit {bit}"
                    );
                }
            }
            assert_eq!(s.bytes_in, 22 * s.frames + s.bytes_skipped, "bit {bit}");
            assert_eq!(s.frames, frames.len() as u64);
        }
    }

    #[test]
    fn a_repeated_tick_is_dropped_and_counted() {
        let mut b = clean(20);
        let (tick5, _) = parse(window(&b, 22 * 5));
        b[22 * 6..22 * 6 + 2].copy_from_slice(&tick5.to_be_bytes());
        let (frames, s) = decode(&b);
        assert_eq!(
            (frames.len(), s.frames_dropped, s.duplicate_ticks),
            (19, 1, 1)
        );
        assert_eq!(s.bytes_skipped, 22);
        // Chunked and resumed decoding drop the same frame.
        assert_eq!(chunked(&b, &[1]), (frames, s));
    }

    #[test]
    fn a_held_frame_survives_save_and_restore() {
        let mut b = clean(40);
        b[22 * 20] ^= 0x80; // tick of frame 20: a suspect gap, held until frame 21
        let straight = decode(&b);
        let cut = 22 * 21; // frame 20 decoded and held, frame 21 not yet seen
        let mut d = ThesisDecoder::default();
        let mut out = Vec::new();
        d.feed(&b[..cut], &mut out);
        assert!(d.state().held.is_some());
        let saved = serde_json::to_string(d.state()).unwrap();
        let mut r = ThesisDecoder::from_state(
            DecoderParams::default(),
            serde_json::from_str(&saved).unwrap(),
        )
        .unwrap();
        r.feed(&b[cut..], &mut out);
        r.finish(&mut out);
        assert_eq!((out, r.stats()), straight);
        assert_eq!(straight.1.tick_outliers, 1);
    }

    #[test]
    fn bad_params_are_refused() {
        for f in [1.0, 0.5, f64::NAN, f64::INFINITY] {
            let e = ThesisDecoder::new(DecoderParams {
                gap_factor: f,
                ..Default::default()
            });
            assert!(e.unwrap_err().message.contains("gap_factor"));
        }
    }
}
