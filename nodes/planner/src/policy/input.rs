//! The policy's input, built from what a planner node receives: the AV's observation (from a
//! `VehicleStateArray`) and, per HV, its DPL latent (`DrivingPriorArray`) and hand-made window
//! features (`HvTrajectoryArray`). The planner, its in-process twin and the trainer (reading
//! bags) all build it here, so training and deployment see the same numbers.

use super::config::{PolicyConfig, RowFrame};
use socialdrive_msgs::msg::{DrivingPriorArray, HvTrajectoryArray, VehicleState, VehicleStateArray};
use socialdrive_sim::geometry::Vec2;
use socialdrive_sim::observation::{self, Observation, ObservationConfig, Observed};
use std::collections::HashMap;

/// The observation of the AV in `states` (`None` without a finite AV). HVs with non-finite
/// values are left out.
pub fn observation_from_states(config: &ObservationConfig, states: &VehicleStateArray) -> Option<Observation> {
    let finite = |v: &VehicleState| [v.x, v.y, v.vx, v.vy].iter().all(|x| x.is_finite());
    let observed =
        |v: &VehicleState| Observed { id: v.id, position: Vec2::new(v.x, v.y), velocity: Vec2::new(v.vx, v.vy) };
    let av = states.vehicles.iter().find(|v| v.role == VehicleState::ROLE_AV)?;
    if !finite(av) {
        return None;
    }
    let hvs = states.vehicles.iter().filter(|v| v.role == VehicleState::ROLE_HV && finite(v)).map(observed);
    Some(observation::observe(config, observed(av), hvs))
}

/// When and how close two points moving at constant velocity come over [0, horizon]: the time
/// [s] and the distance [m] of their closest approach, from the relative position [m] and
/// relative velocity [m/s] (the closest-point-of-approach of collision-risk measures).
pub fn closest_approach(rel_position: [f64; 2], rel_velocity: [f64; 2], horizon: f64) -> (f64, f64) {
    let [px, py] = rel_position;
    let [vx, vy] = rel_velocity;
    let vv = vx * vx + vy * vy;
    let t = if vv > 1e-12 { (-(px * vx + py * vy) / vv).clamp(0.0, horizon) } else { 0.0 };
    (t, ((px + vx * t).powi(2) + (py + vy * t).powi(2)).sqrt())
}

/// Per-HV inputs beyond the kinematics at one instant, by vehicle id: the priors and, for
/// policies that read them, the conflict features.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Priors {
    /// DPL latent μ per HV id.
    pub latents: HashMap<u32, Vec<f32>>,
    /// Hand-made window features per HV id [m/s, m/s², m, rad].
    pub features: HashMap<u32, [f32; 4]>,
    /// Where each HV's path meets the AV's route (`RuleBasedPlanner::conflicts`); an HV
    /// without an entry meets it nowhere.
    pub conflicts: HashMap<u32, ConflictRow>,
}

/// Where one HV's possible path meets the AV's route: of the routes the HV may still take that
/// cross the AV's ahead of both, the one whose conflict zone it reaches soonest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConflictRow {
    /// Share of the HV's possible routes that cross the AV's ahead of both [-].
    pub share: f64,
    /// Arc length from the AV to the zone's entry, negative once inside [m].
    pub av_distance: f64,
    /// Arc length from the HV to its side of the zone's entry, negative once inside [m].
    pub hv_distance: f64,
    /// Arc length from the AV to the zone's exit [m].
    pub av_exit: f64,
    /// Arc length from the HV to its side of the zone's exit [m].
    pub hv_exit: f64,
    /// The AV's time to the entry at its present speed, 0 once inside [s].
    pub av_time: f64,
    /// The HV's time to the entry at its present speed, 0 once inside [s].
    pub hv_time: f64,
    /// The HV's present speed [m/s].
    pub hv_speed: f64,
    /// The HV looks committed to crossing (the rule-based AV's judgement).
    pub committed: bool,
}

impl ConflictRow {
    /// The row's `CONFLICT_WIDTH` columns: distances ÷ `position_scale`, times capped at and
    /// divided by `horizon`; an HV that meets the AV nowhere reads as one far away.
    pub fn columns(
        row: Option<&ConflictRow>,
        position_scale: f64,
        horizon: f64,
    ) -> [f32; super::config::CONFLICT_WIDTH] {
        let time = |t: f64| (t.clamp(0.0, horizon) / horizon) as f32;
        match row {
            Some(c) => [
                c.share as f32,
                (c.av_distance / position_scale) as f32,
                (c.hv_distance / position_scale) as f32,
                time(c.av_time),
                time(c.hv_time),
                f32::from(u8::from(c.committed)),
            ],
            None => [0.0, 1.0, 1.0, 1.0, 1.0, 0.0],
        }
    }
}

impl Priors {
    /// From the DPL node's latents and/or the simulator's trajectories (either may be absent).
    pub fn from_messages(latents: Option<&DrivingPriorArray>, trajectories: Option<&HvTrajectoryArray>) -> Self {
        let latents = latents.map(|m| m.priors.iter().map(|p| (p.id, p.mu.clone())).collect()).unwrap_or_default();
        let features = trajectories
            .map(|m| {
                (0..m.trajectories.len())
                    .map(|i| (m.trajectories[i].id, socialdrive_dpl::features::window_features(m, i)))
                    .collect()
            })
            .unwrap_or_default();
        Priors { latents, features, conflicts: HashMap::new() }
    }
}

/// The rule-based planner's view of the same states (see `PolicyConfig::advisor`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Advice {
    /// Acceleration it would command [m/s²].
    pub acceleration: f64,
    /// It is giving way to someone.
    pub yielding: bool,
    /// It has claimed its way through the intersection.
    pub committed: bool,
}

impl Advice {
    /// The high-level action that carries the advice out through the target-speed ladder:
    /// SLOW_DOWN (0) when the advisor brakes harder than `brake` [m/s²], else SPEED_UP (2)
    /// (the `advisor` policy kind's rule).
    pub fn action(&self, brake: f64) -> u32 {
        if self.acceleration < -brake { 0 } else { 2 }
    }
}

/// What the planner knows of its own AV beyond the observation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AvSelf {
    /// The target speed the previous actions set [m/s].
    pub set_speed: f64,
    /// The advisor's advice (`None`: no usable AV for it; zeros).
    pub advice: Option<Advice>,
}

/// One decision's input: `rows × row_width` features (row-major) and a presence mask.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyInput {
    pub features: Vec<f32>,
    /// 1 for a present row, 0 for padding.
    pub mask: Vec<f32>,
    /// HV rows that needed a prior and had none (missing latent or window).
    pub rows_without_prior: usize,
    /// The actions the shield leaves open (SLOW_DOWN, CRUISE, SPEED_UP); `None`: all. A
    /// closed action gets probability exactly 0 (see `PolicyNet::forward`).
    pub allowed: Option<[bool; super::net::ACTIONS]>,
}

impl PolicyInput {
    /// The actions left open by a decision whose recorded probabilities are `probabilities`:
    /// a shielded decision records its closed actions with probability exactly 0 (an unshielded
    /// softmax never reaches 0 in f32 short of a logit gap above 100).
    pub fn allowed_from_probabilities(
        probabilities: &[f32; super::net::ACTIONS],
    ) -> Option<[bool; super::net::ACTIONS]> {
        probabilities.contains(&0.0).then(|| probabilities.map(|p| p > 0.0))
    }
}

/// The input for `obs` with `priors` (an HV without one gets zeros and the flag) and what the
/// planner knows of its AV (`me`: set speed and advice, read as `config` says).
pub fn build_input(config: &PolicyConfig, obs: &Observation, priors: &Priors, me: &AvSelf) -> PolicyInput {
    let width = config.row_width();
    let prior_width = config.prior_width();
    let mut features = vec![0.0f32; config.rows * width];
    let mut mask = vec![0.0f32; config.rows];
    let mut rows_without_prior = 0;
    let (ps, vs) = (config.position_scale, config.velocity_scale);
    let kin = config.kinematic_width();
    let av = obs.rows.first().copied().unwrap_or([0.0; 5]);
    for (r, (row, id)) in obs.rows.iter().zip(&obs.ids).take(config.rows).enumerate() {
        if row[0] == 0.0 {
            continue;
        }
        mask[r] = 1.0;
        let out = &mut features[r * width..(r + 1) * width];
        let scaled = |k: usize, x: f64| (x / if k < 2 { ps } else { vs }) as f32;
        match config.frame {
            RowFrame::Relative => {
                for k in 0..4 {
                    out[k] = scaled(k, row[k + 1]);
                }
            }
            RowFrame::Both => {
                for k in 0..4 {
                    // The AV row is absolute in the observation, HV rows are relative to it.
                    let (relative, absolute) =
                        if r == 0 { (0.0, row[k + 1]) } else { (row[k + 1], row[k + 1] + av[k + 1]) };
                    out[k] = scaled(k, relative);
                    out[4 + k] = scaled(k, absolute);
                }
            }
        }
        if r == 0 {
            let mut c = config.frame.width();
            if config.set_speed {
                out[c] = (me.set_speed / vs) as f32;
                c += 1;
            }
            if let (true, Some(a)) = (config.advisor, me.advice) {
                out[c] = (a.acceleration / config.advice_acceleration_scale) as f32;
                out[c + 1] = f32::from(u8::from(a.yielding));
                out[c + 2] = f32::from(u8::from(a.committed));
            }
        }
        if config.interaction_features && r > 0 {
            // HV rows of the observation are relative to the AV.
            let (t, d) = closest_approach([row[1], row[2]], [row[3], row[4]], config.interaction_horizon);
            let c = config.interaction_column();
            out[c] = (t / config.interaction_horizon) as f32;
            out[c + 1] = (d / ps) as f32;
        }
        if config.conflict_features && r > 0 {
            let row = id.and_then(|id| priors.conflicts.get(&id));
            let c = config.conflict_column();
            out[c..c + super::config::CONFLICT_WIDTH].copy_from_slice(&ConflictRow::columns(
                row,
                ps,
                config.conflict_horizon,
            ));
        }
        if prior_width == 0 {
            continue;
        }
        let mut have = r > 0; // the AV row carries no prior
        let mut k = kin;
        if have && config.priors.uses_latent() {
            match id.and_then(|id| priors.latents.get(&id)).filter(|mu| mu.len() == config.latent_size) {
                Some(mu) => out[k..k + mu.len()].copy_from_slice(mu),
                None => have = false,
            }
        }
        if config.priors.uses_latent() {
            k += config.latent_size;
        }
        if have && config.priors.uses_features() {
            match id.and_then(|id| priors.features.get(&id)) {
                Some(f) => {
                    for (j, x) in f.iter().enumerate() {
                        out[k + j] = (f64::from(*x) / config.feature_scales[j]) as f32;
                    }
                }
                None => have = false,
            }
        }
        if !have {
            // Partial priors are not mixed in: the row is flagged and its prior zeroed.
            out[kin..kin + prior_width].fill(0.0);
            out[kin + prior_width] = 1.0;
            if r > 0 {
                rows_without_prior += 1;
            }
        }
        if !out.iter().all(|x| x.is_finite()) {
            out.fill(0.0);
            mask[r] = 0.0;
        }
    }
    PolicyInput { features, mask, rows_without_prior, allowed: None }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::config::PriorsKind;

    fn obs() -> Observation {
        Observation {
            rows: vec![[1.0, 0.0, -30.0, 0.0, 9.0], [1.0, 10.0, 20.0, -8.0, -9.0], [0.0; 5]],
            ids: vec![Some(0), Some(7), None],
        }
    }

    #[test]
    fn rows_are_scaled_and_priors_placed_with_a_flag() {
        let cfg = PolicyConfig { rows: 3, latent_size: 2, priors: PriorsKind::Latent, ..relative() };
        let mut p = Priors::default();
        p.latents.insert(7, vec![0.5, -0.25]);
        let inp = build_input(&cfg, &obs(), &p, &AvSelf::default());
        assert_eq!(cfg.row_width(), 7);
        assert_eq!(&inp.features[0..7], &[0.0, -0.3, 0.0, 0.45, 0.0, 0.0, 1.0], "the AV row: absolute, flagged");
        assert_eq!(&inp.features[7..14], &[0.1, 0.2, -0.4, -0.45, 0.5, -0.25, 0.0]);
        assert_eq!(inp.mask, vec![1.0, 1.0, 0.0]);
        assert_eq!(inp.rows_without_prior, 0);
        let none = build_input(&cfg, &obs(), &Priors::default(), &AvSelf::default());
        assert_eq!(&none.features[7..14], &[0.1, 0.2, -0.4, -0.45, 0.0, 0.0, 1.0], "missing latent → zeros, flag");
        assert_eq!(none.rows_without_prior, 1);
    }

    #[test]
    fn features_prior_is_scaled_and_none_has_no_flag() {
        let cfg = PolicyConfig { rows: 3, priors: PriorsKind::Features, ..relative() };
        let mut p = Priors::default();
        p.features.insert(7, [5.0, 1.0, 25.0, 0.0]);
        let inp = build_input(&cfg, &obs(), &p, &AvSelf::default());
        assert_eq!(&inp.features[9..18], &[0.1, 0.2, -0.4, -0.45, 0.5, 0.2, 0.5, 0.0, 0.0]);
        let plain = PolicyConfig { rows: 3, priors: PriorsKind::None, ..relative() };
        assert_eq!(plain.row_width(), 4);
        assert_eq!(build_input(&plain, &obs(), &p, &AvSelf::default()).features.len(), 12);
    }

    /// The simulator's frames as they are, without set speed or advice.
    fn relative() -> PolicyConfig {
        PolicyConfig { frame: RowFrame::Relative, set_speed: false, advisor: false, ..Default::default() }
    }

    #[test]
    fn both_frames_then_set_speed_and_advice_in_the_av_row() {
        let cfg = PolicyConfig { rows: 3, priors: PriorsKind::None, ..Default::default() };
        assert_eq!(cfg.row_width(), 8 + 1 + 3);
        let me =
            AvSelf { set_speed: 4.5, advice: Some(Advice { acceleration: -3.0, yielding: true, committed: false }) };
        let inp = build_input(&cfg, &obs(), &Priors::default(), &me);
        // AV row: relative part zero, absolute (0, −30) m, (0, 9) m/s; set speed 4.5/20; advice.
        assert_eq!(&inp.features[0..12], &[0.0, 0.0, 0.0, 0.0, 0.0, -0.3, 0.0, 0.45, 0.225, -0.5, 1.0, 0.0]);
        // HV row: relative (10, 20) m, (−8, −9) m/s; absolute = AV + relative; no set speed or advice.
        assert_eq!(&inp.features[12..24], &[0.1, 0.2, -0.4, -0.45, 0.1, -0.1, -0.4, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let no_advice = build_input(&cfg, &obs(), &Priors::default(), &AvSelf { set_speed: 9.0, advice: None });
        assert_eq!(&no_advice.features[8..12], &[0.45, 0.0, 0.0, 0.0], "no advisor output: zeros");
    }

    /// The HV 10 m right and 20 m ahead, closing at (−8, −9) m/s: closest after
    /// t = (80 + 180)/145 = 1.793 s, at |(10 − 8t, 20 − 9t)| = 4.57 m.
    #[test]
    fn hv_rows_carry_their_closest_approach_after_the_kinematics() {
        let cfg = PolicyConfig { rows: 3, priors: PriorsKind::None, interaction_features: true, ..relative() };
        assert_eq!(cfg.row_width(), 4 + 2);
        let inp = build_input(&cfg, &obs(), &Priors::default(), &AvSelf::default());
        let t = 260.0 / 145.0;
        let d = ((10.0 - 8.0 * t as f64).powi(2) + (20.0 - 9.0 * t as f64).powi(2)).sqrt();
        assert_eq!(&inp.features[0..6], &[0.0, -0.3, 0.0, 0.45, 0.0, 0.0], "the AV row leaves them at 0");
        assert!((f64::from(inp.features[10]) - t / 5.0).abs() < 1e-6, "{:?}", inp.features);
        assert!((f64::from(inp.features[11]) - d / 100.0).abs() < 1e-6, "{:?}", inp.features);
        let (tc, dc) = closest_approach([10.0, 20.0], [-8.0, -9.0], 1.0);
        assert_eq!(tc, 1.0, "the horizon caps the time");
        assert!((dc - (2.0f64.powi(2) + 11.0f64.powi(2)).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn hv_rows_carry_their_conflict_after_the_closest_approach() {
        let cfg = PolicyConfig {
            rows: 3,
            priors: PriorsKind::None,
            interaction_features: true,
            conflict_features: true,
            ..relative()
        };
        assert_eq!(cfg.row_width(), 4 + 2 + 6);
        assert_eq!(cfg.conflict_column(), 6);
        let mut p = Priors::default();
        let row = ConflictRow {
            share: 2.0 / 3.0,
            av_distance: 25.0,
            hv_distance: -1.0,
            av_exit: 30.0,
            hv_exit: 4.0,
            av_time: 12.5,
            hv_time: 0.0,
            hv_speed: 0.0,
            committed: true,
        };
        p.conflicts.insert(7, row);
        let inp = build_input(&cfg, &obs(), &p, &AvSelf::default());
        assert_eq!(&inp.features[6..12], &[0.0; 6], "the AV row leaves them at 0");
        assert_eq!(&inp.features[18..24], &[2.0 / 3.0, 0.25, -0.01, 1.0, 0.0, 1.0], "horizon 10 s caps 12.5 s");
        let far = build_input(&cfg, &obs(), &Priors::default(), &AvSelf::default());
        assert_eq!(&far.features[18..24], &[0.0, 1.0, 1.0, 1.0, 1.0, 0.0], "no crossing reads as far away");
    }
}
