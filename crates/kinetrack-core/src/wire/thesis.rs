//! The thesis 22-byte packet (Nelson 2005, Table 5.1; firmware in Appendix C.1).
//!
//! Eleven big-endian u16 words: the 512 Hz sleep-timer tick (wraps every 128 s), nine 13-bit
//! data fields in the firmware's multiplexer order (yaw rate, z-acc, y-acc, pitch temperature,
//! roll rate, roll temperature, x-acc, pitch rate, yaw temperature), then the sync word 0xFFFF.
//! There is no checksum: the sync word and the 13-bit limit are the only integrity checks, so
//! the decoder validates every candidate against both (see `decoder` and `docs/wire-thesis.md`).

mod decoder;
mod timing;

pub use decoder::{DecoderParams, DecoderState, DecoderStats, ThesisDecoder};
pub use timing::{TickState, TICK_HISTORY};

use crate::error::{check, Error, Result};

/// Bytes per packet.
pub const FRAME_LEN: usize = 22;
/// The sync word that closes every packet.
pub const SYNC: u16 = 0xFFFF;
/// Largest value of a 13-bit data field.
pub const DATA_MAX: u16 = 0x1FFF;
/// Rate of the device's tick counter, Hz.
pub const TICK_HZ: f64 = 512.0;
/// Number of data fields per packet.
pub const N_DATA: usize = 9;
/// Data field names in packet order (Table 5.1); indices match `Frame::data`.
pub const DATA_FIELDS: [&str; N_DATA] = [
    "yaw_rate",
    "acc_z",
    "acc_y",
    "temp_pitch",
    "roll_rate",
    "temp_roll",
    "acc_x",
    "pitch_rate",
    "temp_yaw",
];

/// One decoded packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Frame {
    /// Raw 16-bit tick as sent.
    pub tick: u16,
    /// Tick made continuous across wraps; `time_s = tick_unwrapped / TICK_HZ`.
    pub tick_unwrapped: i64,
    /// The nine data fields in packet order (`DATA_FIELDS`), counts 0..=0x1FFF.
    pub data: [u16; N_DATA],
    /// Position in the whole input stream of the frame's first byte.
    pub byte_offset: u64,
}

impl Frame {
    /// Host time of the sample, s, from the unwrapped device tick.
    pub fn time_s(&self) -> f64 {
        self.tick_unwrapped as f64 / TICK_HZ
    }
}

/// The 22 bytes of one packet. Errors if a data field does not fit in 13 bits (the device
/// cannot send it, and a decoder would reject it).
pub fn encode_frame(tick: u16, data: &[u16; N_DATA]) -> Result<[u8; FRAME_LEN]> {
    let mut out = [0u8; FRAME_LEN];
    out[0..2].copy_from_slice(&tick.to_be_bytes());
    for (i, &v) in data.iter().enumerate() {
        if v > DATA_MAX {
            return Err(Error::value(format!(
                "data field {i} ({}) is {v} (0x{v:04X}); the thesis packet carries 13-bit fields \
                 (at most {DATA_MAX} = 0x1FFF)",
                DATA_FIELDS[i]
            )));
        }
        out[2 + 2 * i..4 + 2 * i].copy_from_slice(&v.to_be_bytes());
    }
    out[20..22].copy_from_slice(&SYNC.to_be_bytes());
    Ok(out)
}

/// Packets for a sequence of samples, concatenated.
pub fn encode(ticks: &[u16], data: &[[u16; N_DATA]]) -> Result<Vec<u8>> {
    check::same_len("ticks", ticks.len(), "data", data.len())?;
    let mut out = Vec::with_capacity(ticks.len() * FRAME_LEN);
    for (i, (&t, d)) in ticks.iter().zip(data).enumerate() {
        let frame = encode_frame(t, d).map_err(|e| Error::value(format!("sample {i}: {e}")))?;
        out.extend_from_slice(&frame);
    }
    Ok(out)
}

/// Decode a whole byte string with default parameters: the streaming decoder fed once, then
/// finished (same code path as streaming).
pub fn decode(bytes: &[u8]) -> (Vec<Frame>, DecoderStats) {
    let mut dec = ThesisDecoder::default();
    let mut frames = Vec::with_capacity(bytes.len() / FRAME_LEN);
    dec.feed(bytes, &mut frames);
    dec.finish(&mut frames);
    (frames, dec.stats())
}

/// `decode` with explicit parameters (validated).
pub fn decode_with(params: DecoderParams, bytes: &[u8]) -> Result<(Vec<Frame>, DecoderStats)> {
    let mut dec = ThesisDecoder::new(params)?;
    let mut frames = Vec::with_capacity(bytes.len() / FRAME_LEN);
    dec.feed(bytes, &mut frames);
    dec.finish(&mut frames);
    Ok((frames, dec.stats()))
}

/// A 22-byte window that could be a packet: sync at its end, nine data high bytes ≤ 0x1F.
/// The tick is unconstrained. Branch-free so the locked fast path stays a tight loop.
#[inline(always)]
pub(crate) fn well_formed(w: &[u8; FRAME_LEN]) -> bool {
    let high = w[2] | w[4] | w[6] | w[8] | w[10] | w[12] | w[14] | w[16] | w[18];
    (high <= 0x1F) & (w[20] == 0xFF) & (w[21] == 0xFF)
}

#[inline(always)]
pub(crate) fn parse(w: &[u8; FRAME_LEN]) -> (u16, [u16; N_DATA]) {
    let tick = u16::from_be_bytes([w[0], w[1]]);
    let mut data = [0u16; N_DATA];
    for (i, d) in data.iter_mut().enumerate() {
        *d = u16::from_be_bytes([w[2 + 2 * i], w[3 + 2 * i]]);
    }
    (tick, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodes_table_5_1_layout() {
        let f = encode_frame(0x1234, &[0, 1, 2, 3, 4, 5, 6, 7, 0x1FFF]).unwrap();
        assert_eq!(
            f,
            [0x12, 0x34, 0, 0, 0, 1, 0, 2, 0, 3, 0, 4, 0, 5, 0, 6, 0, 7, 0x1F, 0xFF, 0xFF, 0xFF]
        );
        assert!(well_formed(&f));
        assert_eq!(parse(&f), (0x1234, [0, 1, 2, 3, 4, 5, 6, 7, 0x1FFF]));
    }

    #[test]
    fn rejects_fields_wider_than_13_bits() {
        let e = encode_frame(0, &[0, 0, 0x2000, 0, 0, 0, 0, 0, 0]).unwrap_err();
        assert!(
            e.message.contains("acc_y") && e.message.contains("13-bit"),
            "{}",
            e.message
        );
        let e = encode(&[0, 1], &[[0; 9], [0, 0, 0, 0, 0, 0, 0, 0, 0xFFFF]]).unwrap_err();
        assert!(e.message.starts_with("sample 1"), "{}", e.message);
        let e = encode(&[0, 1], &[[0; 9]]).unwrap_err();
        assert_eq!(e.kind, crate::ErrorKind::Shape);
    }

    #[test]
    fn well_formed_checks_every_high_byte_and_the_sync() {
        let good = encode_frame(0xFFFF, &[0x1FFF; 9]).unwrap();
        assert!(well_formed(&good));
        for i in 0..9 {
            let mut bad = good;
            bad[2 + 2 * i] = 0x20;
            assert!(!well_formed(&bad), "high byte of field {i}");
        }
        for i in [20, 21] {
            let mut bad = good;
            bad[i] = 0xFE;
            assert!(!well_formed(&bad), "sync byte {i}");
        }
    }
}
