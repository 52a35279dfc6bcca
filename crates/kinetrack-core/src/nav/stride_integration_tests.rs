//! Stride integration against closed forms and simulated walks: level, drift removal, segment
//! closing, streaming equal to one run, state round trips and input checks.

use super::integrate::rotvec_quat;
use super::*;

/// 200 Hz, still 1 s, then `strides` of 0.6 s swing with a smooth forward velocity bump of
/// `len` m, 0.4 s stance; sensor level (no rotation).
type Walk = (Vec<f64>, Vec<Vec3>, Vec<Vec3>, Vec<bool>, Vec<f64>);

fn walk(strides: usize, len: f64) -> Walk {
    let (mut t, mut g, mut a, mut st, mut x) = (vec![], vec![], vec![], vec![], vec![]);
    let n = (200.0 * (1.0 + strides as f64)) as usize + 200;
    for k in 0..n {
        let tk = k as f64 / 200.0;
        let (i, ph) = if tk < 1.0 {
            (0, -1.0)
        } else {
            (((tk - 1.0) / 1.0) as usize, (tk - 1.0) % 1.0)
        };
        let swing = tk >= 1.0 && i < strides && ph < 0.6;
        // v = len/0.6 · (1 − cos(2π ph/0.6)), a = its derivative
        let w = 2.0 * std::f64::consts::PI / 0.6;
        let acc_x = if swing {
            len / 0.6 * w * (w * ph).sin()
        } else {
            0.0
        };
        let done = (i.min(strides)) as f64 * len
            + if swing {
                len / 0.6 * (ph - (w * ph).sin() / w)
            } else if tk >= 1.0 && i < strides {
                len
            } else {
                0.0
            };
        t.push(tk);
        g.push([0.0; 3]);
        a.push([acc_x, 0.0, GRAVITY_M_S2]);
        st.push(!swing);
        x.push(done);
    }
    (t, g, a, st, x)
}

#[test]
fn level_strides_are_exact_and_stance_is_still() {
    let (t, g, a, st, x) = walk(5, 1.2);
    let out = run(&t, &g, &a, &st, &st, &StrideParams::default()).unwrap();
    for k in 0..t.len() {
        assert!(
            (out[k].pos_m[0] - x[k]).abs() < 2e-3,
            "k {k}: {} vs {}",
            out[k].pos_m[0],
            x[k]
        );
        if st[k] {
            assert!(quat::vnorm(&out[k].vel_m_s) < 1e-12);
        }
    }
}

#[test]
fn constant_accelerometer_bias_is_removed_at_each_stance() {
    let (t, g, mut a, st, x) = walk(5, 1.2);
    for v in a.iter_mut() {
        v[1] += 0.05;
    }
    let out = run(&t, &g, &a, &st, &st, &StrideParams::default()).unwrap();
    let end = t.len() - 1;
    assert!((out[end].pos_m[0] - x[end]).abs() < 0.02);
    // Without ZUPTs 0.05 m/s² over 6 s would be 0.9 m sideways.
    assert!(out[end].pos_m[1].abs() < 0.05, "{}", out[end].pos_m[1]);
}

#[test]
fn no_stance_is_an_error() {
    let (t, g, a, _, _) = walk(2, 1.0);
    let none = vec![false; t.len()];
    let e = run(&t, &g, &a, &none, &none, &StrideParams::default()).unwrap_err();
    assert!(e.to_string().contains("no stance"));
}

#[test]
fn streaming_in_chunks_with_a_state_round_trip_equals_one_run() {
    // 75 strides of 1 s: two segments close inside (SEGMENT_S = 30 s).
    let (t, g, mut a, st, _) = walk(75, 1.0);
    for (k, v) in a.iter_mut().enumerate() {
        v[1] += 0.02 * (k as f64 * 0.37).sin();
    }
    let p = StrideParams::default();
    let straight = run(&t, &g, &a, &st, &st, &p).unwrap();
    let mut out = Vec::new();
    let mut s = StrideIntegrator::new(p).unwrap();
    for (i, c) in (0..t.len()).collect::<Vec<_>>().chunks(997).enumerate() {
        let (lo, hi) = (c[0], c[c.len() - 1] + 1);
        out.extend(
            s.push(&t[lo..hi], &g[lo..hi], &a[lo..hi], &st[lo..hi], &st[lo..hi])
                .unwrap(),
        );
        if i == 5 {
            let json = serde_json::to_string(&s.state()).unwrap();
            s = StrideIntegrator::new(p).unwrap();
            s.set_state(&serde_json::from_str(&json).unwrap()).unwrap();
        }
    }
    out.extend(s.finish().unwrap());
    assert_eq!(out.len(), straight.len());
    for (x, y) in out.iter().zip(&straight) {
        assert_eq!(x.pos_m, y.pos_m);
        assert_eq!(x.quat, y.quat);
    }
    // Continuous across the segment boundaries (stance holds the position).
    for k in 1..t.len() {
        let d = quat::vnorm(&quat::vsub(&straight[k].pos_m, &straight[k - 1].pos_m));
        assert!(d < 0.02, "jump {d} at {k}");
    }
}

#[test]
fn small_angle_series_matches_the_exact_rotation() {
    for r in [
        [0.0, 0.0, 0.0],
        [1e-9, 0.0, 0.0],
        [0.03, -0.05, 0.07],
        [0.0, 0.0999, 0.0],
    ] {
        let (a, b) = (rotvec_quat(&r), quat::from_rotvec(&r));
        for j in 0..4 {
            assert!((a[j] - b[j]).abs() < 1e-15, "{r:?}: {a:?} vs {b:?}");
        }
    }
}

#[test]
fn time_going_back_is_an_error() {
    let (t, g, a, st, _) = walk(2, 1.0);
    let mut s = StrideIntegrator::new(StrideParams::default()).unwrap();
    s.push(&t[..100], &g[..100], &a[..100], &st[..100], &st[..100])
        .unwrap();
    let e = s
        .push(&t[50..60], &g[50..60], &a[50..60], &st[50..60], &st[50..60])
        .unwrap_err();
    assert!(e.to_string().contains("time goes backwards"), "{e}");
}

/// A 47 s walk with a small lateral accelerometer disturbance (so segments differ).
fn long_walk() -> (Vec<f64>, Vec<Vec3>, Vec<Vec3>, Vec<bool>) {
    let (t, g, mut a, st, _) = walk(45, 1.0);
    for (k, v) in a.iter_mut().enumerate() {
        v[1] += 0.02 * (k as f64 * 0.37).sin();
    }
    (t, g, a, st)
}

fn push_all(
    s: &mut StrideIntegrator,
    t: &[f64],
    g: &[Vec3],
    a: &[Vec3],
    st: &[bool],
) -> Result<Vec<Output>> {
    s.push(t, g, a, st, st)
}

#[test]
fn a_failed_push_leaves_the_state_as_it_was_and_loses_nothing() {
    let (t, g, a, st) = long_walk();
    let p = StrideParams::default();
    let straight = run(&t, &g, &a, &st, &st, &p).unwrap();
    let k10 = t.iter().position(|x| *x >= 10.0).unwrap();
    let mut s = StrideIntegrator::new(p).unwrap();
    let mut out = push_all(&mut s, &t[..k10], &g[..k10], &a[..k10], &st[..k10]).unwrap();
    let before = s.state();
    // The rest with a repeated time stamp at 40.3 s: a segment would close at 30 s first.
    let mut bad_t = t[k10..].to_vec();
    let j = bad_t.iter().position(|x| *x >= 40.3).unwrap();
    bad_t[j] = bad_t[j - 1];
    let e = push_all(&mut s, &bad_t, &g[k10..], &a[k10..], &st[k10..]).unwrap_err();
    assert!(e.to_string().contains("time goes backwards"), "{e}");
    assert_eq!(s.state(), before);
    // Units that look wrong, a chunk that does not continue the last one: refused likewise.
    let deg: Vec<Vec3> = g[k10..].iter().map(|v| [v[0], v[1] + 90.0, v[2]]).collect();
    let e = push_all(&mut s, &t[k10..], &deg, &a[k10..], &st[k10..]).unwrap_err();
    assert!(e.to_string().contains("looks like deg/s"), "{e}");
    let in_g: Vec<Vec3> = a[k10..]
        .iter()
        .map(|v| {
            [
                v[0] / GRAVITY_M_S2,
                v[1] / GRAVITY_M_S2,
                v[2] / GRAVITY_M_S2,
            ]
        })
        .collect();
    let e = push_all(&mut s, &t[k10..], &g[k10..], &in_g, &st[k10..]).unwrap_err();
    assert!(e.to_string().contains("g rather than m/s²"), "{e}");
    let e = push_all(
        &mut s,
        &t[k10 - 1..k10],
        &g[k10 - 1..k10],
        &a[k10 - 1..k10],
        &st[k10 - 1..k10],
    )
    .unwrap_err();
    assert!(e.to_string().contains("time goes backwards"), "{e}");
    assert_eq!(s.state(), before);
    out.extend(push_all(&mut s, &t[k10..], &g[k10..], &a[k10..], &st[k10..]).unwrap());
    out.extend(s.finish().unwrap());
    assert_eq!(out, straight);
}

#[test]
fn a_first_segment_that_cannot_be_levelled_leaves_the_state_as_it_was() {
    let (t, g, mut a, st) = long_walk();
    for v in a.iter_mut().take(600) {
        v[2] = 0.4 * GRAVITY_M_S2; // not gravity during the first stance
    }
    let mut s = StrideIntegrator::new(StrideParams::default()).unwrap();
    let k = 200;
    push_all(&mut s, &t[..k], &g[..k], &a[..k], &st[..k]).unwrap();
    let before = s.state();
    let e = push_all(&mut s, &t[k..], &g[k..], &a[k..], &st[k..]).unwrap_err();
    assert!(e.to_string().contains("not gravity"), "{e}");
    assert_eq!(s.state(), before);
}

#[test]
fn resuming_after_a_segment_has_closed_equals_one_run() {
    let (t, g, a, st) = long_walk();
    let p = StrideParams::default();
    let straight = run(&t, &g, &a, &st, &st, &p).unwrap();
    for frac in [0.7, 0.8, 0.95] {
        let k = (frac * t.len() as f64) as usize;
        let mut s = StrideIntegrator::new(p).unwrap();
        let mut out = push_all(&mut s, &t[..k], &g[..k], &a[..k], &st[..k]).unwrap();
        let saved = s.state();
        assert!(
            saved.anchor.is_some() && !out.is_empty(),
            "{frac}: no segment closed before"
        );
        let json = serde_json::to_string(&saved).unwrap();
        let mut r = StrideIntegrator::new(p).unwrap();
        r.set_state(&serde_json::from_str(&json).unwrap()).unwrap();
        out.extend(push_all(&mut r, &t[k..], &g[k..], &a[k..], &st[k..]).unwrap());
        out.extend(r.finish().unwrap());
        assert_eq!(out, straight, "{frac}");
    }
    // One sample at a time: the same (a swing sample with |f| < 3 m/s² is checked with the 2 s
    // before it, as a trial's mean is).
    let mut a = a;
    a[t.iter().position(|x| *x >= 20.3).unwrap()] = [0.5, 0.0, 1.0];
    let straight = run(&t, &g, &a, &st, &st, &p).unwrap();
    let mut s = StrideIntegrator::new(p).unwrap();
    let mut out = Vec::new();
    for k in 0..t.len() {
        out.extend(push_all(&mut s, &t[k..=k], &g[k..=k], &a[k..=k], &st[k..=k]).unwrap());
    }
    out.extend(s.finish().unwrap());
    assert_eq!(out, straight);
}

#[test]
fn a_trial_cut_mid_stride_reports_its_unanchored_ends() {
    let (t, _, _, st, _) = walk(5, 1.2);
    assert_eq!(unanchored_s(&t, &st), Some((0.0, 0.0)));
    // Cut 0.3 s into the first swing (1.0–1.6 s) and 0.2 s into the last one (from 5.0 s;
    // its last stance sample is 4.995 s).
    let lo = t.iter().position(|x| *x >= 1.3).unwrap();
    let hi = t.iter().position(|x| *x >= 5.2).unwrap();
    let (a, b) = unanchored_s(&t[lo..=hi], &st[lo..=hi]).unwrap();
    assert!((a - 0.3).abs() < 1e-9, "{a}");
    assert!((b - 0.205).abs() < 1e-9, "{b}");
    assert_eq!(unanchored_s(&t, &vec![false; t.len()]), None);
}
