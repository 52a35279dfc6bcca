//! Closed-form and resume tests of the thesis filter (the MATLAB-port comparison lives in
//! `tests/test_thesis_filter.py`).

use super::*;
use crate::quat;
use crate::GRAVITY_M_S2 as G;

/// Irregular ≈30 Hz time base like the thesis device: 512 Hz ticks, 15–19 ticks per packet.
fn ticks(n: usize) -> Vec<f64> {
    let mut t = Vec::with_capacity(n);
    let mut tick = 0u64;
    for i in 0..n {
        tick += 15 + (i as u64 * 7 % 5);
        t.push(tick as f64 / 512.0);
    }
    t
}

fn flat(n: usize) -> (Vec<f64>, Vec<Vec3>, Vec<Vec3>) {
    (ticks(n), vec![[0.0; 3]; n], vec![[0.0, 0.0, G]; n])
}

fn noisy(i: usize, scale: f64) -> Vec3 {
    // Deterministic pseudo-noise (no RNG dependency), zero mean over many samples.
    let f = |k: f64| ((i as f64 * k).sin() * 43758.5453).fract() - 0.5;
    [scale * f(12.9898), scale * f(78.233), scale * f(37.719)]
}

#[test]
fn at_rest_flat_stays_identity_with_zero_bias() {
    for p in [Params::published(), Params::fixed()] {
        let (t, g, a) = flat(3000);
        let out = run(p.clone(), &t, &g, &a).unwrap();
        let last = out.len() - 1;
        let q = out.quat[last];
        assert!(
            q.iter()
                .zip(quat::IDENTITY)
                .all(|(a, b)| (a - b).abs() < 1e-12),
            "{:?}",
            p.variant
        );
        assert_eq!(out.gyr_bias_rad_s[last], [0.0; 3]);
        assert!(out.rest[last]);
    }
}

#[test]
fn fixed_recovers_static_tilt() {
    let tilt = quat::from_axis_angle(&[1.0, 2.0, 0.0], 0.6);
    let acc = quat::rotate_inv(&tilt, &[0.0, 0.0, G]);
    let n = 200;
    let out = run(
        Params::fixed(),
        &ticks(n),
        &vec![[0.0; 3]; n],
        &vec![acc; n],
    )
    .unwrap();
    let q = out.quat[n - 1];
    let up = quat::rotate(&q, &acc);
    assert!((up[2] - G).abs() < 1e-9 && up[0].abs() < 1e-9 && up[1].abs() < 1e-9);
    assert!((quat::inclination_of(&q) - 0.6).abs() < 1e-9);
}

#[test]
fn rotation_about_z_integrates_to_closed_form_angle() {
    let n = 600;
    let omega = 0.8;
    let t = ticks(n);
    let gyr = vec![[0.0, 0.0, omega]; n];
    let acc = vec![[0.0, 0.0, G]; n];
    let p = Params {
        k_bias: 1.0,
        startup_samples: 0,
        ..Params::published()
    };
    for params in [p, Params::fixed()] {
        let out = run(params, &t, &gyr, &acc).unwrap();
        // Each Euler step of angle ωΔt yields exactly 2·atan(ωΔt/2) after normalising.
        let expect: f64 = t
            .windows(2)
            .map(|w| 2.0 * (0.5 * omega * (w[1] - w[0])).atan())
            .sum();
        let got = quat::to_rotvec(&out.quat[n - 1]);
        let wrapped = (expect + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        assert!((got[2] - wrapped).abs() < 1e-9, "{} vs {}", got[2], wrapped);
    }
}

#[test]
fn resume_through_json_equals_straight_run() {
    let n = 2500;
    let t = ticks(n);
    let gyr: Vec<Vec3> = (0..n)
        .map(|i| {
            let m = if (800..1400).contains(&i) { 0.7 } else { 0.0 };
            quat::vadd(&[0.01, -0.02, m], &noisy(i, 0.004))
        })
        .collect();
    let acc: Vec<Vec3> = (0..n)
        .map(|i| quat::vadd(&[0.3, 0.0, G], &noisy(i + 7, 0.05)))
        .collect();
    for p in [
        Params::published(),
        Params {
            startup_samples: 300,
            ..Params::fixed()
        },
        Params::fixed(),
    ] {
        let whole = run(p.clone(), &t, &gyr, &acc).unwrap();
        let mut f = ThesisFilter::new(p.clone()).unwrap();
        let mut parts = Outputs::default();
        let mut start = 0;
        for end in [1, 299, 300, 301, 1000, 1777, n] {
            let json = serde_json::to_string(f.state()).unwrap();
            let mut g = ThesisFilter::new(p.clone()).unwrap();
            g.set_state(serde_json::from_str(&json).unwrap()).unwrap();
            g.run_into(
                &t[start..end],
                &gyr[start..end],
                &acc[start..end],
                &mut parts,
            )
            .unwrap();
            f = g;
            start = end;
        }
        assert_eq!(parts, whole, "{:?}", p.variant);
        // Streaming one sample at a time is the same code path.
        let mut s = ThesisFilter::new(p.clone()).unwrap();
        let last = (0..n)
            .map(|i| s.update(t[i], &gyr[i], &acc[i]).unwrap())
            .last()
            .unwrap();
        assert_eq!(last.quat, whole.quat[n - 1]);
        assert_eq!(last.pos_m, whole.pos_m[n - 1]);
    }
}

#[test]
fn bad_input_is_rejected_with_a_reason() {
    let (t, g, a) = flat(10);
    let mut f = ThesisFilter::new(Params::fixed()).unwrap();
    let e = f.run(&t[..9], &g, &a).unwrap_err();
    assert!(e.message.contains("samples"), "{}", e.message);
    let deg: Vec<Vec3> = g.iter().map(|_| [0.0, 90.0, 0.0]).collect();
    assert!(f.run(&t, &deg, &a).unwrap_err().message.contains("deg/s"));
    let in_g: Vec<Vec3> = a.iter().map(|v| quat::vscale(v, 1.0 / G)).collect();
    assert!(f
        .run(&t, &g, &in_g)
        .unwrap_err()
        .message
        .contains("units of g"));
    let mut back = t.clone();
    back[5] = back[3];
    assert_eq!(
        f.run(&back, &g, &a).unwrap_err().kind,
        crate::ErrorKind::Time
    );
    let mut nan = a.clone();
    nan[2][1] = f64::NAN;
    assert!(f
        .run(&t, &g, &nan)
        .unwrap_err()
        .message
        .contains("not finite"));
    f.run(&t, &g, &a).unwrap();
    assert_eq!(
        f.update(t[0], &g[0], &a[0]).unwrap_err().kind,
        crate::ErrorKind::Time
    );
    assert!(ThesisFilter::new(Params {
        k_accel: 1.5,
        ..Params::fixed()
    })
    .is_err());
}
