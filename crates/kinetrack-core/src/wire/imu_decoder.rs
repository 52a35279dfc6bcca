//! Streaming decoder of the framed IMU format: feed chunks of any size, then `finish`.
//!
//! Resynchronisation never trusts an unverified length: a candidate (sync pair, plausible
//! length byte) is accepted only when its CRC matches; after any rejection exactly one byte is
//! skipped and the search resumes, so a corrupted length cannot swallow the frames after it.
//! Once a frame is accepted the next search starts right after it, so sync patterns inside
//! data are never looked at while the stream is clean.

use serde::{Deserialize, Serialize};

use super::{
    check_length, crc16, frame_len, Frame, FRAME_LEN, KIND_ACC_GYR_TEMP, LENGTH_V1, N_WORDS, SYNC,
    VERSION,
};
use crate::error::{Error, Result};
use crate::wire::{resync, Resync, Step};

/// Counters of everything the decoder saw. Every byte fed is in exactly one of: a decoded
/// frame (`frames · 28`), `bytes_skipped`, or `pending_bytes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuStats {
    /// Bytes fed.
    pub bytes_in: u64,
    /// Version-1 frames decoded.
    pub frames: u64,
    /// Candidates (sync and plausible length) whose CRC did not match.
    pub crc_errors: u64,
    /// Candidates whose length byte no frame can have.
    pub bad_lengths: u64,
    /// Frames with a valid CRC but a version or layout this decoder does not read (skipped
    /// whole; their sequence numbers still count).
    pub unknown_frames: u64,
    /// Frames missing from the sequence counter (sum of forward steps minus one).
    pub lost_frames: u64,
    /// Frames repeating the previous sequence number.
    pub duplicate_frames: u64,
    /// Backward steps of the sequence counter (device restarted); not counted as loss.
    pub seq_resets: u64,
    /// Wraps of the 32-bit microsecond timestamp.
    pub time_wraps: u64,
    /// Bytes not part of a decoded frame (garbage, damaged and unknown frames, truncated tail).
    pub bytes_skipped: u64,
    /// Of `bytes_skipped`, those dropped at `finish` because the stream ended mid-frame.
    pub bytes_truncated: u64,
    /// Bytes received but not yet decided.
    pub pending_bytes: u64,
}

/// Everything the decoder carries between feeds; save it to resume exactly where it stopped.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuDecoderState {
    /// Undecided bytes (less than one largest frame).
    pub pending: Vec<u8>,
    /// Stream offset of `pending[0]`.
    pub consumed: u64,
    /// Sequence number of the last CRC-valid frame.
    pub last_seq: Option<u16>,
    /// Timestamp of the last decoded frame.
    pub last_time_us: Option<u32>,
    pub stats: ImuStats,
}

/// Largest frame: length byte 255.
const MAX_FRAME: usize = frame_len(255);

impl ImuDecoderState {
    fn validate(&self) -> Result<()> {
        let s = &self.stats;
        let bad = |what: String| Err(Error::state(format!("IMU decoder state: {what}")));
        crate::wire::check_byte_accounting(
            "IMU decoder",
            self.pending.len(),
            MAX_FRAME - 1,
            FRAME_LEN,
            s.frames,
            s.bytes_skipped,
            s.pending_bytes,
            s.bytes_in,
            self.consumed,
        )?;
        if s.bytes_truncated > s.bytes_skipped {
            return bad("bytes_truncated exceeds bytes_skipped".into());
        }
        Ok(())
    }
}

/// The streaming decoder. It has no parameters: every rule is fixed by the format.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ImuDecoder {
    st: ImuDecoderState,
}

impl ImuDecoder {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn from_state(state: ImuDecoderState) -> Result<Self> {
        let mut d = Self::new();
        d.set_state(state)?;
        Ok(d)
    }

    pub fn state(&self) -> &ImuDecoderState {
        &self.st
    }

    pub fn set_state(&mut self, state: ImuDecoderState) -> Result<()> {
        state.validate()?;
        self.st = state;
        Ok(())
    }

    pub fn stats(&self) -> ImuStats {
        self.st.stats
    }

    /// Decode the frames completed by `bytes` into `out` (appended).
    pub fn feed(&mut self, bytes: &[u8], out: &mut Vec<Frame>) {
        self.st.stats.bytes_in += bytes.len() as u64;
        self.st.pending.extend_from_slice(bytes);
        self.scan(false, out);
    }

    /// The stream ended: decide the pending bytes (frames complete in them are decoded; an
    /// incomplete frame is dropped and counted as truncated, never guessed).
    pub fn finish(&mut self, out: &mut Vec<Frame>) {
        self.scan(true, out);
    }

    fn scan(&mut self, eof: bool, out: &mut Vec<Frame>) {
        let pending = std::mem::take(&mut self.st.pending);
        let pos = resync(self, &pending, self.st.consumed, eof, out);
        self.st.consumed += pos as u64;
        self.st.pending = pending[pos..].to_vec();
        self.st.stats.pending_bytes = self.st.pending.len() as u64;
    }
}

impl Resync for ImuDecoder {
    type Out = Frame;

    fn classify(&mut self, w: &[u8]) -> Step {
        if w[0] != SYNC[0] {
            return Step::Skip;
        }
        if w.len() < 2 {
            return Step::Wait;
        }
        if w[1] != SYNC[1] {
            return Step::Skip;
        }
        if w.len() < 3 {
            return Step::Wait;
        }
        if check_length(w[2]).is_err() {
            self.st.stats.bad_lengths += 1;
            return Step::Skip;
        }
        let n = frame_len(w[2]);
        if w.len() < n {
            return Step::Wait;
        }
        let sent = u16::from_be_bytes([w[n - 2], w[n - 1]]);
        if crc16(&w[2..n - 2]) != sent {
            self.st.stats.crc_errors += 1;
            return Step::Skip;
        }
        Step::Frame(n)
    }

    fn skip_counters(&mut self) -> (&mut u64, &mut u64) {
        let s = &mut self.st.stats;
        (&mut s.bytes_skipped, &mut s.bytes_truncated)
    }

    fn accept(&mut self, w: &[u8], byte_offset: u64, out: &mut Vec<Frame>) {
        let s = &mut self.st.stats;
        let seq = u16::from_be_bytes([w[4], w[5]]);
        if let Some(prev) = self.st.last_seq {
            match seq.wrapping_sub(prev) {
                0 => s.duplicate_frames += 1,
                d if d < 0x8000 => s.lost_frames += u64::from(d - 1),
                _ => s.seq_resets += 1,
            }
        }
        self.st.last_seq = Some(seq);
        if w[3] != VERSION || w[11] != KIND_ACC_GYR_TEMP || w[2] != LENGTH_V1 {
            s.unknown_frames += 1;
            s.bytes_skipped += w.len() as u64;
            return;
        }
        let time_us = u32::from_be_bytes([w[6], w[7], w[8], w[9]]);
        if let Some(prev) = self.st.last_time_us {
            // A step back of more than half the range is the counter wrapping, not time
            // running backwards.
            if time_us < prev && prev - time_us > 1 << 31 {
                s.time_wraps += 1;
            }
        }
        self.st.last_time_us = Some(time_us);
        let mut data = [0i16; N_WORDS];
        for (i, d) in data.iter_mut().enumerate() {
            *d = i16::from_be_bytes([w[12 + 2 * i], w[13 + 2 * i]]);
        }
        s.frames += 1;
        out.push(Frame {
            seq,
            time_us,
            time_us_unwrapped: i64::from(time_us) + ((s.time_wraps as i64) << 32),
            sensor_id: w[10],
            data,
            byte_offset,
        });
    }
}
