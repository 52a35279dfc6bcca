//! Axivity `.cwa` (AX3 accelerometer, AX6 accelerometer + gyroscope): a 1024-byte header then
//! 512-byte data blocks (OpenMovement `cwa.h`). Each data block carries its own rate, scale,
//! packed timestamp and checksum; a block whose checksum fails or that is not a data block is
//! skipped and reported, and a jump in the block sequence counter is reported as missing
//! blocks.
//!
//! Timing follows the format: the whole-second block timestamp plus the 15-bit fraction
//! applies to sample `timestampOffset + fraction * rate`; the other samples of the block sit at
//! the configured interval from it (the placement of actfast and OpenMovement's converter).

use super::{civil_to_unix_s, Decoded, DeviceSamples, Issue, NS_PER_S};
use crate::error::{Error, Result};

pub const HEADER_LEN: usize = 1024;
pub const BLOCK_LEN: usize = 512;

/// The file header's fields kinetrack uses.
#[derive(Debug, Clone, PartialEq)]
pub struct CwaHeader {
    pub hardware_type: u8,
    pub device_id: u32,
    pub session_id: u32,
    pub rate_hz: f64,
    pub range_g: f64,
    /// Gyroscope range in deg/s when the header configures one (AX6), else None.
    pub gyro_range_dps: Option<f64>,
    pub firmware_revision: u8,
    /// Minutes east of UTC if the header states it (it is usually -1 = unknown).
    pub time_zone_min: Option<i16>,
    /// The 448-byte annotation, trailing padding removed.
    pub annotation: String,
}

/// Sample rate (Hz) and range (±g) of a rate code.
pub fn rate_code(code: u8) -> (f64, f64) {
    let rate = 3200.0 / f64::from(1u32 << (15 - (code & 0x0f).min(15)));
    let range = f64::from(16u32 >> (code >> 6));
    (rate, range)
}

/// True when `bytes` starts like a CWA file (header "MD" with length 1020).
pub fn looks_like(bytes: &[u8]) -> bool {
    bytes.len() >= 4 && &bytes[0..2] == b"MD" && u16::from_le_bytes([bytes[2], bytes[3]]) == 1020
}

pub fn parse_header(bytes: &[u8]) -> Result<CwaHeader> {
    if bytes.len() < HEADER_LEN {
        return Err(Error::format(format!(
            "a CWA header is {HEADER_LEN} bytes; got {}",
            bytes.len()
        )));
    }
    if !looks_like(bytes) {
        return Err(Error::format(
            "not a CWA file: the header does not start with \"MD\" and length 1020",
        ));
    }
    let u16at = |o: usize| u16::from_le_bytes([bytes[o], bytes[o + 1]]);
    let mut device_id = u32::from(u16at(5));
    let upper = u16at(11);
    if upper != 0xffff {
        device_id |= u32::from(upper) << 16;
    }
    let (rate_hz, range_g) = rate_code(bytes[36]);
    let sensor_config = bytes[35];
    let gyro_range_dps = if sensor_config == 0 || sensor_config == 0xff {
        None
    } else {
        Some(8000.0 / f64::from(1u32 << (sensor_config & 0x0f)))
    };
    let tz = u16at(42) as i16;
    let annotation: Vec<u8> = bytes[64..512].to_vec();
    let annotation = String::from_utf8_lossy(&annotation)
        .trim_end_matches([' ', '\0', '\u{ff}', '\u{fffd}'])
        .to_string();
    Ok(CwaHeader {
        hardware_type: bytes[4],
        device_id,
        session_id: u32::from_le_bytes([bytes[7], bytes[8], bytes[9], bytes[10]]),
        rate_hz,
        range_g,
        gyro_range_dps,
        firmware_revision: bytes[41],
        time_zone_min: if tz == -1 { None } else { Some(tz) },
        annotation,
    })
}

/// Packed CWA timestamp → seconds since 1970 (device clock as if UTC).
pub fn unpack_timestamp(v: u32) -> Option<i64> {
    civil_to_unix_s(
        i64::from((v >> 26) & 0x3f) + 2000,
        (v >> 22) & 0x0f,
        (v >> 17) & 0x1f,
        (v >> 12) & 0x1f,
        (v >> 6) & 0x3f,
        v & 0x3f,
    )
}

/// Streaming decoder of the data blocks (feed the bytes after the 1024-byte header).
#[derive(Debug, Clone, Default)]
pub struct CwaDecoder {
    pending: Vec<u8>,
    block_index: u64,
    last_sequence: Option<u32>,
    gyro_range_dps: Option<f64>,
}

impl CwaDecoder {
    /// `header_gyro_range_dps`: the header's gyroscope range, used when a block does not state
    /// its own gyro scale.
    pub fn new(header_gyro_range_dps: Option<f64>) -> Self {
        CwaDecoder {
            gyro_range_dps: header_gyro_range_dps,
            ..Default::default()
        }
    }

    /// Blocks decoded or skipped so far.
    pub fn blocks(&self) -> u64 {
        self.block_index
    }

    pub fn feed(&mut self, data: &[u8]) -> Decoded {
        let mut out = Decoded::default();
        let mut start = 0;
        if !self.pending.is_empty() {
            let need = BLOCK_LEN - self.pending.len();
            if data.len() < need {
                self.pending.extend_from_slice(data);
                return out;
            }
            let mut block = std::mem::take(&mut self.pending);
            block.extend_from_slice(&data[..need]);
            self.block(&block, &mut out);
            start = need;
        }
        let rest = &data[start..];
        // At most 120 samples a block: reserve once instead of growing the vectors.
        let room = (rest.len() / BLOCK_LEN + 1) * 120;
        let s = &mut out.samples;
        s.time_ns.reserve(room);
        s.acc_g.reserve(room);
        s.temperature_c.reserve(room);
        s.light.reserve(room);
        if self.gyro_range_dps.is_some() {
            s.gyr_dps.reserve(room / 3); // 40 samples a block with a gyroscope
        }
        let mut chunks = rest.chunks_exact(BLOCK_LEN);
        for block in &mut chunks {
            self.block(block, &mut out);
        }
        self.pending.extend_from_slice(chunks.remainder());
        out
    }

    /// End of file: a partial last block is reported.
    pub fn finish(&mut self) -> Decoded {
        let mut out = Decoded::default();
        if !self.pending.is_empty() {
            out.issues.push(Issue {
                unit: "block",
                index: self.block_index,
                byte_offset: self.offset(self.block_index),
                message: format!(
                    "the file ends inside block {}: {} of {BLOCK_LEN} bytes",
                    self.block_index,
                    self.pending.len()
                ),
            });
            self.pending.clear();
        }
        out
    }

    fn offset(&self, index: u64) -> u64 {
        HEADER_LEN as u64 + index * BLOCK_LEN as u64
    }

    fn block(&mut self, b: &[u8], out: &mut Decoded) {
        let index = self.block_index;
        self.block_index += 1;
        let offset = self.offset(index);
        let issue = |message: String| Issue {
            unit: "block",
            index,
            byte_offset: offset,
            message,
        };
        if b.iter().all(|&x| x == 0xff) || b.iter().all(|&x| x == 0) {
            return; // erased flash after the last recorded block
        }
        if &b[0..2] != b"AX" {
            out.issues.push(issue(format!(
                "block {index} at byte {offset} is not a data block (starts with {:02x} {:02x}); skipped",
                b[0], b[1]
            )));
            return;
        }
        let sum = b.chunks_exact(2).fold(0u16, |s, w| {
            s.wrapping_add(u16::from_le_bytes([w[0], w[1]]))
        });
        if sum != 0 {
            out.issues.push(issue(format!(
                "block {index} at byte {offset}: checksum fails (word sum 0x{sum:04x}); its samples are skipped"
            )));
            // Reported here, so the sequence check does not count it again as missing.
            self.last_sequence = self.last_sequence.map(|s| s.wrapping_add(1));
            return;
        }
        let u16at = |o: usize| u16::from_le_bytes([b[o], b[o + 1]]);
        let sequence = u32::from_le_bytes([b[10], b[11], b[12], b[13]]);
        if let Some(prev) = self.last_sequence {
            if sequence > prev.wrapping_add(1) {
                out.issues.push(issue(format!(
                    "block {index} at byte {offset}: sequence jumps from {prev} to {sequence}; {} blocks are missing",
                    sequence - prev - 1
                )));
            }
        }
        self.last_sequence = Some(sequence);
        let Some(t_s) = unpack_timestamp(u32::from_le_bytes([b[14], b[15], b[16], b[17]])) else {
            out.issues.push(issue(format!(
                "block {index} at byte {offset}: the timestamp is not a valid date; skipped"
            )));
            return;
        };
        let light_scale = u16at(18);
        let temperature_raw = u16at(20) & 0x03ff;
        let rate = b[24];
        let axes_bps = b[25];
        let ts_offset = i64::from(u16at(26) as i16);
        let count = usize::from(u16at(28));
        let n_axes = usize::from(axes_bps >> 4);
        let packed = axes_bps & 0x0f == 0;
        if !packed && axes_bps & 0x0f != 2 || !(n_axes == 3 || n_axes == 6 || n_axes == 9) {
            out.issues.push(issue(format!(
                "block {index} at byte {offset}: unknown sample layout 0x{axes_bps:02x}; skipped"
            )));
            return;
        }
        let bytes_per_sample = if packed { 4 } else { 2 * n_axes };
        let capacity = 480 / bytes_per_sample;
        let n = count.min(capacity);
        if count > capacity {
            out.issues.push(issue(format!(
                "block {index} at byte {offset}: claims {count} samples, room for {capacity}; {capacity} read"
            )));
        }
        let ns_per_sample = 312_500i64 << (15 - i64::from(rate & 0x0f).min(15));
        let rate_hz = NS_PER_S / ns_per_sample.max(1);
        let fractional = u16at(4);
        let mut shift = ts_offset;
        let mut frac_ns = 0i64;
        if fractional & 0x8000 != 0 {
            let f = i64::from(fractional & 0x7fff) << 1;
            shift += (f * rate_hz) >> 16;
            frac_ns = (f * NS_PER_S) >> 16;
        }
        let origin_ns = t_s * NS_PER_S + frac_ns;
        let acc_code = (light_scale >> 13) & 0x07;
        let (_, range_g) = rate_code(rate);
        let acc_scale = if packed || n_axes == 3 && acc_code == 0 {
            1.0 / 256.0
        } else if acc_code != 0 {
            1.0 / f64::from(1u32 << (8 + acc_code))
        } else {
            range_g / 32768.0
        };
        let gyro_code = (light_scale >> 10) & 0x07;
        let gyro_scale = if gyro_code != 0 {
            8000.0 / f64::from(1u32 << gyro_code) / 32768.0
        } else {
            self.gyro_range_dps.unwrap_or(2000.0) / 32768.0
        };
        let temperature_c = f64::from(temperature_raw) * 75.0 / 256.0 - 50.0;
        let light = f64::from(light_scale & 0x03ff);
        let s: &mut DeviceSamples = &mut out.samples;
        // One pass per channel over exact-size iterators: no per-sample layout branch or
        // capacity check.
        let samples = b[30..510].chunks_exact(bytes_per_sample).take(n);
        s.time_ns
            .extend((0..n as i64).map(|i| origin_ns + (i - shift) * ns_per_sample));
        let i16at = |c: &[u8], o: usize| f64::from(i16::from_le_bytes([c[o], c[o + 1]]));
        if packed {
            s.acc_g.extend(samples.map(|c| {
                let v = u32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                let e = (v >> 30) as i32;
                let axis = |bits: u32| {
                    let raw = (bits & 0x3ff) as i32;
                    let signed = if raw >= 512 { raw - 1024 } else { raw };
                    f64::from(signed << e) * acc_scale
                };
                [axis(v), axis(v >> 10), axis(v >> 20)]
            }));
        } else if n_axes == 3 {
            s.acc_g.extend(samples.map(|c| {
                [
                    i16at(c, 0) * acc_scale,
                    i16at(c, 2) * acc_scale,
                    i16at(c, 4) * acc_scale,
                ]
            }));
        } else {
            s.gyr_dps.extend(samples.clone().map(|c| {
                [
                    i16at(c, 0) * gyro_scale,
                    i16at(c, 2) * gyro_scale,
                    i16at(c, 4) * gyro_scale,
                ]
            }));
            s.acc_g.extend(samples.map(|c| {
                [
                    i16at(c, 6) * acc_scale,
                    i16at(c, 8) * acc_scale,
                    i16at(c, 10) * acc_scale,
                ]
            }));
        }
        s.temperature_c
            .resize(s.temperature_c.len() + n, temperature_c);
        s.light.resize(s.light.len() + n, light);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn block(seq: u32, count: u16) -> Vec<u8> {
        let mut b = vec![0u8; BLOCK_LEN];
        b[0..2].copy_from_slice(b"AX");
        b[2..4].copy_from_slice(&508u16.to_le_bytes());
        b[10..14].copy_from_slice(&seq.to_le_bytes());
        // 2020-01-02 03:04:05
        let ts: u32 = (20 << 26) | (1 << 22) | (2 << 17) | (3 << 12) | (4 << 6) | 5;
        b[14..18].copy_from_slice(&ts.to_le_bytes());
        b[24] = 0x4a; // 100 Hz, ±8 g
        b[25] = 0x32; // 3 axes, int16
        b[28..30].copy_from_slice(&count.to_le_bytes());
        for i in 0..usize::from(count) {
            let o = 30 + i * 6;
            b[o..o + 2].copy_from_slice(&(256i16).to_le_bytes());
            b[o + 4..o + 6].copy_from_slice(&(-512i16).to_le_bytes());
        }
        let sum = b[..510].chunks_exact(2).fold(0u16, |s, w| {
            s.wrapping_add(u16::from_le_bytes([w[0], w[1]]))
        });
        b[510..512].copy_from_slice(&(0u16.wrapping_sub(sum)).to_le_bytes());
        b
    }

    #[test]
    fn decodes_blocks_in_any_chunking_and_reports_damage() {
        let mut file = block(0, 80);
        file.extend(block(1, 80));
        let mut bad = block(2, 80);
        bad[100] ^= 0x55;
        file.extend(bad);
        file.extend(block(5, 80));
        let mut one = CwaDecoder::new(None);
        let a = one.feed(&file);
        let mut split = CwaDecoder::new(None);
        let mut b = Decoded::default();
        for c in file.chunks(37) {
            let d = split.feed(c);
            b.samples.time_ns.extend(d.samples.time_ns);
            b.samples.acc_g.extend(d.samples.acc_g);
            b.issues.extend(d.issues);
        }
        assert_eq!(a.samples.time_ns, b.samples.time_ns);
        assert_eq!(a.samples.acc_g, b.samples.acc_g);
        assert_eq!(a.samples.len(), 240);
        assert_eq!(a.samples.acc_g[0], [1.0, 0.0, -2.0]);
        assert_eq!(a.samples.time_ns[0], 1_577_934_245 * NS_PER_S);
        assert_eq!(a.samples.time_ns[1] - a.samples.time_ns[0], 10_000_000);
        assert_eq!(a.issues.len(), 2);
        assert!(a.issues[0].message.contains("checksum"));
        assert_eq!(a.issues[0].index, 2);
        assert!(a.issues[1]
            .message
            .contains("from 2 to 5; 2 blocks are missing"));
        assert!(split.finish().issues.is_empty());
        let mut part = CwaDecoder::new(None);
        part.feed(&file[..700]);
        assert!(part.finish().issues[0]
            .message
            .contains("ends inside block 1"));
    }

    #[test]
    fn rate_codes() {
        assert_eq!(rate_code(0x4b), (200.0, 8.0));
        assert_eq!(rate_code(0x0a), (100.0, 16.0));
    }
}
