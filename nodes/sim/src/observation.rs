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

/// One observable vehicle: id, position and velocity in the intersection frame [-, m, m/s].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observed {
    pub id: u32,
    pub position: crate::geometry::Vec2,
    pub velocity: crate::geometry::Vec2,
}

/// The observation of `av` among `others`: the nearest `vehicles_count − 1` within `range`
/// (ties by id), the AV row absolute, the others relative. The simulator and every planner
/// (which see only `VehicleStateArray`s) build it with this one function.
pub fn observe(config: &ObservationConfig, av: Observed, others: impl IntoIterator<Item = Observed>) -> Observation {
    let count = config.vehicles_count;
    let mut obs = Observation { rows: vec![[0.0; FEATURES]; count], ids: vec![None; count] };
    if count == 0 {
        return obs;
    }
    let (p0, v0) = (av.position, av.velocity);
    obs.rows[0] = [1.0, p0.x, p0.y, v0.x, v0.y];
    obs.ids[0] = Some(av.id);
    let range_sq = config.range.powi(2);
    let mut near: Vec<(f64, Observed)> =
        others.into_iter().map(|o| ((o.position - p0).norm_squared(), o)).filter(|(d, _)| *d <= range_sq).collect();
    near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.id.cmp(&b.1.id)));
    for (row, (_, o)) in near.iter().take(count - 1).enumerate() {
        let dp = o.position - p0;
        let dv = o.velocity - v0;
        obs.rows[row + 1] = [1.0, dp.x, dp.y, dv.x, dv.y];
        obs.ids[row + 1] = Some(o.id);
    }
    obs
}
