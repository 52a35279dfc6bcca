//! Wire codecs: byte-exact encoders and streaming decoders of device formats.

#[cfg(test)]
mod golden;
pub mod imu;
pub mod thesis;
pub mod wt901;

use crate::error::{Error, Result};

/// What a resynchronising decoder decides about the bytes at one position.
pub(crate) enum Step {
    /// Not enough bytes to decide.
    Wait,
    /// Drop one byte and search on.
    Skip,
    /// A valid frame of this many bytes starts here.
    Frame(usize),
}

/// A decoder whose framing is "find a header, check it, take the frame or drop one byte" (imu28,
/// wt901): the scan loop below is theirs, the decisions and counters are the decoder's.
pub(crate) trait Resync {
    type Out;
    /// Decide at the start of `w` (never empty).
    fn classify(&mut self, w: &[u8]) -> Step;
    /// The counters of dropped bytes: (all of them, those dropped because the stream ended
    /// mid-frame).
    fn skip_counters(&mut self) -> (&mut u64, &mut u64);
    /// Decode a frame that starts at stream offset `byte_offset`.
    fn accept(&mut self, frame: &[u8], byte_offset: u64, out: &mut Vec<Self::Out>);
}

/// Scan `pending` (whose first byte is at stream offset `consumed`) frame by frame: a byte that
/// starts no frame is dropped and counted; at the end of the data the scan waits for more
/// bytes, unless `eof`, when every undecided byte is dropped as truncated. Returns how many
/// bytes were decided (the rest stay pending).
pub(crate) fn resync<D: Resync>(
    d: &mut D,
    pending: &[u8],
    consumed: u64,
    eof: bool,
    out: &mut Vec<D::Out>,
) -> usize {
    let mut pos = 0usize;
    while pos < pending.len() {
        let w = &pending[pos..];
        match d.classify(w) {
            Step::Wait if !eof => break,
            Step::Wait | Step::Skip => {
                let (skipped, truncated) = d.skip_counters();
                *skipped += 1;
                *truncated += u64::from(eof);
                pos += 1;
            }
            Step::Frame(n) => {
                d.accept(&w[..n], consumed + pos as u64, out);
                pos += n;
            }
        }
    }
    pos
}

/// Byte accounting of a restored decoder state, shared by every streaming decoder: every byte
/// that came in is in a frame, skipped, or still pending, and no more is pending than the
/// decoder ever holds. `what` names the decoder in the error.
#[allow(clippy::too_many_arguments)]
pub(crate) fn check_byte_accounting(
    what: &str,
    pending_len: usize,
    max_pending: usize,
    frame_len: usize,
    frames: u64,
    bytes_skipped: u64,
    pending_bytes: u64,
    bytes_in: u64,
    consumed: u64,
) -> Result<()> {
    let bad = |m: String| Err(Error::state(format!("{what} state: {m}")));
    if pending_len > max_pending {
        return bad(format!(
            "{pending_len} pending bytes; a decoder never holds more than {max_pending}"
        ));
    }
    if pending_bytes != pending_len as u64 {
        return bad(format!(
            "stats.pending_bytes is {pending_bytes} but {pending_len} bytes are pending"
        ));
    }
    let accounted = frames
        .checked_mul(frame_len as u64)
        .and_then(|b| b.checked_add(bytes_skipped))
        .and_then(|b| b.checked_add(pending_bytes));
    if accounted != Some(bytes_in) || consumed.checked_add(pending_bytes) != Some(bytes_in) {
        return bad(format!(
            "byte counts do not add up (bytes_in {bytes_in}, frames {frames}, skipped {bytes_skipped}, \
             pending {pending_bytes}, consumed {consumed})"
        ));
    }
    Ok(())
}
