//! Navigation: strapdown integration, zero-velocity detection and updates, step-and-heading
//! dead reckoning, smoothing — one file per method.
