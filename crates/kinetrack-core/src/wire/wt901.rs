//! The WitMotion WT901 serial protocol (`docs/wire-wt901.md`): a streaming decoder.
//!
//! The device sends 11-byte packets: header 0x55, a type byte, four little-endian int16 words,
//! and a checksum, the low byte of the sum of the first ten bytes. Each output cycle sends one
//! packet per enabled type in type order; the default content is 0x51 acceleration (acc xyz,
//! temperature), 0x52 angular rate (gyr xyz, temperature), 0x53 angle (roll, pitch, yaw,
//! version) and 0x54 magnetic field. One *sample* is the acc, gyr and angle packets of one
//! cycle, in that order; other types (0x50 time, 0x54 magnetometer, …) are counted and skipped.
//!
//! Resynchronisation: a candidate (0x55, a type 0x50..=0x5A, ten bytes) is accepted only when
//! its checksum matches; after a rejection exactly one byte is skipped and the search resumes.
//!
//! Time: acc and gyr packets carry no device clock. Each cycle the decoder sees advances the
//! sample index by one, complete or not (a cycle is recognised by the type order: a data type
//! at or before the last one seen starts the next cycle), so a damaged packet costs its sample
//! but not the time of the samples after it; `time_s = index / rate_hz`, the profile's output
//! rate. A cycle lost whole leaves no trace in the bytes and shifts later samples by one
//! period: the recorder's host arrival times (events.jsonl) are the check.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::wire::{resync, Resync, Step};

/// Bytes of every packet.
pub const PACKET_LEN: usize = 11;
/// First byte of every packet.
pub const HEADER: u8 = 0x55;
/// Packet types the device family defines (0x50 time … 0x5A GPS accuracy).
pub const TYPE_MIN: u8 = 0x50;
pub const TYPE_MAX: u8 = 0x5A;
pub const TYPE_ACC: u8 = 0x51;
pub const TYPE_GYR: u8 = 0x52;
pub const TYPE_ANGLE: u8 = 0x53;
/// Sample words: acc xyz, gyr xyz (raw int16) and the acc packet's temperature word.
pub const N_WORDS: usize = 7;
pub const DATA_FIELDS: [&str; N_WORDS] =
    ["acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z", "temp"];
/// Bytes of one sample on the wire (acc, gyr and angle packets).
pub const SAMPLE_BYTES: usize = 3 * PACKET_LEN;

/// The checksum of a packet: the low byte of the sum of its first ten bytes.
pub fn checksum(packet: &[u8]) -> u8 {
    packet[..PACKET_LEN - 1]
        .iter()
        .fold(0u8, |s, &b| s.wrapping_add(b))
}

/// One decoded sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Sample {
    /// Output cycle since the stream started (complete or not): the sample's clock.
    pub index: i64,
    /// Raw words in `DATA_FIELDS` order.
    pub data: [i16; N_WORDS],
    /// Raw roll, pitch, yaw words of the angle packet (degrees = word / 32768 · 180).
    pub angle: [i16; 3],
    /// Position in the whole stream of the acc packet's header byte.
    pub byte_offset: u64,
}

/// Decoder settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wt901Params {
    /// The device's output rate (its RATE register), Hz: one cycle per 1 / rate_hz.
    pub rate_hz: f64,
}

impl Default for Wt901Params {
    fn default() -> Self {
        Wt901Params { rate_hz: 100.0 }
    }
}

impl Wt901Params {
    pub fn validate(&self) -> Result<()> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(Error::value(format!(
                "rate_hz is {}; the WT901 output rate must be a finite number of Hz > 0",
                self.rate_hz
            )));
        }
        Ok(())
    }
}

/// Counters. Every byte fed is in a packet (`packets · 11`), `bytes_skipped` or
/// `pending_bytes`; every packet is in a decoded sample (3 each, `frames`), `dropped_packets`, `other_packets`,
/// or the cycle still open.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wt901Stats {
    pub bytes_in: u64,
    /// Checksum-valid packets of any type.
    pub packets: u64,
    /// Samples decoded (rows of the table; every decoder's `frames` counts its rows).
    pub frames: u64,
    /// Candidates (header, known type) whose checksum did not match.
    pub checksum_errors: u64,
    /// Valid packets of types that are not part of a sample (time, magnetometer, …).
    pub other_packets: u64,
    /// Acc / gyr / angle packets of cycles that were not complete (their sample is lost).
    pub dropped_packets: u64,
    /// Cycles seen but incomplete: samples lost (each still advances the sample index).
    pub incomplete_samples: u64,
    /// Bytes in no valid packet (noise, damaged packets, truncated tail).
    pub bytes_skipped: u64,
    /// Of `bytes_skipped`, those dropped at `finish` because the stream ended mid-packet.
    pub bytes_truncated: u64,
    pub pending_bytes: u64,
}

/// The cycle being assembled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cycle {
    /// Data packets in it so far (0 = none open).
    pub packets: u8,
    /// Position (0 acc, 1 gyr, 2 angle) of the last data packet in it.
    pub last: u8,
    /// Started with acc and no position skipped.
    pub intact: bool,
    pub byte_offset: u64,
    pub acc: [i16; 4],
    pub gyr: [i16; 4],
}

/// Everything the decoder carries between feeds; save it to resume exactly where it stopped.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wt901DecoderState {
    /// Undecided bytes (less than one packet).
    pub pending: Vec<u8>,
    /// Stream offset of `pending[0]`.
    pub consumed: u64,
    /// Index the next cycle gets.
    pub next_index: i64,
    pub cycle: Cycle,
    pub stats: Wt901Stats,
}

impl Wt901DecoderState {
    fn validate(&self) -> Result<()> {
        let s = &self.stats;
        let bad = |m: String| Err(Error::state(format!("WT901 decoder state: {m}")));
        crate::wire::check_byte_accounting(
            "WT901 decoder",
            self.pending.len(),
            PACKET_LEN - 1,
            PACKET_LEN,
            s.packets,
            s.bytes_skipped,
            s.pending_bytes,
            s.bytes_in,
            self.consumed,
        )?;
        let c = &self.cycle;
        if c.packets > 2 || (c.packets > 0 && c.last > 1) {
            return bad(format!(
                "an open cycle of {} packets ending at position {}: a cycle closes at its angle packet",
                c.packets, c.last
            ));
        }
        let in_packets = 3 * s.frames + s.dropped_packets + s.other_packets + u64::from(c.packets);
        if in_packets != s.packets {
            return bad(format!(
                "packet counts do not add up (packets {}, frames {}, dropped {}, other {}, open {})",
                s.packets, s.frames, s.dropped_packets, s.other_packets, c.packets
            ));
        }
        if s.bytes_truncated > s.bytes_skipped || self.next_index < 0 {
            return bad("bytes_truncated exceeds bytes_skipped, or a negative index".into());
        }
        if (s.frames + s.incomplete_samples) as i64 > self.next_index {
            return bad(format!(
                "{} samples and {} incomplete ones, but only {} cycles",
                s.frames, s.incomplete_samples, self.next_index
            ));
        }
        Ok(())
    }
}

/// The streaming decoder: `feed` chunks of any size, then `finish`. Chunked feeding gives
/// exactly the samples and counters of one `decode` over the whole stream.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Wt901Decoder {
    params: Wt901Params,
    st: Wt901DecoderState,
}

impl Wt901Decoder {
    pub fn new(params: Wt901Params) -> Result<Self> {
        params.validate()?;
        Ok(Wt901Decoder {
            params,
            st: Wt901DecoderState::default(),
        })
    }

    pub fn params(&self) -> Wt901Params {
        self.params
    }

    pub fn state(&self) -> &Wt901DecoderState {
        &self.st
    }

    pub fn set_state(&mut self, state: Wt901DecoderState) -> Result<()> {
        state.validate()?;
        self.st = state;
        Ok(())
    }

    pub fn stats(&self) -> Wt901Stats {
        self.st.stats
    }

    /// Seconds of a sample index.
    pub fn time_s(&self, index: i64) -> f64 {
        index as f64 / self.params.rate_hz
    }

    pub fn feed(&mut self, bytes: &[u8], out: &mut Vec<Sample>) {
        self.st.stats.bytes_in += bytes.len() as u64;
        self.st.pending.extend_from_slice(bytes);
        self.scan(false, out);
    }

    /// The stream ended: the pending bytes are no packet (truncated); an open cycle is
    /// incomplete.
    pub fn finish(&mut self, out: &mut Vec<Sample>) {
        self.scan(true, out);
        if self.st.cycle.packets > 0 {
            self.drop_cycle();
        }
    }

    fn scan(&mut self, eof: bool, out: &mut Vec<Sample>) {
        let pending = std::mem::take(&mut self.st.pending);
        let pos = resync(self, &pending, self.st.consumed, eof, out);
        self.st.consumed += pos as u64;
        self.st.pending = pending[pos..].to_vec();
        self.st.stats.pending_bytes = self.st.pending.len() as u64;
    }

    fn drop_cycle(&mut self) {
        let s = &mut self.st.stats;
        s.dropped_packets += u64::from(self.st.cycle.packets);
        s.incomplete_samples += 1;
        self.st.next_index += 1;
        self.st.cycle = Cycle::default();
    }
}

impl Resync for Wt901Decoder {
    type Out = Sample;

    fn classify(&mut self, w: &[u8]) -> Step {
        if w[0] != HEADER {
            return Step::Skip;
        }
        if w.len() < 2 {
            return Step::Wait;
        }
        if !(TYPE_MIN..=TYPE_MAX).contains(&w[1]) {
            return Step::Skip;
        }
        if w.len() < PACKET_LEN {
            return Step::Wait;
        }
        if checksum(w) != w[PACKET_LEN - 1] {
            self.st.stats.checksum_errors += 1;
            return Step::Skip;
        }
        Step::Frame(PACKET_LEN)
    }

    fn skip_counters(&mut self) -> (&mut u64, &mut u64) {
        let s = &mut self.st.stats;
        (&mut s.bytes_skipped, &mut s.bytes_truncated)
    }

    fn accept(&mut self, p: &[u8], byte_offset: u64, out: &mut Vec<Sample>) {
        self.st.stats.packets += 1;
        let position = match p[1] {
            TYPE_ACC => 0u8,
            TYPE_GYR => 1,
            TYPE_ANGLE => 2,
            _ => {
                self.st.stats.other_packets += 1;
                return;
            }
        };
        let mut words = [0i16; 4];
        for (k, w) in words.iter_mut().enumerate() {
            *w = i16::from_le_bytes([p[2 + 2 * k], p[3 + 2 * k]]);
        }
        if self.st.cycle.packets > 0 && position <= self.st.cycle.last {
            self.drop_cycle(); // this packet belongs to the next cycle
        }
        let c = &mut self.st.cycle;
        if c.packets == 0 {
            c.intact = position == 0;
            c.byte_offset = byte_offset;
        } else if position != c.last + 1 {
            c.intact = false;
        }
        c.packets += 1;
        c.last = position;
        match position {
            0 => c.acc = words,
            1 => c.gyr = words,
            _ => {
                if c.intact {
                    let (a, g) = (c.acc, c.gyr);
                    out.push(Sample {
                        index: self.st.next_index,
                        data: [a[0], a[1], a[2], g[0], g[1], g[2], a[3]],
                        angle: [words[0], words[1], words[2]],
                        byte_offset: c.byte_offset,
                    });
                    self.st.stats.frames += 1;
                    self.st.next_index += 1;
                    self.st.cycle = Cycle::default();
                } else {
                    self.drop_cycle();
                }
            }
        }
    }
}

/// Decode a whole byte string (the same code as streaming).
pub fn decode(params: Wt901Params, bytes: &[u8]) -> Result<(Vec<Sample>, Wt901Stats)> {
    let mut d = Wt901Decoder::new(params)?;
    let mut out = Vec::new();
    d.feed(bytes, &mut out);
    d.finish(&mut out);
    Ok((out, d.stats()))
}

#[cfg(test)]
#[path = "wt901_tests.rs"]
mod tests;
