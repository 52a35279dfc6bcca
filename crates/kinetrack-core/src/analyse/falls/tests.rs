//! Unit tests of the fall detector on synthetic streams with known features.

use super::*;
use crate::analyse::features::angle;
use crate::GRAVITY_M_S2;

/// Standing still (y up), a free fall, a clipped impact, then lying on the side (x up).
fn fall_stream(
    rate_hz: f64,
    clip_m_s2: f64,
    lie_s: f64,
) -> (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let n = ((10.0 + lie_s) * rate_hz) as usize;
    let (mut t, mut a, mut g) = (vec![], vec![], vec![]);
    for i in 0..n {
        let ti = i as f64 / rate_hz;
        let (acc, gyr) = if ti < 5.0 {
            ([0.0, GRAVITY_M_S2, 0.0], [0.0; 3])
        } else if ti < 5.5 {
            ([0.0, 2.0, 0.0], [0.0, 0.0, 3.0])
        } else if ti < 5.6 {
            ([30.0, 30.0, 0.0], [0.0, 0.0, 1.0])
        } else {
            ([GRAVITY_M_S2, 0.0, 0.0], [0.0; 3])
        };
        t.push(ti);
        a.push(acc.map(|v: f64| v.clamp(-clip_m_s2, clip_m_s2)));
        g.push(gyr);
    }
    (t, a, g)
}

#[test]
fn one_candidate_with_physical_features_even_when_clipped() {
    for (rate, clip) in [(200.0, 1e9), (30.0, 1.7 * GRAVITY_M_S2)] {
        let (t, a, g) = fall_stream(rate, clip, 5.0);
        let mut d = FallDetector::new(Params::default(), None).unwrap();
        let out = d.run(&t, &a, &g).unwrap();
        assert_eq!(out.candidates.len(), 1, "rate {rate}");
        let c = &out.candidates[0];
        assert!((c.time_s - 5.5).abs() < 0.05, "{}", c.time_s);
        let f = c.features;
        assert!(
            (f[4] - std::f64::consts::FRAC_PI_2).abs() < 0.05,
            "orientation change {}",
            f[4]
        );
        assert!(f[5] < 1e-5 && f[6] < 1e-9, "post-impact stillness {f:?}");
        // 0.5 s at 2 m/s² instead of g: ≈ 3.9 m/s gained.
        assert!(
            (f[3] - 0.5 * (GRAVITY_M_S2 - 2.0)).abs() < 0.4,
            "fall speed {}",
            f[3]
        );
        // The sequence: 0.5 s of free fall (|a| = 2 m/s² < 0.6 g), lying (90° from the
        // upright y axis) for the whole post window, at rest from the end of the impact.
        assert!((f[15] - 0.5).abs() < 0.05, "free fall time {}", f[15]);
        assert!(
            (f[16] - f[3]).abs() < 0.05,
            "rel fall speed {} (g_ref = g)",
            f[16]
        );
        assert!(
            (f[17] - std::f64::consts::FRAC_PI_2).abs() < 0.05,
            "tilt change {}",
            f[17]
        );
        assert!(
            (f[18] - std::f64::consts::FRAC_PI_2).abs() < 0.05,
            "end tilt {}",
            f[18]
        );
        assert!(f[19] > 0.99, "horizontal fraction {}", f[19]);
        assert!(f[20] < 0.25, "rest onset {}", f[20]);
        assert!(out.events.is_empty(), "no model, no alarm");
    }
}

#[test]
fn resume_equals_straight_run() {
    let (t, a, g) = fall_stream(100.0, 1e9, 2.0);
    let mut whole = FallDetector::new(Params::default(), None).unwrap();
    let all = whole.run(&t, &a, &g).unwrap();
    let k = 553; // splits inside the peak search
    let mut first = FallDetector::new(Params::default(), None).unwrap();
    let mut o1 = first.run(&t[..k], &a[..k], &g[..k]).unwrap();
    let saved = serde_json::to_string(first.state()).unwrap();
    let mut second = FallDetector::new(Params::default(), None).unwrap();
    second
        .set_state(serde_json::from_str(&saved).unwrap())
        .unwrap();
    let o2 = second.run(&t[k..], &a[k..], &g[k..]).unwrap();
    o1.candidates.extend(o2.candidates);
    assert_eq!(o1.candidates.len(), all.candidates.len());
    for (x, y) in o1.candidates.iter().zip(&all.candidates) {
        assert_eq!(x.time_s, y.time_s);
        assert_eq!(x.features.map(f64::to_bits), y.features.map(f64::to_bits));
    }
    assert_eq!(second.state(), whole.state());
}

/// Walking upright (y up, vertical bounce ±0.15 g at 2 Hz) before `fall_stream`'s fall.
fn walk_then(
    rate_hz: f64,
    tail: (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 3]>),
) -> (Vec<f64>, Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let walk_s = 20.0;
    let n = (walk_s * rate_hz) as usize;
    let mut t: Vec<f64> = (0..n).map(|i| i as f64 / rate_hz).collect();
    let mut a: Vec<[f64; 3]> = t
        .iter()
        .map(|&ti| {
            [
                0.0,
                GRAVITY_M_S2 * (1.0 + 0.15 * (2.0 * std::f64::consts::PI * 2.0 * ti).sin()),
                0.0,
            ]
        })
        .collect();
    let mut g = vec![[0.0; 3]; n];
    t.extend(tail.0.iter().map(|x| x + walk_s));
    a.extend(tail.1);
    g.extend(tail.2);
    (t, a, g)
}

#[test]
fn upright_is_learned_from_walking() {
    let (t, a, g) = walk_then(100.0, fall_stream(100.0, 1e9, 2.0));
    let mut d = FallDetector::new(Params::default(), None).unwrap();
    let out = d.run(&t, &a, &g).unwrap();
    let u = d.state().upright.expect("walking seen");
    assert!(angle(&u, &[0.0, 1.0, 0.0]) < 0.02, "{u:?}");
    let f = out.candidates.last().unwrap().features;
    assert!(
        f[13] < 0.05 && (f[14] - std::f64::consts::FRAC_PI_2).abs() < 0.05,
        "{f:?}"
    );
}

fn always_fall() -> TreeEnsemble {
    TreeEnsemble {
        format: crate::analyse::model::FORMAT.into(),
        feature_names: FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
        classes: vec![0, 1],
        trees: vec![crate::analyse::model::Tree {
            feature: vec![-2],
            threshold: vec![0.0],
            left: vec![-1],
            right: vec![-1],
            value: vec![vec![0.0, 1.0]],
        }],
        metadata: serde_json::Value::Null,
    }
}

#[test]
fn long_lie_after_a_fall_but_not_after_getting_up() {
    let p = Params {
        long_lie_s: 20.0,
        ..Params::default()
    };
    let (t, a, g) = fall_stream(50.0, 1e9, 30.0);
    let mut d = FallDetector::new(p.clone(), Some(always_fall())).unwrap();
    let out = d.run(&t, &a, &g).unwrap();
    let kinds: Vec<_> = out.events.iter().map(|e| (e.kind, e.time_s)).collect();
    assert_eq!(kinds.len(), 2, "{kinds:?}");
    assert_eq!(kinds[0].0, EventKind::Fall);
    assert_eq!(kinds[1].0, EventKind::LongLie);
    assert!((kinds[1].1 - (5.5 + 20.0)).abs() < 0.05, "{kinds:?}");
    // Back upright after 10 s: no long lie.
    let (t, mut a, g) = fall_stream(50.0, 1e9, 30.0);
    for (ti, ai) in t.iter().zip(a.iter_mut()) {
        if *ti > 15.0 {
            *ai = [0.0, GRAVITY_M_S2, 0.0];
        }
    }
    let mut d = FallDetector::new(p, Some(always_fall())).unwrap();
    let out = d.run(&t, &a, &g).unwrap();
    assert!(
        out.events.iter().all(|e| e.kind == EventKind::Fall),
        "{:?}",
        out.events
    );
}

#[test]
fn bad_input_is_an_error() {
    let mut d = FallDetector::new(Params::default(), None).unwrap();
    assert!(d.run(&[0.0, 0.0], &[[0.0; 3]; 2], &[[0.0; 3]; 2]).is_err());
    assert!(d
        .run(&[0.0, 1.0], &[[0.0; 3]; 2], &[[0.0, 100.0, 0.0]; 2])
        .is_err());
    assert!(d.run(&[0.0], &[[0.0; 3]; 2], &[[0.0; 3]; 2]).is_err());
    assert!(FallDetector::new(
        Params {
            post_s: 0.5,
            ..Params::default()
        },
        None
    )
    .is_err());
}
