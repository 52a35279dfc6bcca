//! Device profile: how one device's counts become SI units.
//!
//! The JSON document is parsed by hand (not by derive) so that every error names the field
//! (`acc.misalignment[1]`, `channels.gyr`), and the original document is kept so fields this
//! code does not know (`_doc`, noise densities, calibration history) survive a save.
//!
//! Conversion model (per sample; `u` = the sensor's own axes, before misalignment):
//! - accelerometer: `u_i = ((c_i − mid)·counts_to_g + offset_g_i) / scale_i` [g],
//!   `acc = misalignment_acc · u · g0` [m/s²] (the thesis's C.3 formula when misalignment = I);
//! - temperature: `T = ref_c + (c − counts_at_ref) / counts_per_c` [°C];
//! - gyroscope: `b_i(T) = bias_counts_i + k1_i (T_i − temp_ref_c) + k2_i (T_i − temp_ref_c)²`,
//!   `v_i = (c_i − b_i(T_i))·counts_to_rad_s`, `gyr = misalignment_gyr · v` [rad/s],
//!   where `T_i` is the temperature sensor paired with gyro axis i (`channels.temp[i]`, or the
//!   single sensor for every axis).

use serde_json::{Map, Value};

use super::linalg::{inv3, mat_mul, mat_vec, Mat3};
use crate::error::{Error, Result};
use crate::GRAVITY_M_S2;

pub const PROFILE_FORMAT: &str = "kinetrack-device-profile";
pub const PROFILE_VERSION: u64 = 1;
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

#[derive(Debug, Clone, PartialEq)]
pub struct Adc {
    pub bits: u32,
    pub mid_scale_counts: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Channels {
    /// Data-field index of acc x, y, z.
    pub acc: [usize; 3],
    /// Data-field index of gyro x, y, z.
    pub gyr: [usize; 3],
    /// One temperature field per gyro axis, or a single field shared by all three.
    pub temp: Vec<usize>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct AccParams {
    pub counts_to_g: f64,
    pub offset_g: [f64; 3],
    pub scale: [f64; 3],
    pub misalignment: Mat3,
    pub range_g: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct GyrParams {
    pub counts_to_rad_s: f64,
    pub bias_counts: [f64; 3],
    pub temp_bias_counts_per_c: [f64; 3],
    pub temp_bias_counts_per_c2: [f64; 3],
    pub temp_ref_c: f64,
    pub misalignment: Mat3,
    pub range_rad_s: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct TempParams {
    pub ref_c: f64,
    pub counts_at_ref: f64,
    pub counts_per_c: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    pub name: String,
    pub wire_format: String,
    pub tick_hz: f64,
    pub adc: Adc,
    pub channels: Channels,
    pub acc: AccParams,
    pub gyr: GyrParams,
    pub temp: TempParams,
    /// The document as read; known fields are overwritten from the struct on save.
    raw: Map<String, Value>,
}

fn malformed(path: &str, what: impl std::fmt::Display) -> Error {
    Error::format(format!("device profile field '{path}' {what}"))
}

fn field<'a>(obj: &'a Map<String, Value>, parent: &str, key: &str) -> Result<&'a Value> {
    let path = join(parent, key);
    obj.get(key).ok_or_else(|| malformed(&path, "is missing"))
}

fn join(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_string()
    } else {
        format!("{parent}.{key}")
    }
}

fn object<'a>(v: &'a Value, path: &str) -> Result<&'a Map<String, Value>> {
    v.as_object()
        .ok_or_else(|| malformed(path, format!("must be an object; got {v}")))
}

fn number(v: &Value, path: &str) -> Result<f64> {
    let x = v
        .as_f64()
        .ok_or_else(|| malformed(path, format!("must be a number; got {v}")))?;
    if !x.is_finite() {
        return Err(malformed(path, "is not finite"));
    }
    Ok(x)
}

fn num_field(obj: &Map<String, Value>, parent: &str, key: &str) -> Result<f64> {
    number(field(obj, parent, key)?, &join(parent, key))
}

fn vec3(v: &Value, path: &str) -> Result<[f64; 3]> {
    let arr = v
        .as_array()
        .ok_or_else(|| malformed(path, format!("must be a list of 3 numbers; got {v}")))?;
    if arr.len() != 3 {
        return Err(malformed(
            path,
            format!("must have 3 entries (x, y, z); got {}", arr.len()),
        ));
    }
    let mut out = [0.0; 3];
    for (i, x) in arr.iter().enumerate() {
        out[i] = number(x, &format!("{path}[{i}]"))?;
    }
    Ok(out)
}

fn vec3_field(
    obj: &Map<String, Value>,
    parent: &str,
    key: &str,
    default: Option<[f64; 3]>,
) -> Result<[f64; 3]> {
    match (obj.get(key), default) {
        (None, Some(d)) => Ok(d),
        _ => vec3(field(obj, parent, key)?, &join(parent, key)),
    }
}

fn mat3(v: &Value, path: &str) -> Result<Mat3> {
    let rows = v
        .as_array()
        .ok_or_else(|| malformed(path, format!("must be a 3×3 list of lists; got {v}")))?;
    if rows.len() != 3 {
        return Err(malformed(
            path,
            format!("must be 3×3; got {} rows", rows.len()),
        ));
    }
    let mut out = [[0.0; 3]; 3];
    for (i, r) in rows.iter().enumerate() {
        let rp = format!("{path}[{i}]");
        let cols = r
            .as_array()
            .ok_or_else(|| malformed(&rp, format!("must be a row of 3 numbers; got {r}")))?;
        if cols.len() != 3 {
            return Err(malformed(
                path,
                format!("must be 3×3; row {i} has {} entries", cols.len()),
            ));
        }
        for (j, x) in cols.iter().enumerate() {
            out[i][j] = number(x, &format!("{path}[{i}][{j}]"))?;
        }
    }
    if inv3(&out).is_none() {
        return Err(Error::value(format!(
            "device profile field '{path}' is singular: {out:?}"
        )));
    }
    Ok(out)
}

fn indices(v: &Value, path: &str, n_fields: usize, wire: &str) -> Result<Vec<usize>> {
    let last = n_fields - 1;
    let arr = v.as_array().ok_or_else(|| {
        malformed(
            path,
            format!("must be a list of data-field indices; got {v}"),
        )
    })?;
    arr.iter()
        .enumerate()
        .map(|(i, x)| {
            let k = x.as_u64().ok_or_else(|| {
                malformed(
                    &format!("{path}[{i}]"),
                    format!("must be an index 0..{last}; got {x}"),
                )
            })?;
            if k as usize >= n_fields {
                return Err(malformed(
                    &format!("{path}[{i}]"),
                    format!("is {k}; {wire} data-field indices are 0..{last}"),
                ));
            }
            Ok(k as usize)
        })
        .collect()
}

fn three(v: Vec<usize>, path: &str) -> Result<[usize; 3]> {
    <[usize; 3]>::try_from(v.as_slice()).map_err(|_| {
        malformed(
            path,
            format!("must list 3 indices (x, y, z); got {}", v.len()),
        )
    })
}

fn nonzero(x: f64, path: &str) -> Result<f64> {
    if x == 0.0 {
        return Err(Error::value(format!(
            "device profile field '{path}' is zero; it divides or scales every sample"
        )));
    }
    Ok(x)
}

fn positive(x: f64, path: &str) -> Result<f64> {
    if !(x > 0.0) {
        return Err(Error::value(format!(
            "device profile field '{path}' must be positive; got {x}"
        )));
    }
    Ok(x)
}

fn mat_value(m: &Mat3) -> Value {
    Value::from(
        m.iter()
            .map(|r| Value::from(r.to_vec()))
            .collect::<Vec<_>>(),
    )
}

/// Write `entries` into the object at `key` of `doc`, keeping its other members.
fn merge(doc: &mut Map<String, Value>, key: &str, entries: Vec<(&str, Value)>) {
    let slot = doc
        .entry(key.to_string())
        .or_insert_with(|| Value::Object(Map::new()));
    if !slot.is_object() {
        *slot = Value::Object(Map::new());
    }
    let obj = slot.as_object_mut().expect("made an object above");
    for (k, v) in entries {
        obj.insert(k.to_string(), v);
    }
}

impl Profile {
    pub fn from_json(text: &str) -> Result<Profile> {
        let value: Value = serde_json::from_str(text)
            .map_err(|e| Error::format(format!("device profile is not valid JSON: {e}")))?;
        Profile::from_value(value)
    }

    pub fn from_value(value: Value) -> Result<Profile> {
        let doc = object(&value, "(top level)")?;
        let format = field(doc, "", "format")?;
        if format.as_str() != Some(PROFILE_FORMAT) {
            return Err(malformed(
                "format",
                format!("must be \"{PROFILE_FORMAT}\"; got {format}"),
            ));
        }
        let version = field(doc, "", "version")?;
        if version.as_u64() != Some(PROFILE_VERSION) {
            return Err(malformed(
                "version",
                format!("is {version}; this kinetrack reads version {PROFILE_VERSION}"),
            ));
        }
        let name = field(doc, "", "name")?
            .as_str()
            .ok_or_else(|| malformed("name", "must be a string"))?
            .to_string();
        let wire = field(doc, "", "wire_format")?;
        let wire_format = wire
            .as_str()
            .ok_or_else(|| malformed("wire_format", "must be a string"))?;
        let layout = wire_layout(wire_format).ok_or_else(|| {
            Error::value(format!(
                "device profile field 'wire_format' is {wire}: unknown wire format (known: {})",
                WIRE_FORMATS.join(", ")
            ))
        })?;
        let tick_hz = positive(num_field(doc, "", "tick_hz")?, "tick_hz")?;

        let a = object(field(doc, "", "adc")?, "adc")?;
        let bits_v = field(a, "adc", "bits")?;
        let bits = bits_v
            .as_u64()
            .filter(|b| (1..=16).contains(b))
            .ok_or_else(|| {
                malformed(
                    "adc.bits",
                    format!("must be an integer 1..16 (counts are u16); got {bits_v}"),
                )
            })? as u32;
        if let Some(need) = layout.bits.filter(|&b| b != bits) {
            return Err(Error::value(format!(
                "device profile field 'adc.bits' is {bits}; wire format {wire_format} carries {need}-bit words"
            )));
        }
        let mid = num_field(a, "adc", "mid_scale_counts")?;
        let max = ((1u32 << bits) - 1) as f64;
        if !(mid > 0.0 && mid < max) {
            return Err(Error::value(format!(
                "device profile field 'adc.mid_scale_counts' is {mid}; must lie inside 0..{max}"
            )));
        }

        let c = object(field(doc, "", "channels")?, "channels")?;
        let ix = |key: &str| {
            indices(
                field(c, "channels", key)?,
                &format!("channels.{key}"),
                layout.words,
                wire_format,
            )
        };
        let acc_ch = three(ix("acc")?, "channels.acc")?;
        let gyr_ch = three(ix("gyr")?, "channels.gyr")?;
        let temp_ch = ix("temp")?;
        if temp_ch.len() != 1 && temp_ch.len() != 3 {
            return Err(malformed(
                "channels.temp",
                format!(
                    "must list 1 or 3 indices (one per gyro axis or one shared); got {}",
                    temp_ch.len()
                ),
            ));
        }
        let mut seen = [false; DATA_FIELDS];
        for &k in acc_ch
            .iter()
            .chain(&gyr_ch)
            .chain(temp_ch.iter().take(if temp_ch.len() == 1 { 1 } else { 3 }))
        {
            if seen[k] {
                return Err(Error::value(format!(
                    "device profile 'channels' uses data field {k} twice"
                )));
            }
            seen[k] = true;
        }

        let ac = object(field(doc, "", "acc")?, "acc")?;
        let acc = AccParams {
            counts_to_g: nonzero(num_field(ac, "acc", "counts_to_g")?, "acc.counts_to_g")?,
            offset_g: vec3_field(ac, "acc", "offset_g", Some([0.0; 3]))?,
            scale: vec3_field(ac, "acc", "scale", Some([1.0; 3]))?,
            misalignment: match ac.get("misalignment") {
                None => identity(),
                Some(v) => mat3(v, "acc.misalignment")?,
            },
            range_g: positive(num_field(ac, "acc", "range_g")?, "acc.range_g")?,
        };
        for (i, s) in acc.scale.iter().enumerate() {
            nonzero(*s, &format!("acc.scale[{i}]"))?;
        }

        let gc = object(field(doc, "", "gyr")?, "gyr")?;
        let gyr = GyrParams {
            counts_to_rad_s: nonzero(
                num_field(gc, "gyr", "counts_to_rad_s")?,
                "gyr.counts_to_rad_s",
            )?,
            bias_counts: vec3_field(gc, "gyr", "bias_counts", None)?,
            temp_bias_counts_per_c: vec3_field(
                gc,
                "gyr",
                "temp_bias_counts_per_c",
                Some([0.0; 3]),
            )?,
            temp_bias_counts_per_c2: vec3_field(
                gc,
                "gyr",
                "temp_bias_counts_per_c2",
                Some([0.0; 3]),
            )?,
            temp_ref_c: match gc.get("temp_ref_c") {
                None => 25.0,
                Some(v) => number(v, "gyr.temp_ref_c")?,
            },
            misalignment: match gc.get("misalignment") {
                None => identity(),
                Some(v) => mat3(v, "gyr.misalignment")?,
            },
            range_rad_s: positive(num_field(gc, "gyr", "range_rad_s")?, "gyr.range_rad_s")?,
        };

        let tc = object(field(doc, "", "temp")?, "temp")?;
        let temp = TempParams {
            ref_c: num_field(tc, "temp", "ref_c")?,
            counts_at_ref: num_field(tc, "temp", "counts_at_ref")?,
            counts_per_c: nonzero(num_field(tc, "temp", "counts_per_c")?, "temp.counts_per_c")?,
        };

        Ok(Profile {
            name,
            wire_format: wire_format.to_string(),
            tick_hz,
            adc: Adc {
                bits,
                mid_scale_counts: mid,
            },
            channels: Channels {
                acc: acc_ch,
                gyr: gyr_ch,
                temp: temp_ch,
            },
            acc,
            gyr,
            temp,
            raw: doc.clone(),
        })
    }

    /// The document with this struct's values written over the one it was read from.
    pub fn to_value(&self) -> Value {
        let mut doc = self.raw.clone();
        doc.insert("format".into(), PROFILE_FORMAT.into());
        doc.insert("version".into(), PROFILE_VERSION.into());
        doc.insert("name".into(), self.name.clone().into());
        doc.insert("wire_format".into(), self.wire_format.clone().into());
        doc.insert("tick_hz".into(), self.tick_hz.into());
        merge(
            &mut doc,
            "adc",
            vec![
                ("bits", self.adc.bits.into()),
                ("mid_scale_counts", self.adc.mid_scale_counts.into()),
            ],
        );
        merge(
            &mut doc,
            "channels",
            vec![
                ("acc", self.channels.acc.to_vec().into()),
                ("gyr", self.channels.gyr.to_vec().into()),
                ("temp", self.channels.temp.clone().into()),
            ],
        );
        let a = &self.acc;
        merge(
            &mut doc,
            "acc",
            vec![
                ("counts_to_g", a.counts_to_g.into()),
                ("offset_g", a.offset_g.to_vec().into()),
                ("scale", a.scale.to_vec().into()),
                ("misalignment", mat_value(&a.misalignment)),
                ("range_g", a.range_g.into()),
            ],
        );
        let g = &self.gyr;
        merge(
            &mut doc,
            "gyr",
            vec![
                ("counts_to_rad_s", g.counts_to_rad_s.into()),
                ("bias_counts", g.bias_counts.to_vec().into()),
                (
                    "temp_bias_counts_per_c",
                    g.temp_bias_counts_per_c.to_vec().into(),
                ),
                (
                    "temp_bias_counts_per_c2",
                    g.temp_bias_counts_per_c2.to_vec().into(),
                ),
                ("temp_ref_c", g.temp_ref_c.into()),
                ("misalignment", mat_value(&g.misalignment)),
                ("range_rad_s", g.range_rad_s.into()),
            ],
        );
        let t = &self.temp;
        merge(
            &mut doc,
            "temp",
            vec![
                ("ref_c", t.ref_c.into()),
                ("counts_at_ref", t.counts_at_ref.into()),
                ("counts_per_c", t.counts_per_c.into()),
            ],
        );
        Value::Object(doc)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.to_value()).expect("a JSON value always serialises")
    }

    /// How this profile's wire format carries the count fields (validated on load).
    pub fn wire_layout(&self) -> WireLayout {
        wire_layout(&self.wire_format).expect("validated on load")
    }

    /// Largest count the ADC can produce (the upper rail); the lower rail is 0.
    pub fn adc_max_counts(&self) -> u16 {
        ((1u32 << self.adc.bits) - 1) as u16
    }

    /// Fold an accelerometer correction `acc_true = T · (acc − offset_m_s2)` (from a fit on this
    /// profile's output) into the profile. The new misalignment is written with a unit diagonal;
    /// its column norms go to the per-axis scales, so the offset/scale fields keep their meaning.
    pub fn with_acc_correction(&self, offset_m_s2: &[f64; 3], t: &Mat3) -> Result<Profile> {
        if !offset_m_s2
            .iter()
            .chain(t.iter().flatten())
            .all(|v| v.is_finite())
        {
            return Err(Error::value("accelerometer correction is not finite"));
        }
        inv3(t).ok_or_else(|| {
            Error::value(format!(
                "accelerometer correction matrix is singular: {t:?}"
            ))
        })?;
        let m_old = &self.acc.misalignment;
        let m_old_inv = inv3(m_old).expect("validated on load");
        // acc = g0·M·u, so acc − b = g0·M·(u − d) with d = M⁻¹ b / g0, i.e. offset_g −= scale ∘ d.
        let d = mat_vec(&m_old_inv, offset_m_s2).map(|x| x / GRAVITY_M_S2);
        let m_new = mat_mul(t, m_old);
        let mut out = self.clone();
        for j in 0..3 {
            let dj = m_new[j][j];
            if dj.abs() < 1e-6 {
                return Err(Error::value(format!(
                    "accelerometer correction leaves axis {j} with no sensitivity"
                )));
            }
            out.acc.offset_g[j] = self.acc.offset_g[j] - self.acc.scale[j] * d[j];
            out.acc.scale[j] = self.acc.scale[j] / dj;
            for i in 0..3 {
                out.acc.misalignment[i][j] = m_new[i][j] / dj;
            }
        }
        Ok(out)
    }

    /// Add a gyro bias model `Δb(T) = bias + slope·(T − temp_ref_c) + curvature·(T − temp_ref_c)²`
    /// (rad/s, measured on this profile's output at rest) to the count-space bias model, so the
    /// new profile reads zero where this one read Δb. Exact when the misalignment is diagonal or
    /// the three temperatures are equal; otherwise to first order in the cross-axis terms.
    pub fn with_gyro_bias_model(
        &self,
        bias_rad_s: &[f64; 3],
        slope_rad_s_per_c: &[f64; 3],
        curvature_rad_s_per_c2: &[f64; 3],
    ) -> Result<Profile> {
        if !bias_rad_s
            .iter()
            .chain(slope_rad_s_per_c)
            .chain(curvature_rad_s_per_c2)
            .all(|v| v.is_finite())
        {
            return Err(Error::value("gyro bias model is not finite"));
        }
        let m_inv = inv3(&self.gyr.misalignment).expect("validated on load");
        let k = self.gyr.counts_to_rad_s;
        let to_counts = |v: &[f64; 3]| mat_vec(&m_inv, v).map(|x| x / k);
        let (b, s, c) = (
            to_counts(bias_rad_s),
            to_counts(slope_rad_s_per_c),
            to_counts(curvature_rad_s_per_c2),
        );
        let mut out = self.clone();
        for i in 0..3 {
            out.gyr.bias_counts[i] += b[i];
            out.gyr.temp_bias_counts_per_c[i] += s[i];
            out.gyr.temp_bias_counts_per_c2[i] += c[i];
        }
        Ok(out)
    }
}

pub fn identity() -> Mat3 {
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
}

#[cfg(test)]
mod tests {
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
        let e =
            edited(|v| v["acc"]["misalignment"] = serde_json::json!([[1, 0], [0, 1]])).unwrap_err();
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
        let e = edited(|v| {
            v["gyr"]["misalignment"] = serde_json::json!([[1, 0, 0], [1, 0, 0], [0, 0, 1]])
        })
        .unwrap_err();
        assert!(e.message.contains("singular"), "{}", e.message);
    }
}
