//! GENEActiv `.bin`: a text file, a header of `key:value` lines, then pages of ten lines
//! ("Recorded Data", serial, sequence number, "Page Time:YYYY-MM-DD hh:mm:ss:mmm",
//! unassigned, temperature, battery, status, "Measurement Frequency:f", and one line of hex
//! with 12 hex digits per sample: x, y, z as 12-bit two's complement, then 10 bits of light
//! and two flag bits). Calibrated g = (raw · 100 − offset) / gain, lux = light · lux / volts
//! (GENEActiv instructions, "Decoding .bin files").
//!
//! Samples of a page are placed at the page time + i / frequency (as actfast and
//! scikit-digital-health do). A page that is cut short keeps its whole samples and is
//! reported; a page whose header cannot be read is skipped and reported.

use super::{civil_to_unix_s, with_pending, Decoded, Issue, NS_PER_S};

/// Samples on a full page.
pub const SAMPLES_PER_PAGE: usize = 300;
const PAGE_LINES: usize = 10;

/// The header's calibration block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    pub gain: [f64; 3],
    pub offset: [f64; 3],
    pub volts: f64,
    pub lux: f64,
}

/// Streaming page decoder: feed the bytes after the header (from the first
/// "Recorded Data" line).
#[derive(Debug, Clone)]
pub struct PageDecoder {
    cal: Calibration,
    pending: Vec<u8>,
    consumed: u64,
    page_index: u64,
    base_offset: u64,
    /// Offsets (ns) of a page's samples from its page time at `offsets_freq`: the same for
    /// every page of a recording, so computed once.
    offsets_ns: Vec<i64>,
    offsets_freq: f64,
}

/// "2019-05-21 16:16:43:500" → ns since 1970 (device clock as if UTC).
pub fn parse_time_ns(text: &str) -> Option<i64> {
    let t = text.trim();
    let (date, time) = t.split_once(' ')?;
    let mut d = date.split('-').map(|x| x.trim().parse::<i64>());
    let (y, mo, da) = (d.next()?.ok()?, d.next()?.ok()?, d.next()?.ok()?);
    let mut p = time.split(':').map(|x| x.trim().parse::<i64>());
    let (h, mi, s) = (p.next()?.ok()?, p.next()?.ok()?, p.next()?.ok()?);
    let ms = p.next().and_then(|x| x.ok()).unwrap_or(0);
    let secs = civil_to_unix_s(y, mo as u32, da as u32, h as u32, mi as u32, s as u32)?;
    Some(secs * NS_PER_S + ms * 1_000_000)
}

fn value_after_colon(line: &str) -> &str {
    line.split_once(':').map(|(_, v)| v).unwrap_or("").trim()
}

/// The value of each byte as a hex digit, 0xff where it is none.
const HEX_VALUE: [u8; 256] = {
    let mut t = [0xffu8; 256];
    let mut c = 0;
    while c < 10 {
        t[b'0' as usize + c] = c as u8;
        c += 1;
    }
    let mut c = 0;
    while c < 6 {
        t[b'A' as usize + c] = 10 + c as u8;
        t[b'a' as usize + c] = 10 + c as u8;
        c += 1;
    }
    t
};

/// A page's lines (at most ten, each without its line end) split from `text`.
fn split_lines(text: &[u8]) -> Vec<&[u8]> {
    text.split(|&c| c == b'\n')
        .map(|l| l.strip_suffix(b"\r").unwrap_or(l))
        .collect()
}

impl PageDecoder {
    /// `base_offset`: the byte offset in the file of the first byte fed (for issue messages).
    pub fn new(cal: Calibration, base_offset: u64) -> Self {
        PageDecoder {
            cal,
            pending: Vec::new(),
            consumed: 0,
            page_index: 0,
            base_offset,
            offsets_ns: Vec::new(),
            offsets_freq: f64::NAN,
        }
    }

    pub fn pages(&self) -> u64 {
        self.page_index
    }

    pub fn feed(&mut self, data: &[u8]) -> Decoded {
        let mut out = Decoded::default();
        let mut joined = Vec::new();
        let buf = with_pending(&mut self.pending, data, &mut joined);
        // At most one sample per 12 bytes: reserve once instead of growing four vectors.
        let room = buf.len() / 12;
        let s = &mut out.samples;
        s.time_ns.reserve(room);
        s.acc_g.reserve(room);
        s.temperature_c.reserve(room);
        s.light.reserve(room);
        let mut pos = 0usize;
        'pages: loop {
            // A page is complete once ten line ends follow its start.
            let mut lines: [&[u8]; PAGE_LINES] = [&[]; PAGE_LINES];
            let mut k = pos;
            for line in lines.iter_mut() {
                let Some(i) = memchr::memchr(b'\n', &buf[k..]) else {
                    break 'pages;
                };
                let l = &buf[k..k + i];
                *line = l.strip_suffix(b"\r").unwrap_or(l);
                k += i + 1;
            }
            self.page(&lines, false, &mut out);
            self.consumed += (k - pos) as u64;
            pos = k;
        }
        self.pending = buf[pos..].to_vec();
        out
    }

    /// End of file: a page cut short is decoded as far as it goes and reported.
    pub fn finish(&mut self) -> Decoded {
        let mut out = Decoded::default();
        let rest = std::mem::take(&mut self.pending);
        if rest.iter().any(|c| !c.is_ascii_whitespace()) {
            self.page(&split_lines(&rest), true, &mut out);
        }
        out
    }

    /// One page from its lines (`lines[9]` the hex data); `at_end`: the last, possibly cut,
    /// piece of the file.
    fn page(&mut self, lines: &[&[u8]], at_end: bool, out: &mut Decoded) {
        let index = self.page_index;
        self.page_index += 1;
        let offset = self.base_offset + self.consumed;
        let issue = |message: String| Issue {
            unit: "page",
            index,
            byte_offset: offset,
            message,
        };
        let line = |i: usize| {
            lines
                .get(i)
                .map(|l| String::from_utf8_lossy(l).into_owned())
        };
        if line(0).as_deref().map(str::trim) != Some("Recorded Data") {
            out.issues.push(issue(format!(
                "page {index} at byte {offset}: does not start with \"Recorded Data\"; skipped"
            )));
            return;
        }
        let Some(t0) = line(3).and_then(|l| parse_time_ns(value_after_colon(&l))) else {
            out.issues.push(issue(format!(
                "page {index} at byte {offset}: no readable \"Page Time\"; skipped"
            )));
            return;
        };
        let temperature = line(5)
            .and_then(|l| value_after_colon(&l).parse::<f64>().ok())
            .unwrap_or(f64::NAN);
        let Some(freq) = line(8)
            .and_then(|l| {
                value_after_colon(&l)
                    .trim_end_matches("Hz")
                    .trim()
                    .parse::<f64>()
                    .ok()
            })
            .filter(|f| (0.01..=100_000.0).contains(f))
        else {
            out.issues.push(issue(format!(
                "page {index} at byte {offset}: no readable \"Measurement Frequency\"; skipped"
            )));
            return;
        };
        let hex = lines.get(9).copied().unwrap_or(&[]);
        let hex: &[u8] = {
            let end = hex
                .iter()
                .rposition(|c| !c.is_ascii_whitespace())
                .map_or(0, |i| i + 1);
            &hex[..end]
        };
        let n = hex.len() / 12;
        if self.offsets_freq != freq || self.offsets_ns.len() < n {
            self.offsets_freq = freq;
            self.offsets_ns = (0..n.max(SAMPLES_PER_PAGE))
                .map(|i| (i as f64 * 1e9 / freq).round() as i64)
                .collect();
        }
        let c = self.cal;
        let s = &mut out.samples;
        for (i, digits) in hex.chunks_exact(12).enumerate() {
            let mut v: u64 = 0;
            let mut bad = 0u8;
            for &d in digits {
                let x = HEX_VALUE[usize::from(d)];
                bad |= x;
                v = (v << 4) | u64::from(x & 0x0f);
            }
            if bad > 0x0f {
                out.issues.push(issue(format!(
                    "page {index} at byte {offset}: sample {i} is not hexadecimal; the rest of the page is skipped"
                )));
                return;
            }
            let axis = |shift: u32| {
                let raw = ((v >> shift) & 0xfff) as i64;
                (if raw >= 2048 { raw - 4096 } else { raw }) as f64
            };
            let raw = [axis(36), axis(24), axis(12)];
            let light_raw = ((v >> 2) & 0x3ff) as f64;
            s.time_ns.push(t0.saturating_add(self.offsets_ns[i]));
            s.acc_g.push([
                (raw[0] * 100.0 - c.offset[0]) / c.gain[0],
                (raw[1] * 100.0 - c.offset[1]) / c.gain[1],
                (raw[2] * 100.0 - c.offset[2]) / c.gain[2],
            ]);
            s.temperature_c.push(temperature);
            s.light.push(if c.volts != 0.0 {
                light_raw * c.lux / c.volts
            } else {
                light_raw
            });
        }
        if n < SAMPLES_PER_PAGE
            || !hex.len().is_multiple_of(12)
            || lines.len() < PAGE_LINES && !at_end
        {
            out.issues.push(issue(format!(
                "page {index} at byte {offset}: cut short, {n} of {SAMPLES_PER_PAGE} samples read"
            )));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CAL: Calibration = Calibration {
        gain: [25_000.0; 3],
        offset: [0.0; 3],
        volts: 300.0,
        lux: 800.0,
    };

    fn page(seq: u32, n: usize) -> String {
        let sample = "100F00000FFC"; // x=256, y=-256 (0xF00), z=0, light=0x3FF
        format!(
            "Recorded Data\r\nDevice Unique Serial Code:1\r\nSequence Number:{seq}\r\nPage Time:2019-05-21 16:16:43:500\r\nUnassigned:\r\nTemperature:28.2\r\nBattery voltage:4.1\r\nDevice Status:Recording\r\nMeasurement Frequency:50.0\r\n{}\r\n",
            sample.repeat(n)
        )
    }

    #[test]
    fn pages_decode_in_any_chunking_and_a_cut_page_is_reported() {
        let mut text = page(0, 300);
        text.push_str(&page(1, 300));
        let cut = page(2, 231);
        text.push_str(&cut[..cut.len() - 2]);
        let mut d = PageDecoder::new(CAL, 0);
        let mut n = 0;
        let mut issues = vec![];
        for c in text.as_bytes().chunks(97) {
            let o = d.feed(c);
            n += o.samples.len();
            issues.extend(o.issues);
        }
        let f = d.finish();
        n += f.samples.len();
        issues.extend(f.issues);
        assert_eq!(n, 831);
        assert_eq!(issues.len(), 1);
        assert!(issues[0].message.contains("231 of 300"));
        let mut one = PageDecoder::new(CAL, 0);
        let o = one.feed(page(0, 2).as_bytes());
        assert!((o.samples.acc_g[0][0] - 256.0 * 100.0 / 25_000.0).abs() < 1e-12);
        assert!((o.samples.acc_g[0][1] + 256.0 * 100.0 / 25_000.0).abs() < 1e-12);
        assert_eq!(o.samples.light[0], 1023.0 * 800.0 / 300.0);
        assert_eq!(o.samples.time_ns[1] - o.samples.time_ns[0], 20_000_000);
        assert_eq!(
            o.samples.time_ns[0],
            parse_time_ns("2019-05-21 16:16:43:500").unwrap()
        );
    }
}
