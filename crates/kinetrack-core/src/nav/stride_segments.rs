//! Stride integration by segments: the running state (anchor and open segment), the rule that
//! closes a segment at a stance after `SEGMENT_S`, and the streaming `StrideIntegrator` (module
//! docs: `stride_integration.rs`).

use super::integrate::{first_level, integrate};
use super::*;

/// Where the previous segment ended (inside a stance: velocity zero). Its sample stays the first
/// buffered one: the next segment starts from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Anchor {
    pub quat: Quat,
    pub pos_m: Vec3,
    /// Fixed by the first segment's first stance.
    pub gyr_bias_rad_s: Vec3,
}

/// Running state: the anchor (once a segment has closed) and the samples of the open segment,
/// the anchor's own sample first.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StrideState {
    pub anchor: Option<Anchor>,
    pub time_s: Vec<f64>,
    pub gyr_rad_s: Vec<Vec3>,
    pub acc_m_s2: Vec<Vec3>,
    pub stance: Vec<bool>,
    pub still: Vec<bool>,
}

/// The columns of a run of samples.
impl StrideState {
    fn cols(&self) -> Cols<'_> {
        Cols {
            time_s: &self.time_s,
            gyr: &self.gyr_rad_s,
            acc: &self.acc_m_s2,
            stance: &self.stance,
            still: &self.still,
        }
    }
}

pub(super) struct Cols<'a> {
    pub(super) time_s: &'a [f64],
    pub(super) gyr: &'a [Vec3],
    pub(super) acc: &'a [Vec3],
    pub(super) stance: &'a [bool],
    pub(super) still: &'a [bool],
}

/// Close, in order, every segment of `c` that ends at or after sample `scan_from`; the open
/// segment starts at `seg` (the anchor's sample if `anchor` is set). A segment closes at the first
/// sample that follows a stance sample inside the same stance, once it spans `SEGMENT_S`; at
/// least two samples besides the anchor. Appends the closed segments' samples (not the anchor's,
/// emitted with the segment before) to `out`; returns where the open segment now starts. On error
/// (only the first segment of a trial can fail: its level) `out` and `anchor` are as before.
pub(super) fn close_segments(
    c: &Cols,
    mut seg: usize,
    scan_from: usize,
    anchor: &mut Option<Anchor>,
    params: &StrideParams,
    out: &mut Vec<Output>,
) -> Result<usize> {
    let n = c.time_s.len();
    let mut k = scan_from.max(seg + usize::from(anchor.is_some()) + 1);
    while k < n {
        if c.stance[k] && c.stance[k - 1] && c.time_s[k] - c.time_s[seg] >= SEGMENT_S {
            integrate_segment(c, seg, k + 1, anchor, params, out)?;
            seg = k;
            k = seg + 2;
        } else {
            k += 1;
        }
    }
    Ok(seg)
}

/// Integrate the open segment `seg..` to the end of `c` (the end of the trial).
pub(super) fn close_rest(
    c: &Cols,
    seg: usize,
    anchor: &Option<Anchor>,
    params: &StrideParams,
    out: &mut Vec<Output>,
) -> Result<()> {
    if c.time_s.len() <= seg + usize::from(anchor.is_some()) {
        return Ok(());
    }
    let mut a = anchor.clone();
    integrate_segment(c, seg, c.time_s.len(), &mut a, params, out)
}

/// Samples `lo..hi` as one segment starting from `anchor` (its sample is `lo`) or, without one,
/// levelled at its first stance; `anchor` becomes the segment's last sample.
pub(super) fn integrate_segment(
    c: &Cols,
    lo: usize,
    hi: usize,
    anchor: &mut Option<Anchor>,
    params: &StrideParams,
    out: &mut Vec<Output>,
) -> Result<()> {
    let (q0, p0, bias) = match anchor {
        Some(an) => (an.quat, an.pos_m, an.gyr_bias_rad_s),
        None => {
            let (q0, bias) = first_level(
                &c.gyr[lo..hi],
                &c.acc[lo..hi],
                &c.stance[lo..hi],
                &c.still[lo..hi],
            )?;
            (q0, [0.0; 3], bias)
        }
    };
    // With an anchor, a row of `out` (if there is one) is the anchor's own, emitted with the
    // segment before: integrate over it and put it back, rather than shift the new segment's
    // rows to drop its first (that was 13 % of `run`'s time on a 113 s walk).
    let kept = if anchor.is_some() { out.pop() } else { None };
    let base = out.len();
    // The anchor closed its segment inside a stance, so it counts as stance here too.
    integrate(
        &c.time_s[lo..hi],
        &c.gyr[lo..hi],
        &c.acc[lo..hi],
        &c.stance[lo..hi],
        q0,
        p0,
        bias,
        params,
        out,
    );
    let last = out[out.len() - 1];
    match kept {
        Some(row) => out[base] = row,
        None if anchor.is_some() => {
            out.remove(base);
        }
        None => {}
    }
    *anchor = Some(Anchor {
        quat: last.quat,
        pos_m: last.pos_m,
        gyr_bias_rad_s: bias,
    });
    Ok(())
}

/// Streaming stride-wise integration. Samples come out once their segment is closed (at a
/// stance after `SEGMENT_S`) or at `finish`; `state`/`set_state` save and restore it, and
/// resuming equals running straight through. A chunk that fails its checks leaves the state as
/// it was.
pub struct StrideIntegrator {
    params: StrideParams,
    st: StrideState,
}

impl StrideIntegrator {
    pub fn new(params: StrideParams) -> Result<Self> {
        params.validate()?;
        Ok(StrideIntegrator {
            params,
            st: StrideState::default(),
        })
    }

    pub fn params(&self) -> &StrideParams {
        &self.params
    }

    pub fn state(&self) -> StrideState {
        self.st.clone()
    }

    pub fn set_state(&mut self, s: &StrideState) -> Result<()> {
        let n = s.time_s.len();
        if s.gyr_rad_s.len() != n
            || s.acc_m_s2.len() != n
            || s.stance.len() != n
            || s.still.len() != n
        {
            return Err(Error::state(
                "stride state: buffered columns differ in length",
            ));
        }
        if s.anchor.is_some() && !s.stance.first().copied().unwrap_or(false) {
            return Err(Error::state(
                "stride state: an anchor needs its own sample, in stance, first in the buffer",
            ));
        }
        self.st = s.clone();
        Ok(())
    }

    /// The checks `run` makes on a whole trial (`nav::checks::imu`), on this chunk and its
    /// continuity with what came before. A chunk shorter than `CHECK_WINDOW_S` is checked together
    /// with the buffered samples of the `CHECK_WINDOW_S` before its end: the accelerometer-unit
    /// check is a mean magnitude, which one swing sample alone can fail in m/s².
    fn check_chunk(
        &self,
        time_s: &[f64],
        gyr: &[Vec3],
        acc: &[Vec3],
        stance: &[bool],
        still: &[bool],
    ) -> Result<()> {
        check::same_len("time_s", time_s.len(), "gyr_rad_s", gyr.len())?;
        check::same_len("time_s", time_s.len(), "acc_m_s2", acc.len())?;
        check::same_len("time_s", time_s.len(), "stance", stance.len())?;
        check::same_len("time_s", time_s.len(), "still", still.len())?;
        let n = time_s.len();
        if n == 0 {
            return Ok(());
        }
        let b = &self.st;
        if let Some(&t0) = b.time_s.last() {
            if !(time_s[0] > t0) {
                return Err(Error::time(format!(
                    "time goes backwards or repeats at the start of this chunk: {t0} s (the last \
                     sample before it) then {} s",
                    time_s[0]
                )));
            }
        }
        let short = !(time_s[n - 1] - time_s[0] >= CHECK_WINDOW_S);
        match b.time_s.len() {
            m if short && m > 0 => {
                let from = b
                    .time_s
                    .partition_point(|t| *t < time_s[n - 1] - CHECK_WINDOW_S)
                    .min(m - 1);
                let t: Vec<f64> = b.time_s[from..].iter().chain(time_s).copied().collect();
                let g: Vec<Vec3> = b.gyr_rad_s[from..].iter().chain(gyr).copied().collect();
                let a: Vec<Vec3> = b.acc_m_s2[from..].iter().chain(acc).copied().collect();
                checks::imu(&t, &g, &a)
            }
            _ if n == 1 => {
                check::increasing_time(time_s)?;
                // As two samples 1 s apart: the unit checks of a trial made of this sample.
                checks::imu(&[time_s[0], time_s[0] + 1.0], &[gyr[0]; 2], &[acc[0]; 2])
            }
            _ => checks::imu(time_s, gyr, acc),
        }
    }

    /// Append samples; returns the outputs of every segment closed by them. On error nothing is
    /// emitted and the state is as before the call.
    pub fn push(
        &mut self,
        time_s: &[f64],
        gyr: &[Vec3],
        acc: &[Vec3],
        stance: &[bool],
        still: &[bool],
    ) -> Result<Vec<Output>> {
        self.check_chunk(time_s, gyr, acc, stance, still)?;
        let b = &mut self.st;
        let n0 = b.time_s.len();
        b.time_s.extend_from_slice(time_s);
        b.gyr_rad_s.extend_from_slice(gyr);
        b.acc_m_s2.extend_from_slice(acc);
        b.stance.extend_from_slice(stance);
        b.still.extend_from_slice(still);
        // Field by field (not `b.cols()`): the anchor is borrowed mutably beside the columns.
        let c = Cols {
            time_s: &b.time_s,
            gyr: &b.gyr_rad_s,
            acc: &b.acc_m_s2,
            stance: &b.stance,
            still: &b.still,
        };
        let mut out = Vec::new();
        match close_segments(&c, 0, n0, &mut b.anchor, &self.params, &mut out) {
            Ok(seg) => {
                // Keep the open segment, its anchor sample first.
                b.time_s.drain(..seg);
                b.gyr_rad_s.drain(..seg);
                b.acc_m_s2.drain(..seg);
                b.stance.drain(..seg);
                b.still.drain(..seg);
                Ok(out)
            }
            Err(e) => {
                b.time_s.truncate(n0);
                b.gyr_rad_s.truncate(n0);
                b.acc_m_s2.truncate(n0);
                b.stance.truncate(n0);
                b.still.truncate(n0);
                Err(e)
            }
        }
    }

    /// Integrate what is buffered (the end of the trial). On error the state is kept.
    pub fn finish(&mut self) -> Result<Vec<Output>> {
        let b = &self.st;
        let c = b.cols();
        let mut out = Vec::new();
        close_rest(&c, 0, &b.anchor, &self.params, &mut out)?;
        self.st = StrideState::default();
        Ok(out)
    }
}
