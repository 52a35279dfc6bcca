//! Reading the decoders' golden vectors, `tests/vectors/<format>/<name>.hex` (hex bytes, `#`
//! comments) and `<name>.expected.json`, for the Rust tests: the wire unit tests use it as a
//! module, `tests/wire_thesis_vectors.rs` includes this file by path.

use std::path::PathBuf;

use serde_json::Value;

pub fn vectors_dir(format: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/vectors")
        .join(format)
}

/// The bytes of a `.hex` file: pairs of hex digits, white space and `#` comments ignored.
pub fn read_hex(text: &str) -> Vec<u8> {
    let digits: String = text
        .lines()
        .map(|l| l.split('#').next().unwrap_or(""))
        .flat_map(|l| l.split_whitespace())
        .collect();
    assert!(digits.len().is_multiple_of(2), "odd number of hex digits");
    (0..digits.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&digits[i..i + 2], 16).expect("hex digit"))
        .collect()
}

/// Every vector of a format, by name: (name, bytes, expected document).
pub fn vectors(format: &str) -> Vec<(String, Vec<u8>, Value)> {
    let dir = vectors_dir(format);
    let mut names: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "hex"))
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|p| {
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            let bytes = read_hex(&std::fs::read_to_string(&p).unwrap());
            let doc: Value = serde_json::from_str(
                &std::fs::read_to_string(p.with_extension("expected.json")).unwrap(),
            )
            .unwrap();
            (name, bytes, doc)
        })
        .collect()
}
