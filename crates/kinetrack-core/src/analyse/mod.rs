//! Analysis of calibrated samples and tracks: gait events and parameters, posture, activity
//! intensity, fall detection, activity recognition, baseline change — one file per method.
