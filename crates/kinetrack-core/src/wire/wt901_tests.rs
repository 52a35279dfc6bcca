//! WT901 decoder: the golden vectors in `tests/vectors/wt901` (built by construction by their
//! `make_vectors.py`, also read by tests/test_wire_wt901.py), byte-by-byte feeding through
//! saved state, and resynchronisation after damage anywhere.

use serde_json::Value;

use super::*;
use crate::wire::golden::vectors;

fn expected_samples(doc: &Value) -> Vec<Sample> {
    doc["samples"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| serde_json::from_value(s.clone()).unwrap())
        .collect()
}

fn params(doc: &Value) -> Wt901Params {
    Wt901Params {
        rate_hz: doc["rate_hz"].as_f64().unwrap(),
    }
}

#[test]
fn golden_vectors_decode_as_constructed() {
    let all = vectors("wt901");
    assert!(all.len() >= 9, "only {} vectors", all.len());
    for (name, bytes, doc) in all {
        let (samples, stats) = decode(params(&doc), &bytes).unwrap();
        assert_eq!(samples, expected_samples(&doc), "{name}: samples");
        assert_eq!(
            serde_json::to_value(stats).unwrap(),
            doc["stats"],
            "{name}: stats"
        );
    }
}

#[test]
fn golden_vectors_byte_by_byte_and_through_saved_state() {
    for (name, bytes, doc) in vectors("wt901") {
        let mut dec = Wt901Decoder::new(params(&doc)).unwrap();
        let mut out = Vec::new();
        for (i, b) in bytes.iter().enumerate() {
            dec.feed(std::slice::from_ref(b), &mut out);
            if i % 5 == 2 {
                let text = serde_json::to_string(dec.state()).unwrap();
                let mut next = Wt901Decoder::new(params(&doc)).unwrap();
                next.set_state(serde_json::from_str(&text).unwrap())
                    .unwrap();
                dec = next;
            }
        }
        dec.finish(&mut out);
        assert_eq!(out, expected_samples(&doc), "{name}: samples");
        assert_eq!(
            serde_json::to_value(dec.stats()).unwrap(),
            doc["stats"],
            "{name}"
        );
    }
}

#[test]
fn checksum_is_the_low_byte_of_the_sum() {
    let p = [
        0x55, 0x51, 0x10, 0x00, 0xF0, 0xFF, 0x00, 0x08, 0xC4, 0x09, 0x00,
    ];
    let sum: u32 = p[..10].iter().map(|&b| u32::from(b)).sum();
    assert_eq!(u32::from(checksum(&p)), sum % 256);
}

#[test]
fn one_damaged_byte_costs_at_most_two_samples_and_never_the_clock() {
    let (_, clean, doc) = vectors("wt901")
        .into_iter()
        .find(|v| v.0 == "clean")
        .unwrap();
    let (good, _) = decode(params(&doc), &clean).unwrap();
    for pos in 0..clean.len() {
        for flip in [0x01u8, 0x80, 0xFF] {
            let mut bytes = clean.clone();
            bytes[pos] ^= flip;
            let (got, st) = decode(params(&doc), &bytes).unwrap();
            assert!(
                got.len() + 2 >= good.len(),
                "byte {pos} ^ {flip:#x}: {st:?}"
            );
            for s in &got {
                // every sample decoded is a true one, at its true index
                assert!(
                    good.contains(s),
                    "byte {pos} ^ {flip:#x}: {s:?} is not sent"
                );
            }
            assert_eq!(
                st.bytes_in,
                11 * st.packets + st.bytes_skipped + st.pending_bytes
            );
        }
    }
}

#[test]
fn refuses_bad_rates_and_inconsistent_states() {
    assert!(Wt901Decoder::new(Wt901Params { rate_hz: 0.0 }).is_err());
    assert!(Wt901Decoder::new(Wt901Params { rate_hz: f64::NAN }).is_err());
    let mut d = Wt901Decoder::new(Wt901Params::default()).unwrap();
    let mut st = d.state().clone();
    st.stats.frames = 3;
    let e = d.set_state(st).unwrap_err();
    assert!(e.message.contains("packet counts"), "{}", e.message);
    let mut st = d.state().clone();
    st.cycle.packets = 3;
    assert!(d.set_state(st).is_err());
}
