//! The kinetrack framed wire format for modern digital IMUs, version 1 (`docs/wire-imu.md`).
//!
//! A frame: sync A5 5A, a length byte L (bytes from `version` to the last data byte, 9 + 2n),
//! version, a 16-bit sequence counter, a 32-bit microsecond timestamp, a sensor id, a layout
//! kind, n signed 16-bit words, and a CRC-16/CCITT-FALSE over the length byte through the last
//! data word. All multi-byte fields are big-endian. Unlike the thesis packet, a flipped bit
//! anywhere is detected (CRC), and frames lost on the link are counted (sequence counter).
//! The firmware's encoder is `firmware/core/imu_frame.c`; both are checked against
//! `tests/vectors/imu`.

#[path = "imu_decoder.rs"]
mod decoder;

pub use decoder::{ImuDecoder, ImuDecoderState, ImuStats};

use crate::error::{check, Error, Result};

/// First two bytes of every frame.
pub const SYNC: [u8; 2] = [0xA5, 0x5A];
/// The version this decoder reads; others (with a valid CRC) are skipped and counted.
pub const VERSION: u8 = 1;
/// Layout kind 1: acc x, y, z, gyr x, y, z, temperature (seven words).
pub const KIND_ACC_GYR_TEMP: u8 = 1;
/// Words of a kind-1 frame.
pub const N_WORDS: usize = 7;
/// Bytes of a version-1, kind-1 frame.
pub const FRAME_LEN: usize = 28;
/// Its length byte.
pub const LENGTH_V1: u8 = 23;
/// The smallest valid length byte (a header with no data words).
pub const MIN_LENGTH: u8 = 9;
/// Bytes of a frame whose length byte is `length`: sync, length, `length` bytes, CRC.
pub const fn frame_len(length: u8) -> usize {
    length as usize + 5
}
/// Rate of the timestamp clock, Hz (microseconds).
pub const TIME_HZ: f64 = 1e6;
/// Names of the kind-1 data words, in frame order; indices match `Frame::data`.
pub const DATA_FIELDS: [&str; N_WORDS] =
    ["acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z", "temp"];

/// One decoded version-1 frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    pub seq: u16,
    /// Device microsecond clock as sent (wraps every 2^32 µs ≈ 71.6 min).
    pub time_us: u32,
    /// The timestamp made continuous across wraps; `time_s = time_us_unwrapped / TIME_HZ`.
    pub time_us_unwrapped: i64,
    pub sensor_id: u8,
    /// Raw sensor counts in `DATA_FIELDS` order.
    pub data: [i16; N_WORDS],
    /// Position in the whole input stream of the frame's first (sync) byte.
    pub byte_offset: u64,
}

impl Frame {
    /// Host time of the sample, s, from the unwrapped device timestamp.
    pub fn time_s(&self) -> f64 {
        self.time_us_unwrapped as f64 / TIME_HZ
    }
}

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final XOR); check value
/// `crc16(b"123456789") == 0x29B1`.
pub fn crc16(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in bytes {
        crc ^= (b as u16) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// The 28 bytes of one version-1 frame.
pub fn encode_frame(
    seq: u16,
    time_us: u32,
    sensor_id: u8,
    data: &[i16; N_WORDS],
) -> [u8; FRAME_LEN] {
    let mut out = [0u8; FRAME_LEN];
    out[0..2].copy_from_slice(&SYNC);
    out[2] = LENGTH_V1;
    out[3] = VERSION;
    out[4..6].copy_from_slice(&seq.to_be_bytes());
    out[6..10].copy_from_slice(&time_us.to_be_bytes());
    out[10] = sensor_id;
    out[11] = KIND_ACC_GYR_TEMP;
    for (i, v) in data.iter().enumerate() {
        out[12 + 2 * i..14 + 2 * i].copy_from_slice(&v.to_be_bytes());
    }
    let crc = crc16(&out[2..FRAME_LEN - 2]);
    out[FRAME_LEN - 2..].copy_from_slice(&crc.to_be_bytes());
    out
}

/// Frames for a sequence of samples, the sequence counter counting up from `first_seq`
/// (wrapping), concatenated.
pub fn encode(
    first_seq: u16,
    time_us: &[u32],
    sensor_id: &[u8],
    data: &[[i16; N_WORDS]],
) -> Result<Vec<u8>> {
    check::same_len("time_us", time_us.len(), "data", data.len())?;
    check::same_len("sensor_id", sensor_id.len(), "data", data.len())?;
    let mut out = Vec::with_capacity(data.len() * FRAME_LEN);
    let mut seq = first_seq;
    for ((&t, &s), d) in time_us.iter().zip(sensor_id).zip(data) {
        out.extend_from_slice(&encode_frame(seq, t, s, d));
        seq = seq.wrapping_add(1);
    }
    Ok(out)
}

/// Decode a whole byte string: the streaming decoder fed once, then finished.
pub fn decode(bytes: &[u8]) -> (Vec<Frame>, ImuStats) {
    let mut dec = ImuDecoder::default();
    let mut frames = Vec::with_capacity(bytes.len() / FRAME_LEN);
    dec.feed(bytes, &mut frames);
    dec.finish(&mut frames);
    (frames, dec.stats())
}

/// An error naming a length byte that no frame can have.
pub fn check_length(length: u8) -> Result<()> {
    if length < MIN_LENGTH || !(length - MIN_LENGTH).is_multiple_of(2) {
        return Err(Error::format(format!(
            "length byte {length} is not 9 + 2n (a 9-byte header and 16-bit words)"
        )));
    }
    Ok(())
}

#[cfg(test)]
#[path = "imu_tests.rs"]
mod tests;
