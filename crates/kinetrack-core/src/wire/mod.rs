//! Wire codecs: byte-exact encoders and streaming decoders of device formats.

pub mod imu;
pub mod thesis;
pub mod wt901;

use crate::error::{Error, Result};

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
