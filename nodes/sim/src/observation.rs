//! What the AV observes: the nearest vehicles' [presence, x, y, vx, vy], AV row first.
//!
//! The AV's own row holds its absolute position (intersection frame, origin at the centre)
//! and velocity; every other row is relative to the AV. Values are in SI units, not scaled:
//! normalising is the policy's business. Rows beyond the vehicles in range are all zero.

use serde::{Deserialize, Serialize};

/// Number of features per row: presence, x, y, vx, vy.
pub const FEATURES: usize = 5;

/// Observation settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObservationConfig {
    /// Rows, the AV included [-].
    pub vehicles_count: usize,
    /// Vehicles farther than this from the AV are not observed [m].
    pub range: f64,
}

impl Default for ObservationConfig {
    fn default() -> Self {
        Self { vehicles_count: 15, range: 100.0 }
    }
}

/// The AV's observation.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Observation {
    /// `vehicles_count` rows of [presence, x, y, vx, vy] [-, m, m, m/s, m/s].
    pub rows: Vec<[f64; FEATURES]>,
    /// The vehicle id behind each row (`None` for empty rows).
    pub ids: Vec<Option<u32>>,
}

impl Observation {
    /// Flattened row-major features.
    pub fn flat(&self) -> Vec<f64> {
        self.rows.iter().flatten().copied().collect()
    }
}
