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
use super::profile_json::*;
use crate::error::{Error, Result};
use crate::GRAVITY_M_S2;

use super::wire_layout::{wire_layout, WireLayout, DATA_FIELDS, WIRE_FORMATS};

pub const PROFILE_FORMAT: &str = "kinetrack-device-profile";
pub const PROFILE_VERSION: u64 = 1;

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
#[path = "profile_tests.rs"]
mod tests;
