//! Parsing, round trip and field-named errors of device profiles.

use super::*;

pub const THESIS: &str =
    include_str!("../../../../python/kinetrack/calibrate/profiles/thesis-nelson2005.json");

#[test]
fn thesis_profile_parses_and_round_trips() {
    let p = Profile::from_json(THESIS).unwrap();
    assert_eq!(p.channels.acc, [6, 2, 1]);
    assert_eq!(p.channels.gyr, [4, 7, 0]);
    assert_eq!(p.adc_max_counts(), 8191);
    let again = Profile::from_json(&p.to_json()).unwrap();
    assert_eq!(p.acc, again.acc);
    assert_eq!(p.gyr, again.gyr);
    // Unknown fields survive.
    assert!(again.to_value()["acc"]
        .get("noise_density_ug_sqrt_hz")
        .is_some());
}

pub const MODERN: &str =
    include_str!("../../../../python/kinetrack/calibrate/profiles/modern-imu.json");

#[test]
fn imu28_profile_maps_the_seven_words() {
    let p = Profile::from_json(MODERN).unwrap();
    assert_eq!(p.wire_format, "imu28");
    assert_eq!(
        p.wire_layout(),
        WireLayout {
            words: 7,
            bits: Some(16),
            count_offset: 32768
        }
    );
    assert_eq!(
        (p.channels.acc, p.channels.gyr, p.channels.temp.clone()),
        ([0, 1, 2], [3, 4, 5], vec![6])
    );
    let mut v: Value = serde_json::from_str(MODERN).unwrap();
    v["channels"]["temp"] = serde_json::json!([8]);
    let e = Profile::from_value(v).unwrap_err();
    assert!(
        e.message.contains("channels.temp[0]")
            && e.message.contains("imu28 data-field indices are 0..6"),
        "{}",
        e.message
    );
    let mut v: Value = serde_json::from_str(MODERN).unwrap();
    v["adc"] = serde_json::json!({"bits": 13, "mid_scale_counts": 4096});
    let e = Profile::from_value(v).unwrap_err();
    assert!(
        e.message.contains("adc.bits") && e.message.contains("16-bit words"),
        "{}",
        e.message
    );
    // The thesis format keeps all nine fields.
    assert_eq!(Profile::from_json(THESIS).unwrap().wire_layout().words, 9);
}

fn edited(f: impl FnOnce(&mut Value)) -> Result<Profile> {
    let mut v: Value = serde_json::from_str(THESIS).unwrap();
    f(&mut v);
    Profile::from_value(v)
}

#[test]
fn malformed_fields_are_named() {
    let e = edited(|v| v["acc"]["misalignment"] = serde_json::json!([[1, 0], [0, 1]])).unwrap_err();
    assert!(
        e.message.contains("acc.misalignment") && e.message.contains("3×3"),
        "{}",
        e.message
    );
    let e = edited(|v| v["acc"]["scale"][1] = serde_json::json!(0.0)).unwrap_err();
    assert!(
        e.message.contains("acc.scale[1]") && e.message.contains("zero"),
        "{}",
        e.message
    );
    let e = edited(|v| v["wire_format"] = serde_json::json!("mavlink")).unwrap_err();
    assert!(e.message.contains("unknown wire format"), "{}", e.message);
    let e = edited(|v| v["gyr"]["bias_counts"] = serde_json::json!([1, "x", 3])).unwrap_err();
    assert!(e.message.contains("gyr.bias_counts[1]"), "{}", e.message);
    let e = edited(|v| {
        v["gyr"].as_object_mut().unwrap().remove("range_rad_s");
    })
    .unwrap_err();
    assert!(
        e.message.contains("gyr.range_rad_s") && e.message.contains("missing"),
        "{}",
        e.message
    );
    let e = edited(|v| v["channels"]["acc"] = serde_json::json!([6, 2, 4])).unwrap_err();
    assert!(e.message.contains("twice"), "{}", e.message);
    let e =
        edited(|v| v["gyr"]["misalignment"] = serde_json::json!([[1, 0, 0], [1, 0, 0], [0, 0, 1]]))
            .unwrap_err();
    assert!(e.message.contains("singular"), "{}", e.message);
}
