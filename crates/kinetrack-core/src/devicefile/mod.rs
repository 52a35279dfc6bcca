//! Decoders of the files research wearables write (bytes in, arrays out, no I/O): Axivity
//! `.cwa`, ActiGraph `.gt3x` (log records and the older `activity.bin`), GENEActiv `.bin` and
//! Matrix `.BIN`. Each decoder is fed the file's bytes in chunks of any size and keeps only the
//! unfinished unit (block, record, page, packet) between calls, so a week of samples never has
//! to be in memory at once.
//!
//! Values come out in the device's units (acceleration in g, angular rate in deg/s), times as
//! integer nanoseconds of the device clock written as if it were UTC (the zone is metadata the
//! caller applies). A damaged unit is skipped and reported as an [`Issue`] naming it; decoding
//! goes on with the next one.

pub mod cwa;
pub mod geneactiv;
pub mod gt3x;
pub mod matrix;

/// Samples decoded from one chunk. `gyr_dps`, `temperature_c`, `light` and `filled` are
/// either empty (the device has no such channel) or one entry per sample.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DeviceSamples {
    /// Device clock, ns since 1970-01-01 as if the clock were UTC.
    pub time_ns: Vec<i64>,
    pub acc_g: Vec<[f64; 3]>,
    pub gyr_dps: Vec<[f64; 3]>,
    pub temperature_c: Vec<f64>,
    /// Light in the device's own units (CWA raw 10-bit, GENEActiv lux).
    pub light: Vec<f64>,
    /// True where the sample was not measured but filled in (ActiGraph idle-sleep periods).
    pub filled: Vec<bool>,
}

impl DeviceSamples {
    pub fn len(&self) -> usize {
        self.time_ns.len()
    }
    pub fn is_empty(&self) -> bool {
        self.time_ns.is_empty()
    }
}

/// A unit of the file that could not be decoded (or only in part), and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Issue {
    /// "block", "record", "page" or "packet".
    pub unit: &'static str,
    /// 0-based index of the unit in the file.
    pub index: u64,
    /// Byte offset of the unit in the file (for `.gt3x`: in `log.bin`).
    pub byte_offset: u64,
    pub message: String,
}

/// What one `feed`/`finish` call returns.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Decoded {
    pub samples: DeviceSamples,
    pub issues: Vec<Issue>,
}

pub(crate) const NS_PER_S: i64 = 1_000_000_000;

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's `days_from_civil`).
pub(crate) fn days_from_civil(year: i64, month: u32, day: u32) -> i64 {
    let y = if month <= 2 { year - 1 } else { year };
    let era = if y >= 0 { y } else { y - 399 } / 400;
    let yoe = y - era * 400;
    let m = month as i64;
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + day as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Seconds since 1970 of a civil date and time (no zone), or None if a field is out of range.
pub(crate) fn civil_to_unix_s(
    year: i64,
    month: u32,
    day: u32,
    hour: u32,
    minute: u32,
    second: u32,
) -> Option<i64> {
    if !(1..=12).contains(&month) || !(1..=31).contains(&day) || hour > 23 || minute > 59 {
        return None;
    }
    if second > 60 {
        return None;
    }
    Some(
        days_from_civil(year, month, day) * 86_400
            + hour as i64 * 3600
            + minute as i64 * 60
            + second as i64,
    )
}

/// The bytes a streaming decoder has to work on: what it kept from the last call followed by
/// `data` (moved into `joined`), or `data` itself when nothing was kept (no copy).
pub(crate) fn with_pending<'a>(
    pending: &mut Vec<u8>,
    data: &'a [u8],
    joined: &'a mut Vec<u8>,
) -> &'a [u8] {
    if pending.is_empty() {
        return data;
    }
    *joined = std::mem::take(pending);
    joined.extend_from_slice(data);
    joined
}

/// The `k`-th of the 12-bit big-endian packed values in `bytes` (ActiGraph), sign-extended;
/// needs `(k + 1) * 12 <= bytes.len() * 8` (a trailing partial value is not a value).
#[inline]
pub(crate) fn value_12bit(bytes: &[u8], k: usize) -> i32 {
    let bit = k * 12;
    let byte = bit / 8;
    let v = if bit.is_multiple_of(8) {
        ((bytes[byte] as u32) << 4) | ((bytes[byte + 1] as u32) >> 4)
    } else {
        (((bytes[byte] as u32) & 0x0f) << 8) | bytes[byte + 1] as u32
    };
    let v = v as i32;
    if v > 2047 {
        v - 4096
    } else {
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn civil_dates_match_known_unix_times() {
        assert_eq!(civil_to_unix_s(1970, 1, 1, 0, 0, 0), Some(0));
        // 2019-10-29T09:03:06Z
        assert_eq!(civil_to_unix_s(2019, 10, 29, 9, 3, 6), Some(1_572_339_786));
        assert_eq!(civil_to_unix_s(2000, 2, 29, 0, 0, 0), Some(951_782_400));
        assert_eq!(civil_to_unix_s(2019, 13, 1, 0, 0, 0), None);
    }

    #[test]
    fn unpack_12bit_matches_the_actigraph_example() {
        // GT3X format documentation, Activity record example: Y=6, X=8, Z=-323.
        let bytes = [0x00, 0x60, 0x08, 0xEB, 0xD0];
        let v: Vec<i32> = (0..3).map(|k| value_12bit(&bytes, k)).collect();
        assert_eq!(v, [6, 8, -323]);
    }
}

#[cfg(test)]
mod fuzz {
    //! Arbitrary bytes, and real-looking files cut and flipped anywhere, never make a decoder
    //! panic (a panic would cross into Python) or invent non-finite values.
    use super::*;
    use proptest::prelude::*;

    fn check(d: &Decoded) {
        let s = &d.samples;
        assert_eq!(s.acc_g.len(), s.time_ns.len());
        assert!(s.acc_g.iter().all(|r| r.iter().all(|v| v.is_finite())));
        assert!(s.gyr_dps.is_empty() || s.gyr_dps.len() == s.time_ns.len());
    }

    fn run_all(bytes: &[u8], split: usize) {
        let (a, b) = bytes.split_at(split.min(bytes.len()));
        let mut c = cwa::CwaDecoder::new(Some(2000.0));
        let mut g = gt3x::LogDecoder::new(30, 256.0);
        let mut n = gt3x::ActivityBinDecoder::new(0, 30.0, 341.0);
        let cal = geneactiv::Calibration {
            gain: [25_000.0; 3],
            offset: [0.0; 3],
            volts: 300.0,
            lux: 800.0,
        };
        let mut p = geneactiv::PageDecoder::new(cal, 0);
        let mut m = matrix::PacketDecoder::new(matrix::MatrixHeader {
            declared_packets: 1,
            acc_range_g: 8.0,
            gyro_range_dps: 2000.0,
        });
        for part in [a, b] {
            check(&c.feed(part));
            check(&g.feed(part));
            check(&n.feed(part));
            check(&p.feed(part));
            check(&m.feed(part));
        }
        check(&c.finish());
        check(&g.finish());
        check(&n.finish());
        check(&p.finish());
        check(&m.finish());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..3000), split in 0usize..3000) {
            run_all(&bytes, split);
        }

        #[test]
        fn headers_with_random_bodies_never_panic(
            body in proptest::collection::vec(any::<u8>(), 0..2000),
            kind in 0usize..4,
            split in 0usize..2000,
        ) {
            let mut bytes: Vec<u8> = match kind {
                0 => b"AX\xfc\x01".to_vec(),
                1 => vec![0x1e, 0x1a, 0, 0, 0, 0, 0xb4, 0x00],
                2 => b"Recorded Data\r\nx\r\nx\r\nPage Time:2019-05-21 16:16:43:500\r\nx\r\nTemperature:2\r\nx\r\nx\r\nMeasurement Frequency:1e-300\r\n".to_vec(),
                _ => b"MDTCPACK".to_vec(),
            };
            bytes.extend(body);
            run_all(&bytes, split);
        }
    }
}
