//! Counts → SI with a device profile (model in [`super::profile`]), with clipping flags.

use super::linalg::mat_vec;
use super::profile::Profile;
use super::wire_layout::DATA_FIELDS;
use crate::error::{Error, Result};
use crate::GRAVITY_M_S2;

/// Calibrated samples, one row per input row.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibrated {
    pub acc_m_s2: Vec<[f64; 3]>,
    pub gyr_rad_s: Vec<[f64; 3]>,
    /// Temperature paired with gyro axis x, y, z (a single sensor fills all three).
    pub temp_c: Vec<[f64; 3]>,
    /// Per data field: the count sits on an ADC rail (0 or 2^bits − 1), or the sensor axis read
    /// through this field is beyond its measurement range. Unmapped fields are never flagged.
    pub clipped: Vec<[bool; DATA_FIELDS]>,
}

/// Temperature of each gyro axis, °C.
pub fn temperatures(p: &Profile, row: &[u16; DATA_FIELDS]) -> [f64; 3] {
    let t = |k: usize| p.temp.ref_c + (row[k] as f64 - p.temp.counts_at_ref) / p.temp.counts_per_c;
    match p.channels.temp.as_slice() {
        [k] => [t(*k); 3],
        ks => [t(ks[0]), t(ks[1]), t(ks[2])],
    }
}

pub fn apply(p: &Profile, counts: &[[u16; DATA_FIELDS]]) -> Result<Calibrated> {
    let max = p.adc_max_counts();
    let mut out = Calibrated {
        acc_m_s2: Vec::with_capacity(counts.len()),
        gyr_rad_s: Vec::with_capacity(counts.len()),
        temp_c: Vec::with_capacity(counts.len()),
        clipped: Vec::with_capacity(counts.len()),
    };
    let mut mapped = [false; DATA_FIELDS];
    for &k in p
        .channels
        .acc
        .iter()
        .chain(&p.channels.gyr)
        .chain(&p.channels.temp)
    {
        mapped[k] = true;
    }
    let (a, g) = (&p.acc, &p.gyr);
    for (n, row) in counts.iter().enumerate() {
        if let Some(f) = (0..DATA_FIELDS).find(|&f| mapped[f] && row[f] > max) {
            return Err(Error::value(format!(
                "sample {n} field {f} is {} counts, above the {}-bit ADC maximum {max} of profile '{}': \
                 wrong profile for this data?",
                row[f], p.adc.bits, p.name
            )));
        }
        let mut clip = [false; DATA_FIELDS];
        for f in 0..DATA_FIELDS {
            clip[f] = mapped[f] && (row[f] == 0 || row[f] == max);
        }
        let temp_c = temperatures(p, row);

        let mut u = [0.0; 3];
        for i in 0..3 {
            let c = row[p.channels.acc[i]] as f64;
            u[i] = ((c - p.adc.mid_scale_counts) * a.counts_to_g + a.offset_g[i]) / a.scale[i];
            if u[i].abs() > a.range_g {
                clip[p.channels.acc[i]] = true;
            }
        }
        let acc = mat_vec(&a.misalignment, &u).map(|x| x * GRAVITY_M_S2);

        let mut v = [0.0; 3];
        for i in 0..3 {
            let dt = temp_c[i] - g.temp_ref_c;
            let bias = g.bias_counts[i]
                + g.temp_bias_counts_per_c[i] * dt
                + g.temp_bias_counts_per_c2[i] * dt * dt;
            v[i] = (row[p.channels.gyr[i]] as f64 - bias) * g.counts_to_rad_s;
            if v[i].abs() > g.range_rad_s {
                clip[p.channels.gyr[i]] = true;
            }
        }
        let gyr = mat_vec(&g.misalignment, &v);

        out.acc_m_s2.push(acc);
        out.gyr_rad_s.push(gyr);
        out.temp_c.push(temp_c);
        out.clipped.push(clip);
    }
    Ok(out)
}

/// Specific force corrected by a fitted accelerometer model, `matrix · (acc − offset)` (what
/// `six_position` fits), for samples already in m/s² — e.g. a device calibrated from its own
/// static poses after its counts were converted. Counts go through `apply` and a profile folded
/// with `Profile::with_acc_correction` instead.
pub fn correct_acc(
    acc_m_s2: &[[f64; 3]],
    offset_m_s2: &[f64; 3],
    matrix: &[[f64; 3]; 3],
) -> Result<Vec<[f64; 3]>> {
    if !offset_m_s2
        .iter()
        .chain(matrix.iter().flatten())
        .all(|v| v.is_finite())
    {
        return Err(Error::value("accelerometer correction is not finite"));
    }
    if let Some(i) = acc_m_s2
        .iter()
        .position(|r| !r.iter().all(|v| v.is_finite()))
    {
        return Err(Error::value(format!("acc_m_s2 row {i} is not finite")));
    }
    Ok(acc_m_s2
        .iter()
        .map(|a| {
            mat_vec(
                matrix,
                &[
                    a[0] - offset_m_s2[0],
                    a[1] - offset_m_s2[1],
                    a[2] - offset_m_s2[2],
                ],
            )
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    const THESIS: &str =
        include_str!("../../../../python/kinetrack/calibrate/profiles/thesis-nelson2005.json");

    #[test]
    fn thesis_c3_numbers() {
        let p = Profile::from_json(THESIS).unwrap();
        // Fields: 0 yaw, 1 z-acc, 2 y-acc, 3 pitch T, 4 roll, 5 roll T, 6 x-acc, 7 pitch, 8 yaw T.
        let row = [
            4196,
            4096 + 1700,
            4096,
            4096,
            4000,
            4096 + 138,
            4096,
            4096,
            4096,
        ];
        let c = apply(&p, &[row]).unwrap();
        // process_data.m: g = (v - 4096)·0.0012207, (g + offset) ./ scale.
        let gz = (1700.0 * 0.0012207 - 0.04) / 2.09;
        let gy = (0.0 - 0.0575) / 2.1045;
        assert!((c.acc_m_s2[0][2] - gz * 9.80665).abs() < 1e-12);
        assert!((c.acc_m_s2[0][1] - gy * 9.80665).abs() < 1e-12);
        assert_eq!(c.acc_m_s2[0][0], 0.0);
        // w = (counts - bias)·(-0.07324/180·π/2); roll = x = field 4, yaw = z = field 0.
        let k = -0.07324 / 180.0 * std::f64::consts::PI / 2.0;
        assert!((c.gyr_rad_s[0][0] - (-96.0 * k)).abs() < 1e-9);
        assert!((c.gyr_rad_s[0][2] - (100.0 * k)).abs() < 1e-9);
        assert!((c.temp_c[0][0] - (25.0 + 138.0 / 13.76)).abs() < 1e-12);
        assert_eq!(c.clipped[0], [false; 9]);
    }

    #[test]
    fn rails_and_range_are_flagged_and_overflow_is_an_error() {
        let p = Profile::from_json(THESIS).unwrap();
        let mut row = [4096u16; 9];
        row[6] = 8191; // x-acc on the upper rail
        row[4] = 4096 + 4500; // roll rate beyond 150 °/s... and above the ADC maximum
        assert!(apply(&p, &[row])
            .unwrap_err()
            .message
            .contains("ADC maximum"));
        row[4] = 4096 - 4090; // ≈ 2.61 rad/s: inside
        row[7] = 0; // pitch on the lower rail
        row[1] = 4096 + 3000; // z-acc ≈ 1.75 g > 1.7 g
        let c = apply(&p, &[row]).unwrap();
        let flagged: Vec<usize> = (0..9).filter(|&f| c.clipped[0][f]).collect();
        assert_eq!(flagged, vec![1, 6, 7]);
    }

    #[test]
    fn correct_acc_is_matrix_times_offset_removed() {
        let m = [[1.02, 0.01, 0.0], [0.0, 0.98, 0.0], [0.0, 0.0, 1.0]];
        let out = correct_acc(&[[1.0, 2.0, 10.0]], &[0.1, -0.2, 0.3], &m).unwrap();
        let want = [1.02 * 0.9 + 0.01 * 2.2, 0.98 * 2.2, 9.7];
        for j in 0..3 {
            assert!((out[0][j] - want[j]).abs() < 1e-12);
        }
        assert!(correct_acc(&[[f64::NAN, 0.0, 0.0]], &[0.0; 3], &m).is_err());
        assert!(correct_acc(&[[0.0; 3]], &[f64::INFINITY, 0.0, 0.0], &m).is_err());
    }
}
