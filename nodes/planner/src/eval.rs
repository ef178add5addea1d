//! The one yardstick every policy is measured with: per-episode metrics computed from the
//! pipeline's messages alone (so the in-process loop and a DDS recording give the same numbers),
//! and their summary with 95 % confidence intervals.
//!
//! Post-encroachment time (PET) for the AV and each HV whose path crosses the AV's (merging
//! paths are left out: after the merge the two follow each other in one lane): the time between the first of the two leaving their shared conflict zone and the
//! second entering it (0 when both were in it at once). Zones are the simulator's conflict
//! zones (arc-length stretches of both routes where bodies inflated by a margin would touch);
//! positions are projected on each vehicle's route, the HVs' routes taken from the ground-truth
//! topic (evaluation only: the planner never reads it).

use crate::lockstep::PipelineMessage;
use crate::stats::{MeanCi, Rate};
use serde::Serialize;
use socialdrive_msgs::msg::{GroundTruthArray, StepOutcome, VehicleState, VehicleStateArray};
use socialdrive_sim::SimConfig;
use socialdrive_sim::conflicts::{ConflictTable, Relation, Zone, ZoneGeometry};
use socialdrive_sim::convert::nanos_from_time;
use socialdrive_sim::geometry::Vec2;
use socialdrive_sim::layout::{Arm, Layout, RouteId, Turn, route_id};
use socialdrive_sim::stats::quantile_sorted;
use std::collections::{BTreeMap, HashMap, HashSet};

/// First seed of the evaluation range: training draws its episode seeds below it (see
/// [`training_seed`]), so evaluation episodes are never trained on.
pub const EVAL_SEED_START: u64 = 1 << 40;

/// First seed of the validation block: choices (reward settings, seeds to ship, learner
/// settings) are made on seeds from here, never on a test block [-].
pub const VALIDATION_SEED_START: u64 = 1 << 41;

/// Rollout workers a training run may have (6 bits of the episode index) [-].
pub const MAX_TRAINING_WORKERS: u32 = 64;
/// Episodes one worker may run per update (12 bits) [-].
pub const MAX_EPISODES_PER_UPDATE: u64 = 4096;
/// Updates a training run may have (22 bits) [-].
pub const MAX_TRAINING_UPDATES: u64 = 1 << 22;

fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// The episode seed of training run `run_seed`, rollout worker `worker`, update `update`, its
/// `episode`-th episode of that update: always below [`EVAL_SEED_START`], and no two of one
/// run collide. The index (update: 22 bits, worker: 6, episode: 12) is put through a
/// four-round Feistel permutation of the 40-bit range keyed by all 64 bits of `run_seed`: a
/// bijection, so distinct indices give distinct seeds, and different runs draw unrelated
/// seeds. Fields past their bounds ([`MAX_TRAINING_UPDATES`], [`MAX_TRAINING_WORKERS`],
/// [`MAX_EPISODES_PER_UPDATE`]; the trainer refuses such runs) wrap.
pub fn training_seed(run_seed: u64, worker: u32, update: u64, episode: u64) -> u64 {
    const HALF: u64 = 0xF_FFFF; // 20 bits
    let index = ((update % MAX_TRAINING_UPDATES) << 18)
        | ((u64::from(worker) % u64::from(MAX_TRAINING_WORKERS)) << 12)
        | (episode % MAX_EPISODES_PER_UPDATE);
    let (mut left, mut right) = (index >> 20, index & HALF);
    for round in 0..4u64 {
        let key = splitmix64(run_seed ^ round.wrapping_mul(0xD1B5_4A32_D192_ED03));
        let f = splitmix64(right ^ key) & HALF;
        (left, right) = (right, left ^ f);
    }
    (left << 20) | right
}

/// One episode as measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeMetrics {
    pub episode: u32,
    pub seed: u64,
    /// "arrived", "collided" or "timed_out".
    pub outcome: &'static str,
    pub steps: u32,
    pub return_global: f64,
    pub return_ego: f64,
    pub return_coord: f64,
    /// Time from the episode's start to arrival [s].
    pub travel_time: Option<f64>,
    /// The AV's speed averaged over the episode's sub-steps [m/s].
    pub av_mean_speed: f64,
    /// Every vehicle's speed averaged over vehicles and sub-steps [m/s].
    pub all_mean_speed: f64,
    /// PET per HV that shared a conflict zone with the AV and passed it [s].
    pub pets: Vec<f64>,
    /// The same passages with who and when, in HV id order (as `pets`).
    pub interactions: Vec<Interaction>,
    /// Decisions (`/planner/action` messages).
    pub decisions: u32,
    /// Decisions with no `/dpl/latents` of their stamp (the planner used fallback latents).
    pub decisions_without_latents: u32,
    /// Decisions by action: SLOW_DOWN, CRUISE, SPEED_UP [-].
    pub action_counts: [u32; 3],
    /// Decisions at which the shield closed an action (recorded as probability exactly 0) [-].
    pub shield_interventions: u32,
}

/// The AV and one HV through the crossing zone their routes share.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Interaction {
    /// The HV's vehicle id.
    pub hv: u32,
    /// Post-encroachment time: from the first one leaving the zone to the second entering [s].
    pub pet: f64,
    /// The AV entered the zone first.
    pub av_first: bool,
    /// When the second one entered the zone, from the episode's start [s].
    pub time: f64,
}

#[derive(Debug, Default)]
struct ZoneTimes {
    enter: Option<f64>,
    exit: Option<f64>,
}

/// Accumulates the messages of a run into episode metrics.
pub struct Evaluator {
    layout: Layout,
    table: ConflictTable,
    av_route: RouteId,
    base_seed: u64,
    /// Whether decisions are expected to read latents (counts the fallbacks).
    expects_latents: bool,
    episodes: Vec<EpisodeMetrics>,
    // The episode in progress.
    start_ns: Option<u64>,
    routes: HashMap<u32, RouteId>,
    /// Each HV's last arc length on its route (the next projection's hint) [m].
    tracked: BTreeMap<u32, f64>,
    av_s: Option<f64>,
    zones: HashMap<u32, (Zone, ZoneTimes, ZoneTimes)>,
    latent_stamps: HashSet<u64>,
    action_stamps: Vec<u64>,
    /// This episode's actions by index (SLOW_DOWN, CRUISE, SPEED_UP).
    action_counts: [u32; 3],
    /// This episode's shielded decisions.
    shield_interventions: u32,
    av_speed: (f64, u64),
    all_speed: (f64, u64),
    returns: [f64; 3],
    /// Stamp of the last finished episode's end: the windows, ground truth and latents
    /// published at it belong to that episode, not to the next [ns].
    closed_at: Option<u64>,
}

impl Evaluator {
    pub fn new(config: &SimConfig, expects_latents: bool) -> Self {
        let layout = Layout::new(config.layout.clone());
        // The conflict area proper: where the two bodies' swept paths overlap, without the
        // clearance margin the drivers keep.
        let geometry =
            ZoneGeometry { margin: 0.0, ..ZoneGeometry::for_body(config.vehicle.length, config.vehicle.width) };
        let table = ConflictTable::new(&layout, geometry);
        Self {
            layout,
            table,
            av_route: route_id(config.av.arm, config.av.turn),
            base_seed: config.seed,
            expects_latents,
            episodes: Vec::new(),
            start_ns: None,
            routes: HashMap::new(),
            tracked: BTreeMap::new(),
            av_s: None,
            zones: HashMap::new(),
            latent_stamps: HashSet::new(),
            action_stamps: Vec::new(),
            action_counts: [0; 3],
            shield_interventions: 0,
            av_speed: (0.0, 0),
            all_speed: (0.0, 0),
            returns: [0.0; 3],
            closed_at: None,
        }
    }

    fn time_of(&mut self, stamp_ns: u64) -> f64 {
        let start = *self.start_ns.get_or_insert(stamp_ns);
        stamp_ns.saturating_sub(start) as f64 * 1e-9
    }

    /// Feeds one message.
    pub fn observe(&mut self, m: &PipelineMessage) {
        if self.closed_at.is_some_and(|c| m.stamp_ns() <= c) {
            return;
        }
        match m {
            PipelineMessage::GroundTruth(g) => self.ground_truth(g),
            PipelineMessage::VehicleStates(s) => self.states(s),
            PipelineMessage::Action(a) => {
                self.action_stamps.push(nanos_from_time(&a.header.stamp));
                if let Some(c) = self.action_counts.get_mut(usize::from(a.action)) {
                    *c += 1;
                }
                self.shield_interventions +=
                    u32::from(crate::policy::PolicyInput::allowed_from_probabilities(&a.probabilities).is_some());
            }
            PipelineMessage::Latents(l) => {
                self.latent_stamps.insert(nanos_from_time(&l.header.stamp));
            }
            PipelineMessage::Step(s) => self.step(s),
            _ => {}
        }
    }

    fn ground_truth(&mut self, g: &GroundTruthArray) {
        let _ = self.time_of(nanos_from_time(&g.header.stamp));
        for v in &g.vehicles {
            let turn = match v.intention {
                0 => Turn::Left,
                1 => Turn::Straight,
                _ => Turn::Right,
            };
            let route = route_id(Arm::from_index(usize::from(v.origin_arm)), turn);
            self.routes.insert(v.id, route);
            // Crossing zones only: after a merge zone the two follow each other down the same
            // lane, and "leaving the zone" has no meaning there.
            if let Relation::Conflict(zone) = self.table.relation(self.av_route, route)
                && !zone.merge
            {
                self.zones.entry(v.id).or_insert_with(|| (zone, ZoneTimes::default(), ZoneTimes::default()));
            }
        }
    }

    fn project(&self, route: RouteId, p: Vec2, hint: Option<f64>) -> f64 {
        self.layout.route(route).project_near(p, hint).s
    }

    fn states(&mut self, s: &VehicleStateArray) {
        let t = self.time_of(nanos_from_time(&s.header.stamp));
        for v in &s.vehicles {
            if !(v.x.is_finite() && v.y.is_finite() && v.speed.is_finite()) {
                continue;
            }
            self.all_speed.0 += v.speed;
            self.all_speed.1 += 1;
            let p = Vec2::new(v.x, v.y);
            if v.role == VehicleState::ROLE_AV {
                self.av_speed.0 += v.speed;
                self.av_speed.1 += 1;
                let s_av = self.project(self.av_route, p, self.av_s);
                self.av_s = Some(s_av);
                for (zone, av_times, _) in self.zones.values_mut() {
                    mark(av_times, s_av, zone.a_in, zone.a_out, t);
                }
            } else if let Some(&route) = self.routes.get(&v.id) {
                let hint = self.tracked.get(&v.id).copied();
                let s_hv = self.project(route, p, hint);
                self.tracked.insert(v.id, s_hv);
                if let Some((zone, _, hv_times)) = self.zones.get_mut(&v.id) {
                    mark(hv_times, s_hv, zone.b_in, zone.b_out, t);
                }
            }
        }
    }

    fn step(&mut self, s: &StepOutcome) {
        let t = self.time_of(nanos_from_time(&s.header.stamp));
        self.returns[0] += s.r_global;
        self.returns[1] += s.r_ego;
        self.returns[2] += s.r_coord;
        if !s.done {
            return;
        }
        let outcome = if s.collided {
            "collided"
        } else if s.arrived {
            "arrived"
        } else {
            "timed_out"
        };
        let mut interactions: Vec<Interaction> = self
            .zones
            .iter()
            .filter_map(|(id, (_, a, h))| {
                let p = pet(a, h)?;
                let (ae, he) = (a.enter?, h.enter?);
                Some(Interaction { hv: *id, pet: p, av_first: ae <= he, time: ae.max(he) })
            })
            .collect();
        interactions.sort_by_key(|i| i.hv);
        let decisions = self.action_stamps.len() as u32;
        let without = if self.expects_latents {
            self.action_stamps.iter().filter(|st| !self.latent_stamps.contains(st)).count() as u32
        } else {
            0
        };
        let mean = |(sum, n): (f64, u64)| if n == 0 { 0.0 } else { sum / n as f64 };
        let episode = self.episodes.len() as u32;
        self.closed_at = Some(nanos_from_time(&s.header.stamp));
        self.episodes.push(EpisodeMetrics {
            episode,
            seed: self.base_seed.wrapping_add(u64::from(episode)),
            outcome,
            steps: s.step,
            return_global: self.returns[0],
            return_ego: self.returns[1],
            return_coord: self.returns[2],
            travel_time: s.arrived.then_some(t),
            av_mean_speed: mean(self.av_speed),
            all_mean_speed: mean(self.all_speed),
            pets: interactions.iter().map(|i| i.pet).collect(),
            interactions,
            decisions,
            decisions_without_latents: without,
            action_counts: self.action_counts,
            shield_interventions: self.shield_interventions,
        });
        self.clear_episode();
    }

    fn clear_episode(&mut self) {
        self.start_ns = None;
        self.routes.clear();
        self.tracked.clear();
        self.av_s = None;
        self.zones.clear();
        self.latent_stamps.clear();
        self.action_stamps.clear();
        self.action_counts = [0; 3];
        self.shield_interventions = 0;
        self.av_speed = (0.0, 0);
        self.all_speed = (0.0, 0);
        self.returns = [0.0; 3];
    }

    /// The episodes finished so far.
    pub fn episodes(&self) -> &[EpisodeMetrics] {
        &self.episodes
    }

    pub fn into_episodes(self) -> Vec<EpisodeMetrics> {
        self.episodes
    }
}

fn mark(times: &mut ZoneTimes, s: f64, s_in: f64, s_out: f64, t: f64) {
    if times.enter.is_none() && s >= s_in {
        times.enter = Some(t);
    }
    if times.exit.is_none() && s >= s_out {
        times.exit = Some(t);
    }
}

/// PET of two passages of one zone (0 when the second entered before the first left); `None`
/// unless both entered and the first was seen leaving.
fn pet(a: &ZoneTimes, b: &ZoneTimes) -> Option<f64> {
    let (ae, be) = (a.enter?, b.enter?);
    let (first_exit, second_enter) = if ae <= be { (a.exit, be) } else { (b.exit, ae) };
    // Unmeasured when the first was never seen leaving (the episode ended first).
    first_exit.map(|x| (second_enter - x).max(0.0))
}

/// PET figures over many episodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PetSummary {
    /// HV passages measured.
    pub count: usize,
    pub min: Option<f64>,
    /// 5th percentile [s].
    pub p5: Option<f64>,
    pub median: Option<f64>,
    /// Share of passages with PET below 1 s and below 2 s.
    pub below_1s: Option<f64>,
    pub below_2s: Option<f64>,
    /// Counts per 0.5 s bin from 0 to 10 s (the last bin holds everything above).
    pub histogram: Vec<usize>,
}

/// Summary of an evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalSummary {
    pub policy: String,
    pub episodes: usize,
    pub first_seed: u64,
    pub return_global: MeanCi,
    pub return_ego: MeanCi,
    pub return_coord: MeanCi,
    pub success: Rate,
    pub collision: Rate,
    pub timeout: Rate,
    /// Of the episodes that arrived [s].
    pub travel_time: MeanCi,
    pub av_mean_speed: MeanCi,
    pub all_mean_speed: MeanCi,
    pub pet: PetSummary,
    pub decisions: u64,
    pub decisions_without_latents: u64,
    /// Share of all decisions by action: SLOW_DOWN, CRUISE, SPEED_UP [-] (a policy that
    /// always takes one action shows as such).
    pub action_share: [f64; 3],
    /// Decisions at which the shield closed an action [-].
    pub shield_interventions: u64,
}

pub fn summarize(policy: &str, episodes: &[EpisodeMetrics]) -> EvalSummary {
    let n = episodes.len();
    let col = |f: fn(&EpisodeMetrics) -> f64| episodes.iter().map(f).collect::<Vec<f64>>();
    let count = |o: &str| episodes.iter().filter(|e| e.outcome == o).count();
    let travel: Vec<f64> = episodes.iter().filter_map(|e| e.travel_time).collect();
    let mut pets: Vec<f64> = episodes.iter().flat_map(|e| e.pets.iter().copied()).collect();
    pets.sort_by(f64::total_cmp);
    let share =
        |limit: f64| (!pets.is_empty()).then(|| pets.iter().filter(|p| **p < limit).count() as f64 / pets.len() as f64);
    let mut histogram = vec![0usize; 20];
    for p in &pets {
        histogram[((p / 0.5) as usize).min(19)] += 1;
    }
    EvalSummary {
        policy: policy.to_owned(),
        episodes: n,
        first_seed: episodes.first().map_or(0, |e| e.seed),
        return_global: MeanCi::of(&col(|e| e.return_global)),
        return_ego: MeanCi::of(&col(|e| e.return_ego)),
        return_coord: MeanCi::of(&col(|e| e.return_coord)),
        success: Rate::of(count("arrived"), n),
        collision: Rate::of(count("collided"), n),
        timeout: Rate::of(count("timed_out"), n),
        travel_time: MeanCi::of(&travel),
        av_mean_speed: MeanCi::of(&col(|e| e.av_mean_speed)),
        all_mean_speed: MeanCi::of(&col(|e| e.all_mean_speed)),
        pet: PetSummary {
            count: pets.len(),
            min: pets.first().copied(),
            p5: quantile_sorted(&pets, 0.05),
            median: quantile_sorted(&pets, 0.5),
            below_1s: share(1.0),
            below_2s: share(2.0),
            histogram,
        },
        decisions: episodes.iter().map(|e| u64::from(e.decisions)).sum(),
        action_share: {
            let mut c = [0u64; 3];
            for e in episodes {
                for (k, n) in e.action_counts.iter().enumerate() {
                    c[k] += u64::from(*n);
                }
            }
            let total = c.iter().sum::<u64>().max(1) as f64;
            c.map(|n| n as f64 / total)
        },
        decisions_without_latents: episodes.iter().map(|e| u64::from(e.decisions_without_latents)).sum(),
        shield_interventions: episodes.iter().map(|e| u64::from(e.shield_interventions)).sum(),
    }
}

/// One line per episode.
pub fn format_episode(e: &EpisodeMetrics) -> String {
    let travel = e.travel_time.map_or("     -".to_owned(), |t| format!("{t:5.1}s"));
    let pet = e.pets.iter().copied().fold(None, |m: Option<f64>, p| Some(m.map_or(p, |m| m.min(p))));
    let pet = pet.map_or("   -".to_owned(), |p| format!("{p:4.1}s"));
    format!(
        "episode {:>4}  seed {:>14}  {:<9}  steps {:>3}  R {:>7.2}  (R_E {:>7.2}, R_C {:>6.2})  travel {}  AV {:4.1} m/s  all {:4.1} m/s  min PET {}",
        e.episode,
        e.seed,
        e.outcome,
        e.steps,
        e.return_global,
        e.return_ego,
        e.return_coord,
        travel,
        e.av_mean_speed,
        e.all_mean_speed,
        pet
    )
}

fn ci(m: &MeanCi, unit: &str) -> String {
    if m.n == 0 {
        "-".to_owned()
    } else if m.ci95.is_nan() {
        format!("{:.2}{unit}", m.mean)
    } else {
        format!("{:.2} ± {:.2}{unit}", m.mean, m.ci95)
    }
}

fn rate(r: &Rate) -> String {
    format!("{:.1} % [{:.1}, {:.1}]", 100.0 * r.rate, 100.0 * r.low, 100.0 * r.high)
}

/// The summary as a table (95 % intervals: t for means, Wilson for rates).
pub fn format_summary(s: &EvalSummary) -> String {
    let opt = |x: Option<f64>, unit: &str| x.map_or("-".to_owned(), |v| format!("{v:.2}{unit}"));
    let mut out = String::new();
    out.push_str(&format!(
        "policy {} — {} episodes from seed {} (95 % intervals)\n",
        s.policy, s.episodes, s.first_seed
    ));
    for (k, v) in [
        ("return R_global", ci(&s.return_global, "")),
        ("return R_E", ci(&s.return_ego, "")),
        ("return R_C", ci(&s.return_coord, "")),
        ("success", rate(&s.success)),
        ("collision", rate(&s.collision)),
        ("time-out", rate(&s.timeout)),
        ("travel time (arrivals)", ci(&s.travel_time, " s")),
        ("AV mean speed", ci(&s.av_mean_speed, " m/s")),
        ("all vehicles' mean speed", ci(&s.all_mean_speed, " m/s")),
        (
            "PET (AV vs HVs sharing a zone)",
            format!(
                "n {}, min {}, p5 {}, median {}, < 1 s {}",
                s.pet.count,
                opt(s.pet.min, " s"),
                opt(s.pet.p5, " s"),
                opt(s.pet.median, " s"),
                s.pet.below_1s.map_or("-".to_owned(), |x| format!("{:.1} %", 100.0 * x))
            ),
        ),
        ("decisions with fallback latents", format!("{} of {}", s.decisions_without_latents, s.decisions)),
        ("decisions the shield narrowed", format!("{} of {}", s.shield_interventions, s.decisions)),
        (
            "actions slow-down / cruise / speed-up",
            format!(
                "{:.1} % / {:.1} % / {:.1} %",
                100.0 * s.action_share[0],
                100.0 * s.action_share[1],
                100.0 * s.action_share[2]
            ),
        ),
    ] {
        out.push_str(&format!("  {k:<32} {v}\n"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pet_is_the_gap_between_leaving_and_entering() {
        let a = ZoneTimes { enter: Some(1.0), exit: Some(2.0) };
        let b = ZoneTimes { enter: Some(3.5), exit: Some(4.0) };
        assert_eq!(pet(&a, &b), Some(1.5));
        assert_eq!(pet(&b, &a), Some(1.5), "order of the arguments does not matter");
        let overlap = ZoneTimes { enter: Some(1.5), exit: Some(2.5) };
        assert_eq!(pet(&a, &overlap), Some(0.0));
        assert_eq!(pet(&a, &ZoneTimes::default()), None, "an HV that never entered has no PET");
    }

    #[test]
    fn interactions_say_who_went_first_and_match_the_pets() {
        let config = SimConfig { seed: EVAL_SEED_START, ..SimConfig::default() };
        let mut evaluator = Evaluator::new(&config, false);
        crate::lockstep::run_lockstep(config, 30, 0.5, |m| evaluator.observe(&m)).unwrap();
        let episodes = evaluator.into_episodes();
        let all: Vec<&Interaction> = episodes.iter().flat_map(|e| &e.interactions).collect();
        for e in &episodes {
            assert_eq!(e.pets, e.interactions.iter().map(|i| i.pet).collect::<Vec<_>>());
            let end = e.steps as f64 / 5.0 + 1.0;
            assert!(e.interactions.iter().all(|i| i.time > 0.0 && i.time <= end && i.pet >= 0.0), "{e:?}");
            assert!(e.interactions.windows(2).all(|w| w[0].hv < w[1].hv), "one per HV, in id order");
        }
        // The rule-based AV both goes ahead of HVs and gives way to them over 30 episodes.
        assert!(all.iter().any(|i| i.av_first) && all.iter().any(|i| !i.av_first), "{all:?}");
    }

    #[test]
    fn training_seeds_stay_below_the_evaluation_range() {
        for (r, w, u, e) in [(0, 0, 0, 0), (u64::MAX, u32::MAX, u64::MAX, u64::MAX), (12345, 7, 3, 1_000_000)] {
            assert!(training_seed(r, w, u, e) < EVAL_SEED_START);
        }
        assert_ne!(training_seed(1, 0, 0, 5), training_seed(1, 1, 0, 5));
        assert_ne!(training_seed(1, 0, 0, 5), training_seed(2, 0, 0, 5));
        // Run seeds that agree in their low 12 bits (the old layout's only bits) differ.
        assert_ne!(training_seed(1, 0, 0, 5), training_seed(1 + (1 << 12), 0, 0, 5));
    }

    /// A run of 2·10^6 decisions at 2 workers draws ~4·10^4 episodes; far past that, every
    /// (update, worker, episode) of 4 096 updates × 2 workers × 64 episodes (524 288 seeds,
    /// updates past the old layout's 1 024) gets its own seed.
    #[test]
    fn seeds_of_a_long_run_are_unique() {
        let mut seen = std::collections::HashSet::new();
        for u in 0..4096u64 {
            for w in 0..2u32 {
                for e in 0..64u64 {
                    assert!(seen.insert(training_seed(11, w, u, e)), "update {u} worker {w} episode {e} repeats");
                }
            }
        }
    }
}
