//! Rest (stillness) detection shared by filters and calibration.
//! Filled in by the rest/filter work; kept as its own module so every filter uses one detector.
