//! How each wire format's sample words become the calibration's count fields (the core's
//! registry of count layouts; `docs/architecture.md`, adding a wire format).

/// Wire formats a profile may name; the decoder must know each one.
pub const WIRE_FORMATS: &[&str] = &["thesis22", "imu28", "wt901"];
/// Data fields per sample row of the calibration (the thesis packet's nine fields without tick
/// and sync). A wire format with fewer words uses the first ones; the rest are unmapped.
pub const DATA_FIELDS: usize = 9;

/// How a wire format's sample words become the calibration's count fields.
///
/// - `thesis22`: nine unsigned 13-bit fields, Table 5.1 order, used as they are.
/// - `imu28` (docs/wire-imu.md): seven two's-complement int16 words (acc xyz, gyr xyz,
///   temperature) in fields 0..6. They are read as *offset binary*, `count = word + 32768`, i.e.
///   as the counts of a 16-bit converter whose mid-scale is 32768. One count model (offset,
///   scale, rails 0 and 65535 = the sensor's own saturation codes −32768 and +32767) then serves
///   both formats, and the thesis path stays exactly as it was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WireLayout {
    /// Sample words per frame: valid channel indices are 0..words−1.
    pub words: usize,
    /// ADC resolution the words imply, if fixed by the format.
    pub bits: Option<u32>,
    /// Added to each word to give its count (32768 for int16 words).
    pub count_offset: i32,
}

pub fn wire_layout(wire_format: &str) -> Option<WireLayout> {
    match wire_format {
        "thesis22" => Some(WireLayout {
            words: DATA_FIELDS,
            bits: None,
            count_offset: 0,
        }),
        // imu28 and wt901 (docs/wire-wt901.md: acc xyz, gyr xyz, temperature) carry the same
        // seven int16 words.
        "imu28" | "wt901" => Some(WireLayout {
            words: 7,
            bits: Some(16),
            count_offset: 32768,
        }),
        _ => None,
    }
}
