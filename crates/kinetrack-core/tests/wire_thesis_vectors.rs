//! The thesis packet decoder against the golden vectors in `tests/vectors/thesis` (shared with
//! the Python tests; expected values built by construction, see that folder's README) and
//! property tests of resynchronisation under random corruption.

use kinetrack_core::wire::thesis::{
    decode, encode, encode_frame, DecoderStats, Frame, ThesisDecoder, FRAME_LEN,
};
use proptest::prelude::*;
use serde_json::Value;

#[path = "../src/wire/golden.rs"]
#[allow(dead_code)]
mod golden;
use golden::vectors;

fn expected_frames(doc: &Value) -> Vec<Frame> {
    doc["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let d: Vec<u16> = f["data"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap() as u16)
                .collect();
            Frame {
                tick: f["tick"].as_u64().unwrap() as u16,
                tick_unwrapped: f["tick_unwrapped"].as_i64().unwrap(),
                data: d.try_into().unwrap(),
                byte_offset: f["byte_offset"].as_u64().unwrap(),
            }
        })
        .collect()
}

fn stats_json(s: &DecoderStats) -> Value {
    serde_json::to_value(s).unwrap()
}

#[test]
fn golden_vectors_decode_as_expected() {
    let all = vectors("thesis");
    assert!(all.len() >= 15, "only {} vectors found", all.len());
    for (name, bytes, doc) in &all {
        let (frames, stats) = decode(bytes);
        assert_eq!(frames, expected_frames(doc), "{name}: frames");
        assert_eq!(stats_json(&stats), doc["stats"], "{name}: stats");
    }
}

#[test]
fn golden_vectors_byte_by_byte_equal_batch() {
    for (name, bytes, _) in vectors("thesis") {
        let mut d = ThesisDecoder::default();
        let mut out = Vec::new();
        for b in &bytes {
            d.feed(std::slice::from_ref(b), &mut out);
        }
        d.finish(&mut out);
        assert_eq!((out, d.stats()), decode(&bytes), "{name}");
    }
}

#[test]
fn clean_vectors_are_what_the_encoder_writes() {
    for name in [
        "clean",
        "tick_wrap",
        "ff_before_sync",
        "ff_after_sync",
        "ff_runs",
        "rate200_gap",
    ] {
        let (_, bytes, doc) = vectors("thesis").into_iter().find(|v| v.0 == name).unwrap();
        let frames = expected_frames(&doc);
        let ticks: Vec<u16> = frames.iter().map(|f| f.tick).collect();
        let data: Vec<[u16; 9]> = frames.iter().map(|f| f.data).collect();
        assert_eq!(encode(&ticks, &data).unwrap(), bytes, "{name}");
    }
}

// ---- property tests ----------------------------------------------------------------------

/// A clean stream: realistic ticks (sometimes near the wrap, so 0xFF high bytes and 0xFFFF
/// occur) and data that is random or has low byte 0xFF next to the sync.
fn clean_stream() -> impl Strategy<Value = (Vec<u16>, Vec<[u16; 9]>)> {
    (20usize..70, any::<u16>(), any::<bool>(), 2u16..25).prop_flat_map(
        |(n, start, near_wrap, step)| {
            let start = if near_wrap {
                0xFF00u16.wrapping_add(start % 0x80)
            } else {
                start
            };
            let field = prop_oneof![8 => 0u16..=0x1FFF, 1 => Just(0x1FFFu16), 1 => Just(0x00FFu16)];
            let row = proptest::array::uniform9(field);
            (
                proptest::collection::vec(0u16..=2 * step, n),
                proptest::collection::vec(row, n),
            )
                .prop_map(move |(jitter, data)| {
                    let mut t = start;
                    let ticks = jitter
                        .iter()
                        .map(|j| {
                            let now = t;
                            t = t.wrapping_add(step / 2 + j / 2 + 1);
                            now
                        })
                        .collect();
                    (ticks, data)
                })
        },
    )
}

#[derive(Debug, Clone)]
enum Edit {
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
    Replace(usize, Vec<u8>),
}

fn edit() -> impl Strategy<Value = Edit> {
    let bytes = prop_oneof![
        3 => proptest::collection::vec(any::<u8>(), 1..30),
        1 => (1usize..8).prop_map(|k| vec![0xFF; k]),
    ];
    prop_oneof![
        (any::<usize>(), bytes.clone()).prop_map(|(p, b)| Edit::Insert(p, b)),
        (any::<usize>(), 1usize..30).prop_map(|(p, k)| Edit::Delete(p, k)),
        (any::<usize>(), bytes).prop_map(|(p, b)| Edit::Replace(p, b)),
    ]
}

/// Corrupted bytes with the clean position each came from (None: inserted or replaced).
fn corrupt(clean: &[u8], edits: &[Edit]) -> (Vec<u8>, Vec<Option<usize>>) {
    let mut s: Vec<(u8, Option<usize>)> = clean
        .iter()
        .enumerate()
        .map(|(i, &b)| (b, Some(i)))
        .collect();
    for e in edits {
        let n = s.len();
        match e {
            Edit::Insert(p, b) => {
                let p = p % (n + 1);
                s.splice(p..p, b.iter().map(|&x| (x, None)));
            }
            Edit::Delete(p, k) => {
                let p = p % n.max(1);
                let end = (p + k).min(n);
                s.drain(p..end);
            }
            Edit::Replace(p, b) => {
                let p = p % n.max(1);
                for (i, &x) in b.iter().enumerate() {
                    if p + i < s.len() {
                        s[p + i] = (x, None);
                    }
                }
            }
        }
    }
    s.into_iter().unzip()
}

/// Positions that are corrupted: new bytes, and both sides of every place bytes were removed.
fn corrupted_marks(origin: &[Option<usize>]) -> Vec<bool> {
    let mut bad: Vec<bool> = origin.iter().map(|o| o.is_none()).collect();
    if let Some(Some(o)) = origin.first() {
        if *o != 0 {
            bad[0] = true;
        }
    }
    for i in 1..origin.len() {
        if let (Some(a), Some(b)) = (origin[i - 1], origin[i]) {
            if b != a + 1 {
                bad[i - 1] = true;
                bad[i] = true;
            }
        }
    }
    bad
}

/// Test oracle: the documented rule restated over the whole buffer (no streaming, locking or
/// bridging): frame offsets, framing errors, skipped and truncated bytes.
fn reference_decode(b: &[u8]) -> (Vec<u64>, [u64; 3]) {
    let n = b.len();
    let well_formed = |p: usize| {
        p + 22 <= n
            && b[p + 20] == 0xFF
            && b[p + 21] == 0xFF
            && (0..9).all(|k| b[p + 2 + 2 * k] <= 0x1F)
    };
    let byte_before = |i: isize| if i < 0 { 0xFF } else { b[i as usize] };
    let (mut offsets, mut runs, mut p, mut skipping) = (Vec::new(), 0u64, 0usize, false);
    while p + 22 <= n {
        let sync_before =
            byte_before(p as isize - 2) == 0xFF && byte_before(p as isize - 1) == 0xFF;
        if well_formed(p) && (sync_before || well_formed(p + 22)) {
            offsets.push(p as u64);
            p += 22;
            skipping = false;
        } else {
            runs += !skipping as u64;
            skipping = true;
            p += 1;
        }
    }
    let skipped = (n - 22 * offsets.len()) as u64;
    (offsets, [runs, skipped, (n - p) as u64])
}

/// The frames put out are the framed ones (`reference`) less exactly `dropped` of them (dropped
/// for an impossible time, never for framing).
fn assert_framed(reference: &[u64], got: &[u64], dropped: u64, name: &str) {
    assert_eq!(reference.len() as u64, got.len() as u64 + dropped, "{name}");
    let mut it = reference.iter();
    for g in got {
        assert!(
            it.any(|r| r == g),
            "{name}: frame at {g} was not framed by the rule"
        );
    }
}

#[test]
fn golden_vectors_follow_the_documented_rule() {
    for (name, bytes, doc) in vectors("thesis") {
        let (offsets, counters) = reference_decode(&bytes);
        let exp: Vec<u64> = expected_frames(&doc)
            .iter()
            .map(|f| f.byte_offset)
            .collect();
        let s = &doc["stats"];
        let dropped = s["frames_dropped"].as_u64().unwrap();
        assert_framed(&offsets, &exp, dropped, &name);
        let keys = ["framing_errors", "bytes_skipped", "bytes_truncated"];
        let mut exp_counters: Vec<u64> = keys.iter().map(|k| s[k].as_u64().unwrap()).collect();
        exp_counters[1] -= 22 * dropped; // a dropped frame was framed; its bytes count as skipped
        assert_eq!(counters.to_vec(), exp_counters, "{name}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn clean_streams_round_trip((ticks, data) in clean_stream()) {
        let bytes = encode(&ticks, &data).unwrap();
        let (frames, stats) = decode(&bytes);
        prop_assert_eq!(frames.len(), ticks.len());
        prop_assert_eq!(stats.framing_errors, 0);
        prop_assert_eq!(stats.bytes_skipped, 0);
        let mut unwrapped = ticks[0] as i64;
        for (i, f) in frames.iter().enumerate() {
            if i > 0 {
                unwrapped += ticks[i].wrapping_sub(ticks[i - 1]) as i64;
            }
            prop_assert_eq!(f.tick, ticks[i]);
            prop_assert_eq!(f.data, data[i]);
            prop_assert_eq!(f.byte_offset, (i * FRAME_LEN) as u64);
            prop_assert_eq!(f.tick_unwrapped, unwrapped);
        }
    }

    #[test]
    fn corruption_never_invents_a_frame_and_recovery_is_prompt(
        (ticks, data) in clean_stream(),
        edits in proptest::collection::vec(edit(), 1..5),
    ) {
        let clean = encode(&ticks, &data).unwrap();
        let (bytes, origin) = corrupt(&clean, &edits);
        let bad = corrupted_marks(&origin);
        let (frames, stats) = decode(&bytes);
        prop_assert_eq!(stats.bytes_in, 22 * stats.frames + stats.bytes_skipped);

        let mut prev_end = 0u64;
        for f in &frames {
            let q = f.byte_offset as usize;
            prop_assert!(f.byte_offset >= prev_end, "frames overlap");
            prev_end = f.byte_offset + FRAME_LEN as u64;
            // The frame is exactly the bytes at its offset.
            prop_assert_eq!(&encode_frame(f.tick, &f.data).unwrap()[..], &bytes[q..q + FRAME_LEN]);
            // Untouched bytes only: they must be one clean frame at its true alignment.
            if !bad[q..q + FRAME_LEN].iter().any(|&b| b) {
                let o = origin[q].unwrap();
                prop_assert!(o % FRAME_LEN == 0, "frame at {} decoded from clean bytes at clean offset {} (misaligned)", q, o);
            }
        }

        let last_bad = bad.iter().rposition(|&b| b);
        let by_offset: std::collections::HashMap<u64, &Frame> =
            frames.iter().map(|f| (f.byte_offset, f)).collect();
        for q in 0..bytes.len().saturating_sub(FRAME_LEN - 1) {
            let Some(o) = origin[q] else { continue };
            if o % FRAME_LEN != 0 || bad[q..q + FRAME_LEN].iter().any(|&b| b) {
                continue;
            }
            if last_bad.is_some_and(|c| q <= c + 2 * FRAME_LEN) {
                continue;
            }
            let k = o / FRAME_LEN;
            let f = by_offset.get(&(q as u64));
            prop_assert!(f.is_some(), "clean frame {} at {} not recovered (last corruption at {:?})", k, q, last_bad);
            let f = f.unwrap();
            prop_assert_eq!((f.tick, f.data), (ticks[k], data[k]));
        }
    }

    #[test]
    fn decoder_follows_the_documented_rule(
        (ticks, data) in clean_stream(),
        edits in proptest::collection::vec(edit(), 1..5),
    ) {
        let (bytes, _) = corrupt(&encode(&ticks, &data).unwrap(), &edits);
        let (frames, s) = decode(&bytes);
        let (offsets, counters) = reference_decode(&bytes);
        let got: Vec<u64> = frames.iter().map(|f| f.byte_offset).collect();
        assert_framed(&offsets, &got, s.frames_dropped, "proptest");
        prop_assert_eq!(
            [s.framing_errors, s.bytes_skipped - 22 * s.frames_dropped, s.bytes_truncated],
            counters
        );
        // Time strictly increases whatever the damage.
        prop_assert!(frames.windows(2).all(|w| w[1].tick_unwrapped > w[0].tick_unwrapped));
    }

    #[test]
    fn any_chunking_equals_batch(
        (ticks, data) in clean_stream(),
        edits in proptest::collection::vec(edit(), 0..4),
        sizes in proptest::collection::vec(1usize..100, 1..20),
    ) {
        let (bytes, _) = corrupt(&encode(&ticks, &data).unwrap(), &edits);
        let mut d = ThesisDecoder::default();
        let mut out = Vec::new();
        let (mut i, mut k) = (0, 0);
        while i < bytes.len() {
            let s = sizes[k % sizes.len()].min(bytes.len() - i);
            d.feed(&bytes[i..i + s], &mut out);
            i += s;
            k += 1;
        }
        d.finish(&mut out);
        prop_assert_eq!((out, d.stats()), decode(&bytes));
    }
}
