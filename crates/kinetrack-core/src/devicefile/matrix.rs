//! Parmay Matrix `.BIN`: 512 bytes of remarks, "MDTC", u32 packet count, i16 accelerometer
//! range (g) and i16 gyroscope range (deg/s); then packets, each "MDTCPACK", u32 CRC-32 of
//! the packet from byte 12 to the next packet, u32 start and end time (unix s), u32 counts of
//! accelerometer, gyroscope, temperature and heart-rate records, then the records (3 × i16,
//! 3 × i16, 2 × i16 in 0.1 °C, 2 × i16). Counts scale by range / 32767 (positive) or
//! range / 32768 (negative), as GGIRread and the maker's converter do.
//!
//! A packet whose CRC fails is dropped and reported (its samples are not trusted); the
//! packets after it are read. A packet's samples are spread evenly over [start, end).

use super::{Decoded, Issue, NS_PER_S};
use crate::error::{Error, Result};

pub const FILE_HEADER_LEN: usize = 524;
const PACKET_MAGIC: &[u8; 8] = b"MDTCPACK";
const PACKET_HEADER_LEN: usize = 36;
/// A packet is never this long (a minute at 100 Hz of every sensor is < 100 kB); a buffer that
/// grows past it without a next packet start is decoded as it is.
const MAX_PACKET: usize = 16 << 20;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatrixHeader {
    pub declared_packets: u32,
    pub acc_range_g: f64,
    pub gyro_range_dps: f64,
}

pub fn looks_like(bytes: &[u8]) -> bool {
    bytes.len() >= 516 && &bytes[512..516] == b"MDTC"
}

pub fn parse_header(bytes: &[u8]) -> Result<MatrixHeader> {
    if bytes.len() < FILE_HEADER_LEN || !looks_like(bytes) {
        return Err(Error::format(
            "not a Matrix file: no \"MDTC\" at byte 512 of a 524-byte header",
        ));
    }
    Ok(MatrixHeader {
        declared_packets: u32::from_le_bytes([bytes[516], bytes[517], bytes[518], bytes[519]]),
        acc_range_g: f64::from(i16::from_le_bytes([bytes[520], bytes[521]])),
        gyro_range_dps: f64::from(i16::from_le_bytes([bytes[522], bytes[523]])),
    })
}

/// CRC-32 (IEEE 802.3, reflected, as zlib).
pub fn crc32(data: &[u8]) -> u32 {
    static TABLE: std::sync::OnceLock<[u32; 256]> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        let mut t = [0u32; 256];
        for (i, e) in t.iter_mut().enumerate() {
            let mut c = i as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
            *e = c;
        }
        t
    });
    !data.iter().fold(!0u32, |c, &b| {
        table[((c ^ u32::from(b)) & 0xff) as usize] ^ (c >> 8)
    })
}

fn find(hay: &[u8], from: usize) -> Option<usize> {
    hay.get(from..)?
        .windows(PACKET_MAGIC.len())
        .position(|w| w == PACKET_MAGIC)
        .map(|i| i + from)
}

/// Streaming packet decoder: feed the bytes after the 524-byte file header.
#[derive(Debug, Clone)]
pub struct PacketDecoder {
    header: MatrixHeader,
    pending: Vec<u8>,
    consumed: u64,
    packet_index: u64,
}

impl PacketDecoder {
    pub fn new(header: MatrixHeader) -> Self {
        PacketDecoder {
            header,
            pending: Vec::new(),
            consumed: FILE_HEADER_LEN as u64,
            packet_index: 0,
        }
    }

    pub fn packets(&self) -> u64 {
        self.packet_index
    }

    pub fn feed(&mut self, data: &[u8]) -> Decoded {
        self.pending.extend_from_slice(data);
        let mut out = Decoded::default();
        while let Some(start) = find(&self.pending, 0) {
            if start > 0 {
                self.skip(start, &mut out);
                continue;
            }
            match find(&self.pending, PACKET_MAGIC.len()) {
                Some(next) => {
                    let packet: Vec<u8> = self.pending.drain(..next).collect();
                    self.packet(&packet, &mut out);
                    self.consumed += next as u64;
                }
                None if self.pending.len() > MAX_PACKET => {
                    let packet = std::mem::take(&mut self.pending);
                    self.packet(&packet, &mut out);
                    self.consumed += packet.len() as u64;
                }
                None => break,
            }
        }
        out
    }

    /// End of file: the last packet runs to the end of the file.
    pub fn finish(&mut self) -> Decoded {
        let mut out = Decoded::default();
        let packet = std::mem::take(&mut self.pending);
        if packet.starts_with(PACKET_MAGIC) {
            self.packet(&packet, &mut out);
            self.consumed += packet.len() as u64;
        } else if !packet.is_empty() {
            let n = packet.len();
            self.pending = packet;
            self.skip(n, &mut out);
        }
        out
    }

    fn skip(&mut self, n: usize, out: &mut Decoded) {
        out.issues.push(Issue {
            unit: "packet",
            index: self.packet_index,
            byte_offset: self.consumed,
            message: format!(
                "{n} bytes at byte {} are not part of a packet; skipped",
                self.consumed
            ),
        });
        self.pending.drain(..n);
        self.consumed += n as u64;
    }

    fn packet(&mut self, p: &[u8], out: &mut Decoded) {
        let index = self.packet_index;
        self.packet_index += 1;
        let offset = self.consumed;
        let issue = |message: String| Issue {
            unit: "packet",
            index,
            byte_offset: offset,
            message,
        };
        if p.len() < PACKET_HEADER_LEN {
            out.issues.push(issue(format!(
                "packet {} at byte {offset}: only {} bytes, a packet header is {PACKET_HEADER_LEN}; skipped",
                index + 1,
                p.len()
            )));
            return;
        }
        let u32at = |o: usize| u32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]]);
        let n_acc = u32at(20) as usize;
        let n_gyr = u32at(24) as usize;
        let n_tmp = u32at(28) as usize;
        let n_hr = u32at(32) as usize;
        let stored = u32at(8);
        let actual = crc32(&p[12..]);
        if stored != actual {
            out.issues.push(issue(format!(
                "packet {} at byte {offset}: CRC-32 fails (stored {stored:08x}, computed {actual:08x}); its {n_acc} samples are dropped",
                index + 1
            )));
            return;
        }
        let need = PACKET_HEADER_LEN + 6 * n_acc + 6 * n_gyr + 4 * n_tmp + 4 * n_hr;
        if need > p.len() {
            out.issues.push(issue(format!(
                "packet {} at byte {offset}: its counts need {need} bytes but it has {}; skipped",
                index + 1,
                p.len()
            )));
            return;
        }
        let t0 = i64::from(u32at(12));
        let t1 = i64::from(u32at(16));
        let span_ns = (t1 - t0).max(0) * NS_PER_S;
        let scale = |v: i16, range: f64| {
            if v >= 0 {
                f64::from(v) * range / 32767.0
            } else {
                f64::from(v) * range / 32768.0
            }
        };
        let i16at = |o: usize| i16::from_le_bytes([p[o], p[o + 1]]);
        let acc0 = PACKET_HEADER_LEN;
        let gyr0 = acc0 + 6 * n_acc;
        let tmp0 = gyr0 + 6 * n_gyr;
        if n_gyr > 0 && n_gyr != n_acc {
            out.issues.push(issue(format!(
                "packet {} at byte {offset}: {n_gyr} gyroscope but {n_acc} accelerometer records; gyroscope taken at the nearest record",
                index + 1
            )));
        }
        // Body-surface temperature of the packet (mean of its records): a slow channel.
        let temperature = if n_tmp > 0 {
            (0..n_tmp)
                .map(|k| f64::from(i16at(tmp0 + 4 * k)) / 10.0)
                .sum::<f64>()
                / n_tmp as f64
        } else {
            f64::NAN
        };
        let h = self.header;
        let s = &mut out.samples;
        for k in 0..n_acc {
            let o = acc0 + 6 * k;
            s.time_ns
                .push(t0 * NS_PER_S + (k as i128 * span_ns as i128 / n_acc as i128) as i64);
            s.acc_g.push([
                scale(i16at(o), h.acc_range_g),
                scale(i16at(o + 2), h.acc_range_g),
                scale(i16at(o + 4), h.acc_range_g),
            ]);
            if n_gyr > 0 {
                let j = (k * n_gyr / n_acc).min(n_gyr - 1);
                let g = gyr0 + 6 * j;
                s.gyr_dps.push([
                    scale(i16at(g), h.gyro_range_dps),
                    scale(i16at(g + 2), h.gyro_range_dps),
                    scale(i16at(g + 4), h.gyro_range_dps),
                ]);
            }
            s.temperature_c.push(temperature);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_matches_zlib() {
        assert_eq!(crc32(b"123456789"), 0xcbf4_3926);
    }

    fn packet(t0: u32, n: u32, corrupt: bool) -> Vec<u8> {
        let mut body = Vec::new();
        body.extend(t0.to_le_bytes());
        body.extend((t0 + 10).to_le_bytes());
        body.extend(n.to_le_bytes());
        body.extend([0u8; 12]);
        for _ in 0..n {
            body.extend(32767i16.to_le_bytes());
            body.extend((-32768i16).to_le_bytes());
            body.extend(0i16.to_le_bytes());
        }
        let crc = crc32(&body);
        let mut p = PACKET_MAGIC.to_vec();
        p.extend(crc.to_le_bytes());
        p.extend(body);
        if corrupt {
            let k = p.len() - 3;
            p[k] ^= 1;
        }
        p
    }

    #[test]
    fn a_failing_packet_is_dropped_and_named_the_rest_read() {
        let h = MatrixHeader {
            declared_packets: 3,
            acc_range_g: 8.0,
            gyro_range_dps: 2000.0,
        };
        let mut bytes = packet(100, 50, true);
        bytes.extend(packet(110, 50, false));
        bytes.extend(packet(120, 40, false));
        let mut d = PacketDecoder::new(h);
        let mut n = 0;
        let mut issues = vec![];
        let mut first = None;
        for c in bytes.chunks(123) {
            let o = d.feed(c);
            n += o.samples.len();
            if first.is_none() && !o.samples.is_empty() {
                first = Some((
                    o.samples.time_ns[0],
                    o.samples.acc_g[0],
                    o.samples.time_ns[1],
                ));
            }
            issues.extend(o.issues);
        }
        let f = d.finish();
        n += f.samples.len();
        issues.extend(f.issues);
        assert_eq!(n, 90);
        assert_eq!(issues.len(), 1);
        assert!(issues[0]
            .message
            .starts_with("packet 1 at byte 524: CRC-32 fails"));
        let (t0, a0, t1) = first.unwrap();
        assert_eq!(t0, 110 * NS_PER_S);
        assert_eq!(t1 - t0, 200_000_000);
        assert_eq!(a0, [8.0, -8.0, 0.0]);
    }
}
