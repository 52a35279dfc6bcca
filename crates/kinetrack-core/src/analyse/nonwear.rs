//! Non-wear detection after van Hees et al. (2011/2013) as in GGIR: a window is non-wear when,
//! on at least two of the three axes, the standard deviation is below 13 mg and the range below
//! 50 mg. Windows of 60 min slide by 15 min; so the samples are first reduced to per-block
//! sums, squares and extremes (15-min blocks on an absolute grid, chunk-friendly), and windows
//! combine whole blocks exactly.

use serde::{Deserialize, Serialize};

use crate::error::{check, Error, Result};
use crate::GRAVITY_M_S2;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NonwearParams {
    pub block_s: f64,
    /// Window length in blocks (60 min / 15 min).
    pub window_blocks: usize,
    pub std_max_mg: f64,
    pub range_max_mg: f64,
    /// Axes that must be still (of three).
    pub min_still_axes: usize,
}

impl Default for NonwearParams {
    fn default() -> Self {
        NonwearParams {
            block_s: 900.0,
            window_blocks: 4,
            std_max_mg: 13.0,
            range_max_mg: 50.0,
            min_still_axes: 2,
        }
    }
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BlockStats {
    pub index: Vec<i64>,
    pub n: Vec<u64>,
    /// Per axis, in g.
    pub sum: Vec<[f64; 3]>,
    pub sum_sq: Vec<[f64; 3]>,
    pub min: Vec<[f64; 3]>,
    pub max: Vec<[f64; 3]>,
}

/// Per-block statistics of the accelerometer (in g) on the absolute grid of `block_s`.
pub fn block_stats(time_s: &[f64], acc_m_s2: &[[f64; 3]], block_s: f64) -> Result<BlockStats> {
    if !(block_s > 0.0 && block_s.is_finite()) {
        return Err(Error::value(format!(
            "block_s must be positive; got {block_s}"
        )));
    }
    check::same_len("time_s", time_s.len(), "acc_m_s2", acc_m_s2.len())?;
    check::increasing_time(time_s)?;
    check::finite3("acc_m_s2", acc_m_s2)?;
    let mut out = BlockStats::default();
    let mut i = 0;
    while i < time_s.len() {
        let k = (time_s[i] / block_s).floor() as i64;
        let (mut s, mut q, mut lo, mut hi) = (
            [0.0; 3],
            [0.0; 3],
            [f64::INFINITY; 3],
            [f64::NEG_INFINITY; 3],
        );
        let mut j = i;
        while j < time_s.len() && (time_s[j] / block_s).floor() as i64 == k {
            for c in 0..3 {
                let v = acc_m_s2[j][c] / GRAVITY_M_S2;
                s[c] += v;
                q[c] += v * v;
                lo[c] = lo[c].min(v);
                hi[c] = hi[c].max(v);
            }
            j += 1;
        }
        out.index.push(k);
        out.n.push((j - i) as u64);
        out.sum.push(s);
        out.sum_sq.push(q);
        out.min.push(lo);
        out.max.push(hi);
        i = j;
    }
    Ok(out)
}

/// Concatenation of block statistics of consecutive chunks (a block cut by a chunk boundary is
/// merged).
pub fn merge_blocks(mut a: BlockStats, b: BlockStats) -> BlockStats {
    for i in 0..b.index.len() {
        if a.index.last() == Some(&b.index[i]) {
            let l = a.index.len() - 1;
            a.n[l] += b.n[i];
            for c in 0..3 {
                a.sum[l][c] += b.sum[i][c];
                a.sum_sq[l][c] += b.sum_sq[i][c];
                a.min[l][c] = a.min[l][c].min(b.min[i][c]);
                a.max[l][c] = a.max[l][c].max(b.max[i][c]);
            }
        } else {
            a.index.push(b.index[i]);
            a.n.push(b.n[i]);
            a.sum.push(b.sum[i]);
            a.sum_sq.push(b.sum_sq[i]);
            a.min.push(b.min[i]);
            a.max.push(b.max[i]);
        }
    }
    a
}

/// Block statistics of a recording gathered chunk by chunk: parameters fixed at creation, the
/// blocks so far its running state (saved and restored through serde).
#[derive(Debug, Clone)]
pub struct NonwearAccumulator {
    params: NonwearParams,
    stats: BlockStats,
}

impl NonwearAccumulator {
    pub fn new(params: NonwearParams) -> Result<Self> {
        if !(params.block_s > 0.0 && params.block_s.is_finite()) {
            return Err(Error::value(format!(
                "NonwearParams.block_s must be positive; got {}",
                params.block_s
            )));
        }
        nonwear_blocks(&BlockStats::default(), &params)?;
        Ok(NonwearAccumulator {
            params,
            stats: BlockStats::default(),
        })
    }
    pub fn params(&self) -> &NonwearParams {
        &self.params
    }
    pub fn state(&self) -> &BlockStats {
        &self.stats
    }
    /// A state from `state()`; one whose columns disagree in length, whose blocks are not
    /// increasing, or whose statistics are impossible is refused.
    pub fn set_state(&mut self, s: BlockStats) -> Result<()> {
        let n = s.index.len();
        if [
            s.n.len(),
            s.sum.len(),
            s.sum_sq.len(),
            s.min.len(),
            s.max.len(),
        ]
        .iter()
        .any(|&l| l != n)
        {
            return Err(Error::state(
                "non-wear state: index, n, sum, sum_sq, min and max must have one entry per block",
            ));
        }
        if let Some(i) = (1..n).find(|&i| s.index[i] <= s.index[i - 1]) {
            return Err(Error::state(format!(
                "non-wear state: block index {i} ({}) is not after {}",
                s.index[i],
                s.index[i - 1]
            )));
        }
        for b in 0..n {
            let finite = (0..3).all(|c| {
                s.sum[b][c].is_finite()
                    && s.sum_sq[b][c] >= 0.0
                    && s.sum_sq[b][c].is_finite()
                    && s.min[b][c] <= s.max[b][c]
            });
            if s.n[b] == 0 || !finite {
                return Err(Error::state(format!(
                    "non-wear state: block {b} has impossible statistics"
                )));
            }
        }
        self.stats = s;
        Ok(())
    }
    /// Add a chunk (its first block not before the last block so far).
    pub fn add(&mut self, time_s: &[f64], acc_m_s2: &[[f64; 3]]) -> Result<()> {
        let b = block_stats(time_s, acc_m_s2, self.params.block_s)?;
        if let (Some(&last), Some(&first)) = (self.stats.index.last(), b.index.first()) {
            if first < last {
                return Err(Error::time("chunk starts before the previous chunk ended"));
            }
        }
        self.stats = merge_blocks(std::mem::take(&mut self.stats), b);
        Ok(())
    }
    /// Non-wear flag per block so far (`state().index`).
    pub fn flags(&self) -> Result<Vec<bool>> {
        nonwear_blocks(&self.stats, &self.params)
    }
}

/// Non-wear flag per block: a block is non-wear if any full window containing it is still.
/// Windows need all their blocks present (a gap is not evidence either way).
pub fn nonwear_blocks(stats: &BlockStats, params: &NonwearParams) -> Result<Vec<bool>> {
    if params.window_blocks == 0 || params.min_still_axes == 0 || params.min_still_axes > 3 {
        return Err(Error::value(
            "NonwearParams: window_blocks ≥ 1 and 1 ≤ min_still_axes ≤ 3",
        ));
    }
    let nb = stats.index.len();
    let w = params.window_blocks;
    let mut flag = vec![false; nb];
    if nb < w {
        return Ok(flag);
    }
    for s in 0..=nb - w {
        if stats.index[s + w - 1] - stats.index[s] != (w - 1) as i64 {
            continue;
        }
        let mut still = 0;
        for c in 0..3 {
            let (mut n, mut sm, mut sq, mut lo, mut hi) =
                (0.0, 0.0, 0.0, f64::INFINITY, f64::NEG_INFINITY);
            for b in s..s + w {
                n += stats.n[b] as f64;
                sm += stats.sum[b][c];
                sq += stats.sum_sq[b][c];
                lo = lo.min(stats.min[b][c]);
                hi = hi.max(stats.max[b][c]);
            }
            let var = if n > 1.0 {
                ((sq - sm * sm / n) / (n - 1.0)).max(0.0)
            } else {
                0.0
            };
            if 1000.0 * var.sqrt() < params.std_max_mg && 1000.0 * (hi - lo) < params.range_max_mg {
                still += 1;
            }
        }
        if still >= params.min_still_axes {
            for f in &mut flag[s..s + w] {
                *f = true;
            }
        }
    }
    Ok(flag)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(
        hours: f64,
        fs: f64,
        still_from_h: f64,
        still_to_h: f64,
    ) -> (Vec<f64>, Vec<[f64; 3]>) {
        let n = (hours * 3600.0 * fs) as usize;
        let t: Vec<f64> = (0..n).map(|i| i as f64 / fs).collect();
        let a = t
            .iter()
            .map(|&x| {
                let h = x / 3600.0;
                // Worn: breathing and small movements, 30 mg on every axis.
                let m = if h >= still_from_h && h < still_to_h {
                    0.0
                } else {
                    0.03 * GRAVITY_M_S2 * (x * 1.3).sin()
                };
                [m, 0.2 * m, GRAVITY_M_S2 + m]
            })
            .collect();
        (t, a)
    }

    #[test]
    fn a_still_device_is_non_wear_and_a_worn_one_is_not() {
        let (t, a) = series(4.0, 1.0, 1.0, 3.0);
        let s = block_stats(&t, &a, 900.0).unwrap();
        assert_eq!(s.index.len(), 16);
        let f = nonwear_blocks(&s, &NonwearParams::default()).unwrap();
        for (b, &x) in f.iter().enumerate() {
            assert_eq!(x, (4..12).contains(&b), "block {b}");
        }
    }

    #[test]
    fn accumulator_resumed_from_its_state_equals_one_run() {
        let (t, a) = series(3.0, 1.0, 0.5, 2.5);
        let mut whole = NonwearAccumulator::new(NonwearParams::default()).unwrap();
        whole.add(&t, &a).unwrap();
        let cut = 4321;
        let mut first = NonwearAccumulator::new(NonwearParams::default()).unwrap();
        first.add(&t[..cut], &a[..cut]).unwrap();
        let saved = serde_json::to_string(first.state()).unwrap();
        let mut resumed = NonwearAccumulator::new(NonwearParams::default()).unwrap();
        resumed
            .set_state(serde_json::from_str(&saved).unwrap())
            .unwrap();
        resumed.add(&t[cut..], &a[cut..]).unwrap();
        assert_eq!(resumed.state().index, whole.state().index);
        assert_eq!(resumed.state().n, whole.state().n);
        assert_eq!(resumed.flags().unwrap(), whole.flags().unwrap());
        assert!(resumed.flags().unwrap().iter().any(|&f| f));
        assert!(resumed.add(&t[..10], &a[..10]).is_err());
        let mut bad = whole.state().clone();
        bad.n.pop();
        assert!(resumed
            .set_state(bad)
            .unwrap_err()
            .message
            .contains("one entry per block"));
        let mut bad = whole.state().clone();
        bad.index.swap(0, 1);
        assert!(resumed
            .set_state(bad)
            .unwrap_err()
            .message
            .contains("not after"));
        assert!(NonwearAccumulator::new(NonwearParams {
            block_s: 0.0,
            ..NonwearParams::default()
        })
        .is_err());
    }

    #[test]
    fn chunked_blocks_merge_to_the_whole() {
        let (t, a) = series(1.0, 2.0, 0.0, 0.5);
        let whole = block_stats(&t, &a, 900.0).unwrap();
        let cut = 1234;
        let m = merge_blocks(
            block_stats(&t[..cut], &a[..cut], 900.0).unwrap(),
            block_stats(&t[cut..], &a[cut..], 900.0).unwrap(),
        );
        assert_eq!(m.index, whole.index);
        assert_eq!(m.n, whole.n);
        for b in 0..m.index.len() {
            for c in 0..3 {
                assert!((m.sum_sq[b][c] - whole.sum_sq[b][c]).abs() < 1e-9);
                assert_eq!(m.max[b][c], whole.max[b][c]);
            }
        }
    }
}
