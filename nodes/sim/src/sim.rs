//! The simulator: episodes of the AV (optional) among HVs, stepped at the physics rate, with
//! the policy's step (rewards, observation, termination) every `sim_rate_hz / policy_rate_hz`
//! sub-steps. Deterministic: the same seed and AV commands give bit-identical episodes.

use crate::behavior::{self, CommitRule, Context, Decision};
use crate::config::SimConfig;
use crate::conflicts::{ConflictTable, ZoneGeometry};
use crate::control::{AvController, HighLevelAction, RouteTracker};
use crate::geometry::Vec2;
use crate::kinematics::{Control, KinematicState};
use crate::layout::{Arm, Layout, Route, RouteId, Turn, route_id};
use crate::observation::{self, FEATURES, Observation, Observed};
use crate::reward::{HvSample, RewardTerms};
use crate::style::Style;
use crate::traffic::{SpawnRequest, TrafficSampler};
use crate::vehicle::{Role, TrajectoryBuffer, Vehicle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use socialdrive_params::{ParamsErrors, Validate, Validator};
use std::sync::Arc;

/// The AV's id in every episode.
pub const AV_ID: u32 = 0;

/// What the AV does in one sub-step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AvCommand {
    pub control: Control,
    /// Whether the AV has claimed its way through the intersection, for drivers that decide it
    /// (the rule-based one); `None` lets the simulator judge it from the motion: committed once
    /// the AV could no longer stop before its stop line even braking as hard as it can.
    pub committed: Option<bool>,
}

/// Something that drives the AV, called once per sub-step before the HVs decide.
pub trait AvDriver {
    fn drive(&mut self, sim: &Simulator, dt: f64) -> AvCommand;
}

/// Drives the AV by high-level actions (the policy's), through the target-speed ladder and
/// the route tracker.
#[derive(Debug, Clone)]
pub struct ActionDriver {
    pub controller: AvController,
}

impl ActionDriver {
    pub fn new(sim: &Simulator) -> Self {
        let speed = sim.av().map_or(0.0, |av| av.state.speed);
        Self { controller: AvController::new(sim.config().av.target_speeds.clone(), sim.config().tracker, speed) }
    }

    pub fn set_action(&mut self, action: HighLevelAction) {
        self.controller.apply(action);
    }
}

impl AvDriver for ActionDriver {
    fn drive(&mut self, sim: &Simulator, dt: f64) -> AvCommand {
        let Some(av) = sim.av() else { return AvCommand { control: Control::default(), committed: None } };
        let control = self.controller.control(sim.route_of(av), &av.tracking_state(), dt);
        AvCommand { control, committed: None }
    }
}

/// For episodes without an AV.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoAv;

impl AvDriver for NoAv {
    fn drive(&mut self, _: &Simulator, _: f64) -> AvCommand {
        AvCommand { control: Control::default(), committed: None }
    }
}

/// The result of one policy step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutcome {
    pub episode: u32,
    /// Policy steps taken in this episode, this one included.
    pub step: u32,
    /// Simulated time at the end of the step [s].
    pub time: f64,
    pub reward: RewardTerms,
    pub collided: bool,
    pub arrived: bool,
    pub timed_out: bool,
    pub done: bool,
    pub observation: Observation,
}

/// Counters of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpisodeStats {
    /// Pairs of HVs that collided (must stay 0).
    pub hv_collisions: u32,
    /// HVs that collided with the AV.
    pub av_collisions: u32,
    /// Of those, HVs replayed from a log, which could not react to the AV (log replay only).
    pub av_collisions_with_log_hvs: u32,
    pub hvs_spawned: u32,
    pub hvs_exited: u32,
    /// Longest uninterrupted standstill of any HV [s].
    pub max_hv_standstill: f64,
}

/// Ground truth of one HV (for evaluating the DPL; the planner never sees it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HvGroundTruth {
    pub id: u32,
    pub style: Style,
    pub intention: Turn,
    pub origin: Arm,
}

#[derive(Debug, Clone, Default)]
struct StepEvents {
    av_collided: bool,
    av_arrived: bool,
}

/// The intersection simulator.
#[derive(Debug, Clone)]
pub struct Simulator {
    config: SimConfig,
    layout: Arc<Layout>,
    table: Arc<ConflictTable>,
    sampler: TrafficSampler,
    rng: ChaCha8Rng,
    vehicles: Vec<Vehicle>,
    next_id: u32,
    time: f64,
    substeps: u64,
    steps: u32,
    episode: u32,
    stats: EpisodeStats,
    events: StepEvents,
    done: bool,
    sample_every: u64,
    accelerations: Vec<f64>,
    /// Scratch: each vehicle's box in the current sub-step.
    bodies: Vec<crate::geometry::OrientedBox>,
    commits: u64,
    /// The HVs' decisions of the last sub-step, `(id, decision)` in decision order.
    decisions: Vec<(u32, Decision)>,
    /// Log replay: the HVs follow a log instead of their models (see [`Simulator::start_log_replay`]).
    log_replay: bool,
}

/// An HV as a log recorded it at one instant (a `VehicleState` of role HV, with what the
/// ground truth says of it when the log has that).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggedVehicle {
    pub id: u32,
    /// Position [m], intersection frame.
    pub position: Vec2,
    /// Velocity [m/s].
    pub velocity: Vec2,
    /// Heading [rad].
    pub heading: f64,
    /// Speed [m/s].
    pub speed: f64,
    /// Body length [m].
    pub length: f64,
    /// Body width [m].
    pub width: f64,
    /// Its route, when known (ground truth: origin and intention).
    pub route: Option<RouteId>,
    /// Its style, when known.
    pub style: Option<Style>,
}

impl Simulator {
    /// Builds the simulator (validating `config`) and starts episode 0 from `config.seed`.
    pub fn new(config: SimConfig) -> Result<Self, ParamsErrors> {
        let mut v = Validator::new();
        config.validate(&mut v);
        v.finish("sim config")?;
        let layout = Layout::new(config.layout.clone());
        let geo = ZoneGeometry::for_body(config.vehicle.length, config.vehicle.width);
        let table = ConflictTable::new(&layout, geo);
        let sample_every = ((config.trajectory.sample_period * config.sim_rate_hz).round() as u64).max(1);
        let mut sim = Simulator {
            sampler: TrafficSampler::new(config.traffic),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            layout: Arc::new(layout),
            table: Arc::new(table),
            vehicles: Vec::new(),
            next_id: 1,
            time: 0.0,
            substeps: 0,
            steps: 0,
            episode: 0,
            stats: EpisodeStats::default(),
            events: StepEvents::default(),
            done: false,
            sample_every,
            accelerations: Vec::new(),
            bodies: Vec::new(),
            commits: 0,
            decisions: Vec::new(),
            log_replay: false,
            config,
        };
        let seed = sim.config.seed;
        sim.start_episode(seed);
        sim.episode = 0;
        Ok(sim)
    }

    /// Starts the next episode from `seed` and returns the AV's first observation.
    pub fn reset(&mut self, seed: u64) -> Observation {
        self.episode += 1;
        self.start_episode(seed);
        self.observation()
    }

    fn start_episode(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.vehicles.clear();
        self.next_id = AV_ID + 1;
        self.time = 0.0;
        self.substeps = 0;
        self.steps = 0;
        self.stats = EpisodeStats::default();
        self.events = StepEvents::default();
        self.done = false;
        self.commits = 0;
        self.log_replay = false;
        let max_speed = self.config.styles.aggressive.desired_speed;
        for req in self.sampler.initial(&mut self.rng, max_speed) {
            self.try_spawn(req);
        }
        let warmup = (self.config.traffic.warmup_time * self.config.sim_rate_hz).round() as usize;
        for _ in 0..warmup {
            self.substep(None);
        }
        self.time = 0.0;
        self.substeps = 0;
        if self.config.av.enabled {
            self.place_av();
        }
    }

    fn place_av(&mut self) {
        let av = &self.config.av;
        let route = route_id(av.arm, av.turn);
        let noise: f64 = StandardNormal.sample(&mut self.rng);
        let distance =
            (av.start_distance + av.start_distance_std * noise).clamp(1.0, self.config.layout.approach_length);
        let r = self.layout.route(route);
        let s = r.connector_start - distance;
        let position = r.pose(s).position;
        let clearance = self.config.traffic.av_clearance;
        self.vehicles.retain(|v| (v.state.position - position).norm() >= clearance);
        let mut vehicle = self.new_vehicle(AV_ID, Role::Av, Style::Moderate, route, s, av.start_speed);
        vehicle.idm = av.rule_based_idm;
        self.vehicles.insert(0, vehicle);
    }

    fn new_vehicle(&self, id: u32, role: Role, style: Style, route: usize, s: f64, speed: f64) -> Vehicle {
        let pose = self.layout.route(route).pose(s);
        let mut history = TrajectoryBuffer::new(self.config.trajectory.length);
        history.push(pose.position);
        Vehicle {
            id,
            role,
            style,
            route,
            state: KinematicState { position: pose.position, heading: pose.heading, speed },
            control: Control::default(),
            s,
            lateral: 0.0,
            length: self.config.vehicle.length,
            width: self.config.vehicle.width,
            idm: *self.config.styles.get(style),
            committed: false,
            commit_seq: u64::MAX,
            crashed: false,
            stopped_for: 0.0,
            tracker: RouteTracker::new(self.config.tracker),
            history,
            logged_velocity: None,
            route_known: true,
        }
    }

    /// Places an HV unless another vehicle on its approach is within `min_spawn_gap`.
    fn try_spawn(&mut self, req: SpawnRequest) -> bool {
        let route = route_id(req.arm, req.turn);
        let s = self.layout.route(route).connector_start - req.distance;
        let gap = self.config.traffic.min_spawn_gap;
        let blocked = self.vehicles.iter().any(|v| self.layout.route(v.route).from == req.arm && (v.s - s).abs() < gap);
        if blocked {
            return false;
        }
        let id = self.next_id;
        self.next_id += 1;
        let speed = req.speed.min(self.config.styles.get(req.style).desired_speed);
        let v = self.new_vehicle(id, Role::Hv, req.style, route, s, speed);
        self.vehicles.push(v);
        self.stats.hvs_spawned += 1;
        true
    }

    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    pub fn conflicts(&self) -> &ConflictTable {
        &self.table
    }

    pub fn context(&self) -> Context<'_> {
        Context { layout: &self.layout, table: &self.table, config: &self.config.behavior }
    }

    pub fn vehicles(&self) -> &[Vehicle] {
        &self.vehicles
    }

    /// The AV, if the episode has one (always the first vehicle).
    pub fn av(&self) -> Option<&Vehicle> {
        self.vehicles.first().filter(|v| v.role == Role::Av)
    }

    pub fn route_of(&self, v: &Vehicle) -> &Route {
        self.layout.route(v.route)
    }

    /// Simulated time since the AV entered (or since warm-up ended) [s].
    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn episode(&self) -> u32 {
        self.episode
    }

    pub fn stats(&self) -> EpisodeStats {
        self.stats
    }

    pub fn is_done(&self) -> bool {
        self.done
    }

    /// What each HV decided in the last sub-step, `(id, decision)` in the order they decided
    /// (crashed HVs do not decide).
    pub fn decisions(&self) -> &[(u32, Decision)] {
        &self.decisions
    }

    /// Runs one policy step: `substeps_per_step` sub-steps driven by `driver`.
    pub fn step(&mut self, driver: &mut dyn AvDriver) -> StepOutcome {
        loop {
            if let Some(out) = self.advance(driver) {
                return out;
            }
        }
    }

    /// One sub-step driven by `driver`; closes the policy step (and returns its outcome) when
    /// this sub-step completes it.
    pub fn advance(&mut self, driver: &mut dyn AvDriver) -> Option<StepOutcome> {
        let dt = self.config.dt();
        let cmd = self.av().is_some().then(|| driver.drive(self, dt));
        self.substep(cmd);
        self.substeps.is_multiple_of(self.config.substeps_per_step() as u64).then(|| self.end_step())
    }

    /// Advances the physics by one sub-step; `av` is the AV's command (ignored without an AV).
    /// Non-finite commands are replaced by full braking with straight wheels.
    pub fn substep(&mut self, av: Option<AvCommand>) {
        self.substep_with(av, None);
    }

    /// Log replay of the HVs (non-reactive, as nuPlan and Waymax replay logs): the HVs present
    /// become exactly `hvs` (the log's first instant), and from now on until the episode ends
    /// they follow the log ([`Simulator::substep_logged`]); no HV arrives or leaves but as the
    /// log says. The AV stays as it is.
    pub fn start_log_replay(&mut self, hvs: &[LoggedVehicle]) {
        self.log_replay = true;
        self.place_logged(hvs);
    }

    /// Ends log replay: from now on the HVs are driven by their models again (reactive replay
    /// from a recorded state). An HV whose route the log did not give gets the route that best
    /// fits its position and heading; each is put on its route (arc length, lateral offset) and
    /// its recorded velocity is dropped. Arrivals resume from the simulator's own stream.
    pub fn release_log_hvs(&mut self) {
        self.log_replay = false;
        for i in 0..self.vehicles.len() {
            if self.vehicles[i].role != Role::Hv || self.vehicles[i].logged_velocity.is_none() {
                continue;
            }
            let v = &self.vehicles[i];
            let (position, heading) = (v.state.position, v.state.heading);
            let fits = |r: usize| {
                let route = self.layout.route(r);
                let p = route.project_anywhere(position);
                let off = crate::geometry::wrap_angle(route.pose(p.s).heading - heading).abs();
                (p.lateral.abs() + 5.0 * off, p)
            };
            let route = if self.vehicles[i].route_known {
                self.vehicles[i].route
            } else {
                (0..crate::layout::ROUTE_COUNT).min_by(|a, b| fits(*a).0.total_cmp(&fits(*b).0)).unwrap_or(0)
            };
            let (_, p) = fits(route);
            let v = &mut self.vehicles[i];
            v.route = route;
            v.s = p.s;
            v.lateral = p.lateral;
            v.logged_velocity = None;
        }
    }

    /// Whether the HVs follow a log.
    pub fn is_log_replay(&self) -> bool {
        self.log_replay
    }

    /// Puts the AV at a recorded state (position [m], heading [rad], speed [m/s]), on its route.
    pub fn set_av_state(&mut self, position: Vec2, heading: f64, speed: f64) {
        if self.vehicles.first().is_none_or(|v| v.role != Role::Av) {
            return;
        }
        let route = self.layout.route(self.vehicles[0].route);
        let p = route.project_anywhere(position);
        let av = &mut self.vehicles[0];
        av.state = KinematicState { position, heading, speed };
        av.s = p.s;
        av.lateral = p.lateral;
        av.history = TrajectoryBuffer::new(self.config.trajectory.length);
        av.history.push(position);
    }

    /// One sub-step of log replay: the AV moves by `av` as in [`Simulator::substep`]; the HVs
    /// do not decide or move by any model but are put where the log has them at the end of the
    /// sub-step (`next`); collisions are then checked (an AV collision counts in
    /// `av_collisions_with_log_hvs` too).
    pub fn substep_logged(&mut self, av: Option<AvCommand>, next: &[LoggedVehicle]) {
        self.substep_with(av, Some(next));
    }

    /// The HVs become `hvs`, in that order, after the AV; an HV already present keeps its
    /// history and flags, a new one starts its history here.
    fn place_logged(&mut self, hvs: &[LoggedVehicle]) {
        let mut old: Vec<Vehicle> = self.vehicles.drain(..).collect();
        let av = old.first().is_some_and(|v| v.role == Role::Av).then(|| old.remove(0));
        self.vehicles.extend(av);
        for l in hvs {
            let mut v = match old.iter().position(|v| v.id == l.id && v.role == Role::Hv) {
                Some(k) => old.swap_remove(k),
                None => {
                    let route = l.route.unwrap_or(0);
                    let mut v =
                        self.new_vehicle(l.id, Role::Hv, l.style.unwrap_or(Style::Moderate), route, 0.0, l.speed);
                    v.history = TrajectoryBuffer::new(self.config.trajectory.length);
                    // As a spawned HV: its first position is in its window unless the sample
                    // taken at the end of this sub-step is about to put it there.
                    if !(self.substeps + 1).is_multiple_of(self.sample_every) {
                        v.history.push(l.position);
                    }
                    v.route_known = false;
                    self.stats.hvs_spawned += 1;
                    v
                }
            };
            if let Some(r) = l.route {
                v.route = r;
                v.route_known = true;
            }
            v.state = KinematicState { position: l.position, heading: l.heading, speed: l.speed };
            v.logged_velocity = Some(l.velocity);
            v.length = l.length;
            v.width = l.width;
            self.next_id = self.next_id.max(l.id + 1);
            self.vehicles.push(v);
        }
        self.stats.hvs_exited += old.iter().filter(|v| v.role == Role::Hv).count() as u32;
    }

    fn substep_with(&mut self, av: Option<AvCommand>, logged: Option<&[LoggedVehicle]>) {
        let dt = self.config.dt();
        let n = self.vehicles.len();
        self.accelerations.clear();
        self.accelerations.resize(n, 0.0);
        let behavior = self.config.behavior;
        let has_av = self.av().is_some();
        if has_av {
            let cmd = av.unwrap_or(AvCommand { control: Control::default(), committed: None });
            let mut control = cmd.control;
            if !(control.acceleration.is_finite() && control.steering.is_finite()) {
                control = Control { acceleration: -behavior.max_braking, steering: 0.0 };
            }
            let max_steer = self.config.tracker.max_steering;
            control.acceleration = control.acceleration.clamp(-behavior.max_braking, self.config.av.max_acceleration);
            control.steering = control.steering.clamp(-max_steer, max_steer);
            let av = &self.vehicles[0];
            // Without a driver's word, the AV is committed once it can no longer stop before
            // its stop line; a commitment lasts.
            let committed = av.committed
                || cmd.committed.unwrap_or_else(|| {
                    CommitRule::av(&behavior).committed(self.table.stop_line(av.route), av.s, av.state.speed)
                });
            self.set_committed(0, committed);
            self.vehicles[0].control = control;
        }
        // HVs decide one after another, so that a commitment is seen by those deciding after.
        let first_hv = usize::from(has_av);
        self.decisions.clear();
        // Replayed HVs neither decide nor move by a model.
        let modelled = if logged.is_some() { first_hv } else { n };
        for i in first_hv..modelled {
            if self.vehicles[i].crashed {
                continue;
            }
            let d = behavior::decide(&self.context(), &self.vehicles, i);
            self.set_committed(i, d.committed);
            self.accelerations[i] = d.acceleration;
            self.decisions.push((self.vehicles[i].id, d));
        }
        for i in first_hv..modelled {
            let route = self.layout.route(self.vehicles[i].route);
            let v = &mut self.vehicles[i];
            let steering = v.tracker.steering(route, &v.tracking_state(), dt);
            v.control = Control { acceleration: self.accelerations[i], steering };
        }
        for v in &mut self.vehicles[..if logged.is_some() { first_hv } else { n }] {
            if v.crashed {
                v.state.speed = 0.0;
                continue;
            }
            v.state.step(v.control, v.length, dt);
            let p = self.layout.route(v.route).project(v.state.position, v.s);
            v.s = p.s;
            v.lateral = p.lateral;
        }
        if let Some(next) = logged {
            self.place_logged(next);
        }
        self.detect_collisions();
        self.substeps += 1;
        self.time += dt;
        self.bookkeeping(dt);
    }

    fn set_committed(&mut self, i: usize, committed: bool) {
        let v = &mut self.vehicles[i];
        if committed && !v.committed {
            v.commit_seq = self.commits;
            self.commits += 1;
        }
        v.committed = committed;
    }

    fn detect_collisions(&mut self) {
        let n = self.vehicles.len();
        self.bodies.clear();
        self.bodies.extend(self.vehicles.iter().map(Vehicle::body));
        for i in 0..n {
            for j in (i + 1)..n {
                if self.vehicles[i].crashed && self.vehicles[j].crashed {
                    continue;
                }
                if self.bodies[i].overlaps(&self.bodies[j]) {
                    let av_involved = self.vehicles[i].role == Role::Av || self.vehicles[j].role == Role::Av;
                    if av_involved {
                        self.stats.av_collisions += 1;
                        if self.log_replay {
                            self.stats.av_collisions_with_log_hvs += 1;
                        }
                        self.events.av_collided = true;
                    } else {
                        self.stats.hv_collisions += 1;
                    }
                    self.vehicles[i].crashed = true;
                    self.vehicles[j].crashed = true;
                }
            }
        }
    }

    fn bookkeeping(&mut self, dt: f64) {
        let standstill = self.config.behavior.standstill_speed;
        let sample = self.substeps.is_multiple_of(self.sample_every);
        for v in &mut self.vehicles {
            v.stopped_for = if v.state.speed < standstill && !v.crashed { v.stopped_for + dt } else { 0.0 };
            if v.role == Role::Hv {
                self.stats.max_hv_standstill = self.stats.max_hv_standstill.max(v.stopped_for);
                if sample {
                    v.history.push(v.state.position);
                }
            }
        }
        if let Some(av) = self.av() {
            let route = self.layout.route(av.route);
            if !av.crashed && av.s >= route.exit_start + self.config.av.arrival_distance {
                self.events.av_arrived = true;
            }
        }
        if self.log_replay {
            // Arrivals and departures are the log's.
            return;
        }
        let despawn = self.config.traffic.despawn_distance;
        let before = self.vehicles.len();
        let layout = &self.layout;
        self.vehicles.retain(|v| v.role == Role::Av || v.s < layout.route(v.route).exit_start + despawn);
        self.stats.hvs_exited += (before - self.vehicles.len()) as u32;
        let max_speed = self.config.styles.aggressive.desired_speed;
        if let Some(req) = self.sampler.arrival(&mut self.rng, dt, max_speed) {
            self.try_spawn(req);
        }
    }

    /// Closes a policy step: rewards, observation, termination; removes crashed HVs.
    pub fn end_step(&mut self) -> StepOutcome {
        self.steps += 1;
        let observation = self.observation();
        let events = std::mem::take(&mut self.events);
        let timed_out = self.time >= self.config.max_episode_time - 1e-9;
        let reward = match self.av() {
            Some(av) => {
                let hvs: Vec<HvSample> = observation
                    .ids
                    .iter()
                    .skip(1)
                    .flatten()
                    .filter_map(|id| self.vehicles.iter().find(|v| v.id == *id))
                    .map(|v| HvSample {
                        distance: (v.state.position - av.state.position).norm(),
                        speed: v.state.speed,
                        crashed: v.crashed,
                    })
                    .collect();
                self.config.reward.terms(av.state.speed, events.av_collided, events.av_arrived, &hvs)
            }
            None => RewardTerms::default(),
        };
        let done = events.av_collided || events.av_arrived || timed_out;
        self.done |= done;
        self.vehicles.retain(|v| v.role == Role::Av || !v.crashed);
        StepOutcome {
            episode: self.episode,
            step: self.steps,
            time: self.time,
            reward,
            collided: events.av_collided,
            arrived: events.av_arrived,
            timed_out,
            done,
            observation,
        }
    }

    /// The AV's observation now (all rows empty without an AV).
    pub fn observation(&self) -> Observation {
        let config = &self.config.observation;
        let Some(av) = self.av() else {
            let count = config.vehicles_count;
            return Observation { rows: vec![[0.0; FEATURES]; count], ids: vec![None; count] };
        };
        let observed = |v: &Vehicle| Observed { id: v.id, position: v.state.position, velocity: v.velocity() };
        observation::observe(config, observed(av), self.vehicles[1..].iter().map(observed))
    }

    /// Style, intention and origin of every HV present.
    pub fn ground_truth(&self) -> Vec<HvGroundTruth> {
        self.vehicles
            .iter()
            .filter(|v| v.role == Role::Hv)
            .map(|v| {
                let r = self.layout.route(v.route);
                HvGroundTruth { id: v.id, style: v.style, intention: r.turn, origin: r.from }
            })
            .collect()
    }
}
