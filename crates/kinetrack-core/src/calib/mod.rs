//! Calibration: applying a device profile (counts → SI) and fitting one from data.
