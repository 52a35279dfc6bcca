//! ActiGraph `.gt3x` payloads (the zip archive is opened by the caller): the `log.bin` record
//! stream of current devices (GT3X format documentation, actigraph/GT3X-File-Format) and the
//! `activity.bin` sample stream of the older GT3X+ layout (NEO/MRA firmware ≤ 2.5.0).
//!
//! `log.bin` records: 0x1E, type, u32 timestamp (device clock, s), u16 payload size, payload,
//! checksum (one's complement of the XOR of header and payload). ACTIVITY (0x00) holds one
//! second of 12-bit packed samples in Y, X, Z order; ACTIVITY2 (0x1A) little-endian int16 in
//! X, Y, Z order; a 1-byte activity payload is a USB event, not data. EVENT (0x03) payload
//! 0x08 / 0x09 marks entering / leaving idle sleep mode: the seconds from the last stored
//! second to the exit are filled with the last sample, flagged `filled` (the convention of
//! pygt3x and ActiLife). A record whose checksum fails is skipped and reported.

use super::{value_12bit, with_pending, Decoded, Issue, NS_PER_S};

const SEPARATOR: u8 = 0x1e;
const HEADER: usize = 8;
const ACTIVITY: u8 = 0x00;
const EVENT: u8 = 0x03;
const ACTIVITY2: u8 = 0x1a;
/// Longest idle sleep filled in; a longer one is a damaged timestamp, reported and not filled
/// (it would otherwise fill years of samples).
pub const MAX_IDLE_FILL_S: u32 = 31 * 86_400;
/// Largest payload kinetrack accepts before calling a header damaged (real records are < 2 KiB
/// except metadata).
const MAX_PAYLOAD: usize = 65_535;

/// Streaming decoder of `log.bin`.
#[derive(Debug, Clone)]
pub struct LogDecoder {
    rate_hz: u32,
    scale_counts_per_g: f64,
    pending: Vec<u8>,
    consumed: u64,
    record_index: u64,
    idle_since: Option<u32>,
    last_second: Option<u32>,
    last_values: Option<[f64; 3]>,
    last_timestamp: Option<u32>,
    resyncing: bool,
    record_offset: u64,
    /// `i * 1 s / rate` in ns for the samples of one second.
    offsets_ns: Vec<i64>,
}

impl LogDecoder {
    pub fn new(rate_hz: u32, scale_counts_per_g: f64) -> Self {
        let rate = i64::from(rate_hz.max(1));
        LogDecoder {
            offsets_ns: (0..rate).map(|i| i * NS_PER_S / rate).collect(),
            rate_hz: rate_hz.max(1),
            scale_counts_per_g,
            pending: Vec::new(),
            consumed: 0,
            record_index: 0,
            idle_since: None,
            last_second: None,
            last_values: None,
            last_timestamp: None,
            resyncing: false,
            record_offset: 0,
        }
    }

    pub fn records(&self) -> u64 {
        self.record_index
    }

    pub fn feed(&mut self, data: &[u8]) -> Decoded {
        let mut out = Decoded::default();
        let mut joined = Vec::new();
        let buf = with_pending(&mut self.pending, data, &mut joined);
        // Stored samples take at least 4.5 bytes each (12-bit ACTIVITY): reserve for them
        // once (idle-sleep fill grows the vectors further).
        let room = buf.len() * 2 / 9;
        let s = &mut out.samples;
        s.time_ns.reserve(room);
        s.acc_g.reserve(room);
        s.filled.reserve(room);
        let mut pos = 0usize;
        while pos < buf.len() {
            if buf[pos] != SEPARATOR {
                let skip_from = pos;
                while pos < buf.len() && buf[pos] != SEPARATOR {
                    pos += 1;
                }
                if pos == buf.len() && buf[skip_from..].iter().all(|&b| b == 0) {
                    // Zero padding at the end of log.bin, or a record still to come: decide
                    // when more bytes arrive or at finish.
                    pos = skip_from;
                    break;
                }
                if !self.resyncing {
                    out.issues.push(Issue {
                        unit: "record",
                        index: self.record_index,
                        byte_offset: self.consumed + skip_from as u64,
                        message: format!(
                            "log.bin byte {}: no record separator after record {}; bytes skipped to the next separator",
                            self.consumed + skip_from as u64,
                            self.record_index
                        ),
                    });
                    self.resyncing = true;
                }
                continue;
            }
            if buf.len() - pos < HEADER {
                break;
            }
            let size = usize::from(u16::from_le_bytes([buf[pos + 6], buf[pos + 7]]));
            if size > MAX_PAYLOAD || buf.len() - pos < HEADER + size + 1 {
                break;
            }
            let rec = &buf[pos..pos + HEADER + size + 1];
            let xor = rec[..HEADER + size].iter().fold(0u8, |a, &b| a ^ b);
            let offset = self.consumed + pos as u64;
            if !xor != rec[HEADER + size] {
                let end = pos + HEADER + size + 1;
                let size_plausible = end == buf.len() || buf[end] == SEPARATOR;
                if !self.resyncing {
                    out.issues.push(Issue {
                        unit: "record",
                        index: self.record_index,
                        byte_offset: offset,
                        message: format!(
                            "log.bin record {} at byte {offset} (type 0x{:02x}): checksum fails; skipped",
                            self.record_index, rec[1]
                        ),
                    });
                    self.record_index += 1;
                }
                if size_plausible {
                    pos = end;
                    self.resyncing = false;
                } else {
                    // A damaged size would swallow good records: resume at the next separator.
                    pos += 1;
                    self.resyncing = true;
                }
                continue;
            }
            self.resyncing = false;
            let kind = rec[1];
            let ts = u32::from_le_bytes([rec[2], rec[3], rec[4], rec[5]]);
            self.record_offset = offset;
            self.record(kind, ts, &rec[HEADER..HEADER + size], &mut out);
            self.record_index += 1;
            pos += HEADER + size + 1;
        }
        self.consumed += pos as u64;
        self.pending = buf[pos..].to_vec();
        out
    }

    /// End of `log.bin`: an idle sleep still open is filled to the last record's time; a
    /// partial record is reported.
    pub fn finish(&mut self) -> Decoded {
        let mut out = Decoded::default();
        if self.idle_since.is_some() {
            if let Some(end) = self.last_timestamp {
                self.fill_to(end, &mut out);
            }
            self.idle_since = None;
        }
        if self.pending.iter().all(|&b| b == 0) {
            self.pending.clear(); // zero padding after the last record
        }
        if !self.pending.is_empty() {
            out.issues.push(Issue {
                unit: "record",
                index: self.record_index,
                byte_offset: self.consumed,
                message: format!(
                    "log.bin ends inside record {} ({} bytes at byte {})",
                    self.record_index,
                    self.pending.len(),
                    self.consumed
                ),
            });
            self.pending.clear();
        }
        out
    }

    fn fill_to(&mut self, end_s: u32, out: &mut Decoded) {
        let (Some(last), Some(values)) = (self.last_second, self.last_values) else {
            return;
        };
        let first = last.saturating_add(1);
        if end_s <= first {
            return;
        }
        if end_s - first > MAX_IDLE_FILL_S {
            out.issues.push(Issue {
                unit: "record",
                index: self.record_index,
                byte_offset: self.record_offset,
                message: format!(
                    "log.bin record {} at byte {}: idle sleep of {} s (more than {} days) not filled; its end time looks damaged",
                    self.record_index,
                    self.record_offset,
                    end_s - first,
                    MAX_IDLE_FILL_S / 86_400
                ),
            });
            return;
        }
        for sec in first..end_s {
            self.fill_second(sec, values, out);
        }
        self.last_second = Some(end_s - 1);
    }

    /// Times and flags of the last `n` samples in `out`, which are of second `sec`.
    fn time_second(&self, sec: u32, n: usize, filled: bool, out: &mut Decoded) {
        let s = &mut out.samples;
        let base = i64::from(sec) * NS_PER_S;
        for i in 0..n {
            let offset = match self.offsets_ns.get(i) {
                Some(&o) => o,
                None => i as i64 * NS_PER_S / i64::from(self.rate_hz),
            };
            s.time_ns.push(base + offset);
        }
        s.filled.resize(s.filled.len() + n, filled);
    }

    /// One second of the last stored sample, marked filled.
    fn fill_second(&self, sec: u32, values: [f64; 3], out: &mut Decoded) {
        let n = self.rate_hz as usize;
        let s = &mut out.samples;
        s.acc_g.resize(s.acc_g.len() + n, values);
        self.time_second(sec, n, true, out);
    }

    fn record(&mut self, kind: u8, ts: u32, payload: &[u8], out: &mut Decoded) {
        self.last_timestamp = Some(ts);
        match kind {
            EVENT if payload == [0x08] => {
                self.idle_since = Some(ts);
            }
            EVENT if payload == [0x09] && self.idle_since.is_some() => {
                self.idle_since = None;
                self.fill_to(ts, out);
            }
            ACTIVITY | ACTIVITY2 if payload.len() > 1 => {
                let k = self.scale_counts_per_g;
                let acc = &mut out.samples.acc_g;
                let before = acc.len();
                if kind == ACTIVITY {
                    // Y, X, Z
                    let values = payload.len() * 8 / 12;
                    for j in (0..values / 3).map(|j| 3 * j) {
                        acc.push([
                            f64::from(value_12bit(payload, j + 1)) / k,
                            f64::from(value_12bit(payload, j)) / k,
                            f64::from(value_12bit(payload, j + 2)) / k,
                        ]);
                    }
                } else {
                    for c in payload.chunks_exact(6) {
                        let a = |o: usize| f64::from(i16::from_le_bytes([c[o], c[o + 1]])) / k;
                        acc.push([a(0), a(2), a(4)]);
                    }
                }
                let n = acc.len() - before;
                if n == 0 {
                    return;
                }
                self.last_values = acc.last().copied();
                self.idle_since = None;
                self.time_second(ts, n, false, out);
                self.last_second = Some(ts);
            }
            _ => {}
        }
    }
}

/// Streaming decoder of the older layout's `activity.bin`: 12-bit packed samples (Y, X, Z)
/// back to back from the start time at the configured rate.
#[derive(Debug, Clone)]
pub struct ActivityBinDecoder {
    start_ns: i64,
    rate_hz: f64,
    scale_counts_per_g: f64,
    pending: Vec<u8>,
    samples: u64,
}

impl ActivityBinDecoder {
    pub fn new(start_ns: i64, rate_hz: f64, scale_counts_per_g: f64) -> Self {
        ActivityBinDecoder {
            start_ns,
            rate_hz,
            scale_counts_per_g,
            pending: Vec::new(),
            samples: 0,
        }
    }

    /// Two samples are 9 bytes; whole pairs are decoded, the rest waits for more bytes.
    pub fn feed(&mut self, data: &[u8]) -> Decoded {
        self.pending.extend_from_slice(data);
        let whole = self.pending.len() / 9 * 9;
        let out = self.decode(whole);
        self.pending.drain(..whole);
        out
    }

    /// End of the stream: a final single sample (odd count) is decoded.
    pub fn finish(&mut self) -> Decoded {
        let n = self.pending.len();
        let out = self.decode(n);
        self.pending.clear();
        out
    }

    fn decode(&mut self, n_bytes: usize) -> Decoded {
        let mut out = Decoded::default();
        let k = self.scale_counts_per_g;
        let bytes = &self.pending[..n_bytes];
        let n = n_bytes * 8 / 12 / 3;
        out.samples.time_ns.reserve(n);
        out.samples.acc_g.reserve(n);
        for j in (0..n).map(|i| 3 * i) {
            let t = self
                .start_ns
                .saturating_add((self.samples as f64 * 1e9 / self.rate_hz).round() as i64);
            out.samples.time_ns.push(t);
            out.samples.acc_g.push([
                f64::from(value_12bit(bytes, j + 1)) / k,
                f64::from(value_12bit(bytes, j)) / k,
                f64::from(value_12bit(bytes, j + 2)) / k,
            ]);
            self.samples += 1;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(kind: u8, ts: u32, payload: &[u8]) -> Vec<u8> {
        let mut r = vec![SEPARATOR, kind];
        r.extend(ts.to_le_bytes());
        r.extend((payload.len() as u16).to_le_bytes());
        r.extend(payload);
        let x = r.iter().fold(0u8, |a, &b| a ^ b);
        r.push(!x);
        r
    }

    fn second(value: i16, n: usize) -> Vec<u8> {
        (0..n)
            .flat_map(|_| [value, 0, 256].into_iter().flat_map(i16::to_le_bytes))
            .collect()
    }

    #[test]
    fn idle_sleep_is_filled_and_flagged_and_bad_records_reported() {
        let mut log = record(ACTIVITY2, 100, &second(128, 4));
        log.extend(record(EVENT, 101, &[0x08]));
        log.extend(record(EVENT, 104, &[0x09]));
        log.extend(record(ACTIVITY2, 104, &second(64, 4)));
        let mut bad = record(ACTIVITY2, 105, &second(64, 4));
        bad[10] ^= 1;
        log.extend(bad);
        log.extend(record(ACTIVITY2, 106, &second(32, 4)));
        let mut d = LogDecoder::new(4, 256.0);
        let mut all = Decoded::default();
        for c in log.chunks(5) {
            let o = d.feed(c);
            all.samples.time_ns.extend(o.samples.time_ns);
            all.samples.acc_g.extend(o.samples.acc_g);
            all.samples.filled.extend(o.samples.filled);
            all.issues.extend(o.issues);
        }
        assert!(d.feed(&[0, 0, 0]).issues.is_empty());
        assert!(d.finish().issues.is_empty());
        // 100 stored, 101..103 filled, 104 stored, 105 skipped, 106 stored.
        assert_eq!(all.samples.len(), 4 * 6);
        assert_eq!(all.samples.filled.iter().filter(|&&f| f).count(), 12);
        assert_eq!(all.samples.acc_g[4], [0.5, 0.0, 1.0]);
        assert_eq!(all.samples.time_ns[4], 101 * NS_PER_S);
        assert_eq!(all.samples.time_ns[5] - all.samples.time_ns[4], 250_000_000);
        assert_eq!(all.issues.len(), 1);
        assert!(all.issues[0].message.contains("record 4"));
    }

    #[test]
    fn a_damaged_idle_sleep_end_is_reported_not_filled() {
        let mut log = record(ACTIVITY2, 100, &second(128, 4));
        log.extend(record(EVENT, 101, &[0x08]));
        log.extend(record(EVENT, 4_000_000_000, &[0x09]));
        let mut d = LogDecoder::new(4, 256.0);
        let o = d.feed(&log);
        assert_eq!(o.samples.len(), 4);
        assert!(o.issues[0].message.contains("not filled"), "{:?}", o.issues);
    }

    #[test]
    fn activity_bin_pairs_span_chunks() {
        // Y=6, X=8, Z=-323 then a second sample.
        let bytes = [0x00, 0x60, 0x08, 0xEB, 0xD0, 0x07, 0x00, 0x9E, 0xBF];
        let mut d = ActivityBinDecoder::new(0, 30.0, 341.0);
        let a = d.feed(&bytes[..4]);
        assert!(a.samples.is_empty());
        let b = d.feed(&bytes[4..]);
        assert_eq!(b.samples.len(), 2);
        assert_eq!(
            b.samples.acc_g[0],
            [8.0 / 341.0, 6.0 / 341.0, -323.0 / 341.0]
        );
        assert_eq!(b.samples.time_ns[1], 33_333_333);
    }
}
