//! Tests of the framed IMU codec: the catalogued CRC check value, the frame layout, the golden
//! vectors in `tests/vectors/imu` (shared with the firmware's C tests; expected values built by
//! construction in their `make_vectors.py`), save/restore, and resynchronisation properties.

use proptest::prelude::*;
use serde_json::Value;

use super::*;
use crate::wire::golden::vectors;

#[test]
fn crc_check_value() {
    assert_eq!(crc16(b"123456789"), 0x29B1);
    assert_eq!(crc16(b""), 0xFFFF);
}

#[test]
fn frame_layout_is_big_endian_with_crc_over_length_to_data() {
    let f = encode_frame(
        0x0102,
        0x0A0B_0C0D,
        7,
        &[1, -1, 0x1234, -32768, 32767, 0, -2],
    );
    assert_eq!(
        &f[..12],
        &[0xA5, 0x5A, 23, 1, 0x01, 0x02, 0x0A, 0x0B, 0x0C, 0x0D, 7, 1]
    );
    assert_eq!(&f[12..16], &[0x00, 0x01, 0xFF, 0xFF]);
    assert_eq!(&f[18..20], &[0x80, 0x00]);
    assert_eq!(&f[24..26], &[0xFF, 0xFE]);
    assert_eq!(u16::from_be_bytes([f[26], f[27]]), crc16(&f[2..26]));
    let (frames, stats) = decode(&f);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].data, [1, -1, 0x1234, -32768, 32767, 0, -2]);
    assert_eq!(
        (frames[0].seq, frames[0].time_us, frames[0].sensor_id),
        (0x0102, 0x0A0B_0C0D, 7)
    );
    assert_eq!(stats.crc_errors + stats.bytes_skipped, 0);
}

#[test]
fn every_single_bit_flip_is_detected() {
    let f = encode_frame(5, 123_456, 0, &[100, -200, 300, -400, 500, -600, 700]);
    for bit in 16..8 * FRAME_LEN {
        let mut g = f.to_vec();
        g[bit / 8] ^= 1 << (bit % 8);
        let (frames, stats) = decode(&g);
        assert!(frames.is_empty(), "bit {bit} flipped and still decoded");
        assert_eq!(stats.bytes_skipped, FRAME_LEN as u64);
        assert_eq!(
            stats.crc_errors + stats.bad_lengths + stats.bytes_truncated.min(1),
            1,
            "bit {bit}: {stats:?}"
        );
    }
}

#[test]
fn encode_checks_lengths() {
    let e = encode(0, &[0, 1], &[0], &[[0; 7], [0; 7]]).unwrap_err();
    assert_eq!(e.kind, crate::ErrorKind::Shape);
    assert!(check_length(8).is_err() && check_length(10).is_err() && check_length(23).is_ok());
}

fn expected_frames(doc: &Value) -> Vec<Frame> {
    doc["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let d: Vec<i16> = f["data"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_i64().unwrap() as i16)
                .collect();
            Frame {
                seq: f["seq"].as_u64().unwrap() as u16,
                time_us: f["time_us"].as_u64().unwrap() as u32,
                time_us_unwrapped: f["time_us_unwrapped"].as_i64().unwrap(),
                sensor_id: f["sensor_id"].as_u64().unwrap() as u8,
                data: d.try_into().unwrap(),
                byte_offset: f["byte_offset"].as_u64().unwrap(),
            }
        })
        .collect()
}

#[test]
fn golden_vectors_decode_as_constructed() {
    let all = vectors("imu");
    assert!(all.len() >= 15, "only {} vectors", all.len());
    for (name, bytes, doc) in all {
        let (frames, stats) = decode(&bytes);
        assert_eq!(frames, expected_frames(&doc), "{name}: frames");
        assert_eq!(
            serde_json::to_value(stats).unwrap(),
            doc["stats"],
            "{name}: stats"
        );
    }
}

#[test]
fn golden_vectors_byte_by_byte_and_through_saved_state() {
    for (name, bytes, doc) in vectors("imu") {
        let mut dec = ImuDecoder::new();
        let mut frames = Vec::new();
        for (i, b) in bytes.iter().enumerate() {
            dec.feed(std::slice::from_ref(b), &mut frames);
            if i % 7 == 3 {
                // through JSON, as a host would store it
                let text = serde_json::to_string(dec.state()).unwrap();
                dec = ImuDecoder::from_state(serde_json::from_str(&text).unwrap()).unwrap();
            }
        }
        dec.finish(&mut frames);
        assert_eq!(frames, expected_frames(&doc), "{name}: frames");
        assert_eq!(
            serde_json::to_value(dec.stats()).unwrap(),
            doc["stats"],
            "{name}: stats"
        );
    }
}

#[test]
fn inconsistent_state_is_refused() {
    let mut dec = ImuDecoder::new();
    let mut out = Vec::new();
    dec.feed(&encode_frame(0, 0, 0, &[0; 7])[..10], &mut out);
    let mut st = dec.state().clone();
    st.stats.bytes_in += 1;
    let e = ImuDecoder::from_state(st).unwrap_err();
    assert!(e.message.contains("do not add up"), "{}", e.message);
    let mut st = dec.state().clone();
    st.pending = vec![0; 300];
    st.stats.pending_bytes = 300;
    assert!(ImuDecoder::from_state(st).is_err());
}

fn sample() -> impl Strategy<Value = (u32, u8, [i16; N_WORDS])> {
    (any::<u32>(), 0u8..4, prop::array::uniform7(any::<i16>()))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Garbage of any content between frames costs only the garbage: every frame is found at
    /// its offset, and every byte is accounted for. (A garbage run could, with probability
    /// about 2^-16 per false candidate, hold a CRC-valid false frame; with at most 40 bytes of
    /// garbage per gap that is below 1e-6 per case.)
    #[test]
    fn resyncs_after_garbage(samples in prop::collection::vec(sample(), 1..20),
                             garbage in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..40), 20),
                             chunk in 1usize..64) {
        let mut bytes = Vec::new();
        let mut want = Vec::new();
        let mut skipped = 0u64;
        for (i, (t, s, d)) in samples.iter().enumerate() {
            bytes.extend_from_slice(&garbage[i]);
            skipped += garbage[i].len() as u64;
            want.push((bytes.len() as u64, i as u16, *t, *s, *d));
            bytes.extend_from_slice(&encode_frame(i as u16, *t, *s, d));
        }
        let mut dec = ImuDecoder::new();
        let mut frames = Vec::new();
        for c in bytes.chunks(chunk) {
            dec.feed(c, &mut frames);
        }
        dec.finish(&mut frames);
        let got: Vec<_> = frames.iter().map(|f| (f.byte_offset, f.seq, f.time_us, f.sensor_id, f.data)).collect();
        prop_assert_eq!(got, want);
        let st = dec.stats();
        prop_assert_eq!(st.bytes_skipped, skipped);
        prop_assert_eq!(st.lost_frames, 0);
        prop_assert_eq!(st.bytes_in, bytes.len() as u64);
    }

    /// Any single damaged frame (bytes flipped, dropped or inserted) costs that frame and
    /// nothing else, and the sequence counter reports it as one lost frame.
    #[test]
    fn one_damaged_frame_is_one_lost_frame(samples in prop::collection::vec(sample(), 3..12),
                                           victim in 0usize..12, at in 0usize..FRAME_LEN,
                                           edit in 0u8..3, value in any::<u8>()) {
        let victim = 1 + victim % (samples.len() - 2);
        let mut bytes = Vec::new();
        let mut want = Vec::new();
        for (i, (t, s, d)) in samples.iter().enumerate() {
            let mut f = encode_frame(i as u16, *t, *s, d).to_vec();
            if i == victim {
                match edit {
                    0 => f[at] ^= value | 1,
                    // Dropping the last CRC byte when it equals the next frame's first sync
                    // byte leaves a valid frame (the next frame's A5 completes it) and costs
                    // the next frame instead: the two streams are the same bytes, not damage
                    // the decoder could attribute.
                    1 => {
                        prop_assume!(!(at == FRAME_LEN - 1 && f[at] == SYNC[0]));
                        f.remove(at);
                    }
                    // Inserting before the frame, or a byte equal to the one before it at
                    // position 1 (A5 A5 5A ..), leaves an intact frame: not damage.
                    _ => {
                        let at = at.max(1);
                        let value = if value == f[at - 1] { value ^ 0x40 } else { value };
                        f.insert(at, value);
                    }
                }
            } else {
                want.push((i as u16, *t, *s, *d));
            }
            bytes.extend_from_slice(&f);
        }
        let (frames, st) = decode(&bytes);
        let got: Vec<_> = frames.iter().map(|f| (f.seq, f.time_us, f.sensor_id, f.data)).collect();
        prop_assert_eq!(got, want);
        prop_assert_eq!(st.lost_frames, 1);
        prop_assert_eq!(st.bytes_in, st.frames * FRAME_LEN as u64 + st.bytes_skipped);
    }

    /// Chunk boundaries never change the result (streaming = batch).
    #[test]
    fn chunking_does_not_change_the_result(bytes in prop::collection::vec(any::<u8>(), 0..400),
                                           frames_at in prop::collection::vec((0usize..400, sample()), 0..6),
                                           cuts in prop::collection::vec(1usize..50, 1..20)) {
        let mut stream = bytes.clone();
        for (k, (at, (t, s, d))) in frames_at.iter().enumerate() {
            let at = (*at).min(stream.len());
            let f = encode_frame(k as u16, *t, *s, d);
            stream.splice(at..at, f.iter().copied());
        }
        let (want_frames, want_stats) = decode(&stream);
        let mut dec = ImuDecoder::new();
        let mut frames = Vec::new();
        let (mut pos, mut k) = (0, 0);
        while pos < stream.len() {
            let n = cuts[k % cuts.len()].min(stream.len() - pos);
            dec.feed(&stream[pos..pos + n], &mut frames);
            pos += n;
            k += 1;
        }
        dec.finish(&mut frames);
        prop_assert_eq!(frames, want_frames);
        prop_assert_eq!(dec.stats(), want_stats);
    }
}
