//! Hand-made features of a window, the baseline the latent is held against: mean speed,
//! mean absolute acceleration, minimum gap to a vehicle ahead, and heading change.
//!
//! They are computed from one `HvTrajectoryArray`, the same message the encoder reads: every
//! HV's buffer is sampled at the same instants, so position `valid − 1 − k` of each buffer
//! is k sample periods before the stamp, which gives the other vehicles' positions for the
//! headway.

use socialdrive_msgs::msg::HvTrajectoryArray;

/// Number of features.
pub const FEATURE_COUNT: usize = 4;
/// Feature names, in order.
pub const FEATURE_NAMES: [&str; FEATURE_COUNT] =
    ["mean_speed", "mean_abs_acceleration", "min_gap_ahead", "heading_change"];

/// Gap reported when no vehicle is ahead within range [m].
pub const NO_LEADER_GAP: f64 = 50.0;
/// Half-width of the corridor in which another vehicle counts as ahead [m].
const AHEAD_HALF_WIDTH: f64 = 2.5;
/// Bumper-to-bumper correction: one vehicle length [m].
const VEHICLE_LENGTH: f64 = 5.0;
/// Displacements shorter than this give no heading [m].
const MIN_STEP_FOR_HEADING: f64 = 0.05;

/// Features of trajectory `index` of `msg`: [m/s, m/s², m, rad]. Windows with fewer than
/// three valid positions give zeros for speed and acceleration.
pub fn window_features(msg: &HvTrajectoryArray, index: usize) -> [f32; FEATURE_COUNT] {
    features_and_gaps(msg, index).0
}

/// [`window_features`] and [`gaps_ahead`] of trajectory `index` of `msg` from one pass over
/// the other trajectories (data generation needs both).
pub fn features_and_gaps(msg: &HvTrajectoryArray, index: usize) -> ([f32; FEATURE_COUNT], Vec<f64>) {
    let Some((dt, pts)) = track(msg, index) else { return ([0.0; FEATURE_COUNT], Vec::new()) };
    let speeds: Vec<f64> = pts.windows(2).map(|w| dist(w[0], w[1]) / dt).collect();
    let mean_speed = mean(&speeds);
    let accels: Vec<f64> = speeds.windows(2).map(|w| ((w[1] - w[0]) / dt).abs()).collect();
    let mean_abs_accel = mean(&accels);

    // Headings of the displacements that moved; heading change = last − first, wrapped.
    let headings = headings_of(&pts, dt);
    let first = headings.iter().flatten().next().copied();
    let last = headings.iter().rev().flatten().next().copied();
    let heading_change = match (first, last) {
        (Some(a), Some(b)) => wrap(b - a),
        _ => 0.0,
    };

    // Minimum gap to another HV ahead over the window.
    let gaps = gaps_along(msg, index, &pts, &headings, first);
    let min_gap = gaps.iter().copied().fold(NO_LEADER_GAP, f64::min);
    ([mean_speed as f32, mean_abs_accel as f32, min_gap as f32, heading_change as f32], gaps)
}

/// The gap [m] from trajectory `index` of `msg` to the nearest other HV ahead at each of
/// its valid positions, oldest first ([`NO_LEADER_GAP`] where none is ahead within range):
/// the per-step input of `model.encoder_input: positions_and_gap_ahead`, whose minimum is
/// the `min_gap_ahead` feature.
pub fn gaps_ahead(msg: &HvTrajectoryArray, index: usize) -> Vec<f64> {
    let Some((dt, pts)) = track(msg, index) else { return Vec::new() };
    let headings = headings_of(&pts, dt);
    let first = headings.iter().flatten().next().copied();
    gaps_along(msg, index, &pts, &headings, first)
}

/// The sample period [s] (0.2 when the message's is unusable) and the valid positions of
/// trajectory `index`.
fn track(msg: &HvTrajectoryArray, index: usize) -> Option<(f64, Vec<[f64; 2]>)> {
    let me = msg.trajectories.get(index)?;
    let dt = if msg.sample_period > 0.0 && msg.sample_period.is_finite() { msg.sample_period } else { 0.2 };
    let n = (me.valid as usize).min(me.positions.len());
    Some((dt, me.positions[..n].iter().map(|p| [p.x, p.y]).collect()))
}

/// Heading of each displacement that moved [rad], `None` for the ones that did not.
fn headings_of(pts: &[[f64; 2]], dt: f64) -> Vec<Option<f64>> {
    pts.windows(2)
        .map(|w| {
            let d = [w[1][0] - w[0][0], w[1][1] - w[0][1]];
            (d[0].hypot(d[1]) > MIN_STEP_FOR_HEADING * dt / 0.2).then(|| d[1].atan2(d[0]))
        })
        .collect()
}

/// The gap to the nearest other HV ahead (within the corridor along my latest heading) at
/// each of my positions `pts`, capped at [`NO_LEADER_GAP`].
fn gaps_along(
    msg: &HvTrajectoryArray,
    index: usize,
    pts: &[[f64; 2]],
    headings: &[Option<f64>],
    first: Option<f64>,
) -> Vec<f64> {
    let n = pts.len();
    let mut heading = first.unwrap_or(0.0);
    let mut gaps = Vec::with_capacity(n);
    for (k, &me_p) in pts.iter().enumerate() {
        if let Some(Some(h)) = headings.get(k.saturating_sub(1)) {
            heading = *h;
        }
        let back = n - 1 - k; // sample periods before the stamp
        let (c, s) = (heading.cos(), heading.sin());
        let mut gap = NO_LEADER_GAP;
        for (j, other) in msg.trajectories.iter().enumerate() {
            let m = (other.valid as usize).min(other.positions.len());
            if j == index || back >= m {
                continue;
            }
            let p = &other.positions[m - 1 - back];
            let d = [p.x - me_p[0], p.y - me_p[1]];
            let along = d[0] * c + d[1] * s;
            let across = -d[0] * s + d[1] * c;
            if along > 0.0 && across.abs() < AHEAD_HALF_WIDTH {
                gap = gap.min((along - VEHICLE_LENGTH).max(0.0));
            }
        }
        gaps.push(gap);
    }
    gaps
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;
    use socialdrive_msgs::msg::{HvTrajectory, Position2D};

    fn traj(id: u32, f: impl Fn(usize) -> (f64, f64), valid: u8) -> HvTrajectory {
        let mut t = HvTrajectory { id, valid, ..Default::default() };
        for i in 0..valid as usize {
            let (x, y) = f(i);
            t.positions[i] = Position2D { x, y };
        }
        t
    }

    #[test]
    fn constant_speed_with_a_leader_ahead() {
        // Me: 2 m per 0.2 s eastwards (10 m/s); leader 20 m ahead on the same line.
        let me = traj(1, |i| (2.0 * i as f64, 0.0), 20);
        let leader = traj(2, |i| (20.0 + 2.0 * i as f64, 0.0), 20);
        let side = traj(3, |i| (10.0 + 2.0 * i as f64, 8.0), 20);
        let msg = HvTrajectoryArray { sample_period: 0.2, trajectories: vec![me, leader, side], ..Default::default() };
        let f = window_features(&msg, 0);
        assert!((f[0] - 10.0).abs() < 1e-4, "{f:?}");
        assert!(f[1].abs() < 1e-3);
        assert!((f[2] - 15.0).abs() < 1e-4, "gap = 20 m − one length");
        assert!(f[3].abs() < 1e-6);
        assert_eq!(window_features(&msg, 2)[2] as f64, NO_LEADER_GAP);
    }

    #[test]
    fn the_gap_ahead_is_given_at_every_step_and_its_minimum_is_the_feature() {
        // A leader 20 m ahead that brakes: 2 m per step, then 1 m per step from step 10;
        // its buffer holds 15 positions, so my first five have no leader yet.
        let me = traj(1, |i| (2.0 * i as f64, 0.0), 20);
        let leader = traj(2, |i| (30.0 + 2.0 * (i + 5).min(10) as f64 + (i + 5).saturating_sub(10) as f64, 0.0), 15);
        let msg = HvTrajectoryArray { sample_period: 0.2, trajectories: vec![me, leader], ..Default::default() };
        let gaps = gaps_ahead(&msg, 0);
        assert_eq!(gaps.len(), 20);
        assert!(gaps[..5].iter().all(|&g| g == NO_LEADER_GAP), "{gaps:?}");
        // Step k ≥ 5: leader at its position k − 5; the gap closes by 1 m a step from step 10.
        for (k, &g) in gaps.iter().enumerate().skip(5) {
            let leader_x = 30.0 + 2.0 * k.min(10) as f64 + k.saturating_sub(10) as f64;
            assert!((g - (leader_x - 2.0 * k as f64 - 5.0)).abs() < 1e-9, "step {k}: {g}");
        }
        let min = gaps.iter().copied().fold(NO_LEADER_GAP, f64::min);
        assert_eq!(window_features(&msg, 0)[2], min as f32);
        assert!((min - 16.0).abs() < 1e-9, "the gap at the last step: 30 + 20 + 9 − 38 − 5");
        assert!(gaps_ahead(&msg, 7).is_empty());
    }

    #[test]
    fn a_left_turn_changes_heading_by_a_quarter_turn() {
        let r = 13.0;
        let me = traj(
            1,
            |i| {
                let a = -std::f64::consts::FRAC_PI_2 + std::f64::consts::FRAC_PI_2 * i as f64 / 19.0;
                (r * a.cos(), r * a.sin())
            },
            20,
        );
        let msg = HvTrajectoryArray { sample_period: 0.2, trajectories: vec![me], ..Default::default() };
        let f = window_features(&msg, 0);
        // Chord headings: first and last chord lie half a step inside the arc ends.
        let expected = std::f64::consts::FRAC_PI_2 * 18.0 / 19.0;
        assert!((f[3] as f64 - expected).abs() < 1e-3, "{f:?}");
    }
}
