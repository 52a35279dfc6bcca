//! Wire codecs: byte-exact encoders and streaming decoders of device formats.

pub mod thesis;
pub mod imu;
