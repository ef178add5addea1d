//! The policy's configuration: which network, which per-HV priors, input scales, sizes.

use serde::{Deserialize, Serialize};
use socialdrive_params::{Validate, Validator};

/// Which network decides.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyKind {
    /// The rule-based AV (no network; `socialdrive_planner::RuleBasedPlanner`).
    Rule,
    /// The paper's ego-attention network over the vehicle rows.
    Attention,
    /// An MLP over the flattened observation, no attention (the plain-PPO baseline's network).
    Mlp,
    /// No weights: SPEED_UP unless the advisor (the rule-based planner, see `advisor`) brakes
    /// harder than `advice_brake`, then SLOW_DOWN — the advisor's veto alone, the baseline a
    /// learned policy with advice has to beat.
    Advisor,
}

/// What each HV row carries besides its kinematics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PriorsKind {
    /// Nothing: the ablation without driving priors.
    None,
    /// The DPL latent μ (the paper's PA-PPO).
    Latent,
    /// The DPL crate's four hand-made window features (its measured baseline).
    Features,
    /// Both.
    #[serde(rename = "latent+features")]
    LatentFeatures,
}

impl PriorsKind {
    pub fn uses_latent(self) -> bool {
        matches!(self, PriorsKind::Latent | PriorsKind::LatentFeatures)
    }

    pub fn uses_features(self) -> bool {
        matches!(self, PriorsKind::Features | PriorsKind::LatentFeatures)
    }

    /// Whether a decision lacks a whole priors message it reads, given which arrived (fresh):
    /// the planner then hands it to the advisor, and the trainer drops it from bags.
    pub fn lacks_message(self, latents: bool, windows: bool) -> bool {
        (self.uses_latent() && !latents) || (self.uses_features() && !windows)
    }

    pub fn name(self) -> &'static str {
        match self {
            PriorsKind::None => "none",
            PriorsKind::Latent => "latent",
            PriorsKind::Features => "features",
            PriorsKind::LatentFeatures => "latent+features",
        }
    }
}

/// In which frame each row gives positions and velocities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RowFrame {
    /// The simulator's observation as it is: the AV row absolute, the HV rows relative to the AV.
    Relative,
    /// Each row relative to the AV (the AV row: zeros) followed by the same row in the
    /// intersection frame. The row encoder sees one vehicle at a time, so only the absolute
    /// part tells it where an HV is with respect to the conflict zones and how fast it goes.
    Both,
}

impl RowFrame {
    /// Kinematic entries per row [-].
    pub fn width(self) -> usize {
        match self {
            RowFrame::Relative => 4,
            RowFrame::Both => 8,
        }
    }
}

/// Columns of the advisor's advice in the AV row: acceleration, yielding, committed [-].
pub const ADVICE_WIDTH: usize = 3;

/// Columns of the interaction features per row: time and distance of the closest approach [-].
pub const INTERACTION_WIDTH: usize = 2;

/// Columns of the conflict features per row: the share of the HV's possible routes that cross
/// the AV's, the AV's and the HV's distances to that crossing, their times to it at their
/// present speeds, and whether the HV looks committed [-].
pub const CONFLICT_WIDTH: usize = 6;

/// The policy network and its inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyConfig {
    /// Network: `rule`, `attention` or `mlp`.
    pub kind: PolicyKind,
    /// Per-HV priors: `none`, `latent`, `features` or `latent+features`.
    pub priors: PriorsKind,
    /// Frame of the kinematic entries: `relative` or `both` (relative, then absolute).
    pub frame: RowFrame,
    /// The AV row carries the target speed its previous actions set (scaled like velocities),
    /// in one more column that HV rows leave at zero. At 5 decisions a second the speed lags
    /// the target by several decisions, so without it the policy cannot tell what it has
    /// already asked for.
    pub set_speed: bool,
    /// The AV row carries the rule-based planner's advice for the same states (its
    /// acceleration scaled by `advice_acceleration_scale`, whether it yields, whether it has
    /// committed) in three more columns. The advisor reads only what the policy reads
    /// (observed states); the policy learns when to follow it.
    pub advisor: bool,
    /// The advisor's acceleration is divided by this [m/s²].
    pub advice_acceleration_scale: f64,
    /// The advisor's action (the `advisor` kind's, and the target of the trainer's advisor
    /// term) is SLOW_DOWN when it brakes harder than this, else SPEED_UP [m/s²].
    pub advice_brake: f64,
    /// Rows of the observation, the AV's included (the simulator's `observation.vehicles_count`) [-].
    pub rows: usize,
    /// Entries of each HV's DPL latent μ (the DPL model's `latent_size`) [-].
    pub latent_size: usize,
    /// Positions are divided by this [m].
    pub position_scale: f64,
    /// Velocities are divided by this [m/s].
    pub velocity_scale: f64,
    /// The hand-made features (mean speed [m/s], mean |acceleration| [m/s²], minimum gap ahead
    /// [m], heading change [rad]) are divided by these.
    pub feature_scales: [f64; 4],
    /// Width of the row encoder's and the decoders' two hidden layers [-].
    pub hidden_size: usize,
    /// Attention heads [-].
    pub attention_heads: usize,
    /// Query/key/value width over all heads [-].
    pub attention_size: usize,
    /// The critic has its own row encoder and attention (`critic.` parameters) instead of
    /// sharing the actor's (attention kind only; the MLP kind's heads share nothing already).
    /// With a shared trunk the value loss, whose targets span a crash's −200, drives the
    /// trunk's gradient, and the actor's signal is lost in it (issue 27's measurements:
    /// the gradient norm above the clip in 94–100 % of updates). Files written before this
    /// key existed have a shared trunk.
    pub separate_critic: bool,
    /// Each HV row carries two more columns after the advice: the time of its closest
    /// approach to the AV if both kept their velocities, over `interaction_horizon` (divided
    /// by it), and that closest distance (divided by `position_scale`); the AV row leaves
    /// them at 0. Computed from the observed states alone. Files written before this key
    /// existed have none.
    pub interaction_features: bool,
    /// Horizon of the closest-approach prediction [s].
    pub interaction_horizon: f64,
    /// Each HV row carries `CONFLICT_WIDTH` more columns after the interaction features: where
    /// the HV's path meets the AV's route, read off the map as the rule-based AV reads it
    /// (every route an HV may still take from its observed pose; the one it reaches soonest),
    /// the distances [÷ `position_scale`] and times at present speed [÷ `conflict_horizon`]
    /// of both to that conflict zone, and the HV's apparent commitment. From the observed
    /// states and the map alone, no advice. Files written before this key existed have none.
    pub conflict_features: bool,
    /// Times to a conflict zone are capped at this [s].
    pub conflict_horizon: f64,
    /// The planner puts the shield (`socialdrive_planner::shield`) in front of the policy: an
    /// action mask from a conflict check on the observed states, closed actions at
    /// probability 0. Set for policies trained behind it; not part of the network. Files
    /// written before this key existed have none.
    pub shield: bool,
    /// The network has a shield head (`shield.*`): for each action, the odds that the shield
    /// leaves it open, learnt from shielded rollouts (`socialdrive train --shield-teacher`).
    /// Where the planner runs without the shield, the actions this head predicts closed
    /// (probability below one half) get probability 0, and the decision counts as one the
    /// shield narrowed; SLOW_DOWN is never closed. Files written before this key existed have
    /// none.
    pub learned_shield: bool,
    /// The shield head keeps an action open only at odds of at least this of it being open:
    /// above one half, it closes where it is unsure (a missed closure can crash, a false one
    /// only slows) [-].
    pub learned_shield_open: f64,
}

impl PolicyConfig {
    /// The `advisor` kind: no network, the advisor's veto (see [`PolicyKind::Advisor`]).
    pub fn advisor_veto() -> Self {
        PolicyConfig { kind: PolicyKind::Advisor, priors: PriorsKind::None, advisor: true, ..Default::default() }
    }

    /// Column of the AV row holding the advisor's acceleration (with `advisor`) [-].
    pub fn advice_column(&self) -> usize {
        self.frame.width() + usize::from(self.set_speed)
    }
}

impl Default for PolicyConfig {
    /// The paper's network (§V-C): encoder 64×64, 2 heads, attention size 128, decoder 64×64;
    /// scales as highway-env's observation normalisation (±100 m, ±20 m/s).
    fn default() -> Self {
        Self {
            kind: PolicyKind::Attention,
            priors: PriorsKind::Latent,
            frame: RowFrame::Both,
            set_speed: true,
            advisor: true,
            advice_acceleration_scale: 6.0,
            advice_brake: 0.5,
            rows: 15,
            latent_size: 16,
            position_scale: 100.0,
            velocity_scale: 20.0,
            feature_scales: [10.0, 5.0, 50.0, std::f64::consts::PI],
            hidden_size: 64,
            attention_heads: 2,
            attention_size: 128,
            separate_critic: false,
            interaction_features: false,
            interaction_horizon: 5.0,
            conflict_features: false,
            conflict_horizon: 10.0,
            shield: false,
            learned_shield: false,
            learned_shield_open: 0.5,
        }
    }
}

impl PolicyConfig {
    /// Prior entries per row (latent, features) [-].
    pub fn prior_width(&self) -> usize {
        let mut w = 0;
        if self.priors.uses_latent() {
            w += self.latent_size;
        }
        if self.priors.uses_features() {
            w += socialdrive_dpl::features::FEATURE_COUNT;
        }
        w
    }

    /// Features per row: x, y, vx, vy (in the frames of `frame`), the set speed, the priors, and (with priors) a
    /// flag set when the row has none (the AV row, an HV without a window yet, or missing latents).
    pub fn row_width(&self) -> usize {
        let p = self.prior_width();
        self.kinematic_width() + p + usize::from(p > 0)
    }

    /// Entries before the priors: the kinematics in `frame`, the set speed, the advice [-].
    pub fn kinematic_width(&self) -> usize {
        self.frame.width()
            + usize::from(self.set_speed)
            + if self.advisor { ADVICE_WIDTH } else { 0 }
            + if self.interaction_features { INTERACTION_WIDTH } else { 0 }
            + if self.conflict_features { CONFLICT_WIDTH } else { 0 }
    }

    /// Column of the first conflict feature (with `conflict_features`) [-].
    pub fn conflict_column(&self) -> usize {
        self.interaction_column() + if self.interaction_features { INTERACTION_WIDTH } else { 0 }
    }

    /// Column of the first interaction feature (with `interaction_features`) [-].
    pub fn interaction_column(&self) -> usize {
        self.frame.width() + usize::from(self.set_speed) + if self.advisor { ADVICE_WIDTH } else { 0 }
    }
}

impl Validate for PolicyConfig {
    fn validate(&self, v: &mut Validator) {
        v.positive_int("rows", self.rows as u64);
        if self.priors.uses_latent() {
            v.positive_int("latent_size", self.latent_size as u64);
        }
        v.positive("position_scale", self.position_scale, "m");
        v.positive("velocity_scale", self.velocity_scale, "m/s");
        v.positive("advice_acceleration_scale", self.advice_acceleration_scale, "m/s²");
        v.positive("interaction_horizon", self.interaction_horizon, "s");
        v.positive("conflict_horizon", self.conflict_horizon, "s");
        v.non_negative("advice_brake", self.advice_brake, "m/s²");
        v.check(
            "advisor",
            self.kind != PolicyKind::Advisor || self.advisor,
            "must be true for kind `advisor` (it acts on the advice)",
        );
        for (k, s) in self.feature_scales.iter().enumerate() {
            v.positive(&format!("feature_scales[{k}]"), *s, "");
        }
        v.positive_int("hidden_size", self.hidden_size as u64);
        v.positive_int("attention_heads", self.attention_heads as u64);
        v.positive_int("attention_size", self.attention_size as u64);
        v.check(
            "attention_size",
            self.attention_heads > 0 && self.attention_size.is_multiple_of(self.attention_heads),
            format!("= {}: must be a multiple of attention_heads ({})", self.attention_size, self.attention_heads),
        );
        v.check(
            "learned_shield_open",
            self.learned_shield_open > 0.0 && self.learned_shield_open < 1.0,
            format!("= {}: must be in (0, 1) [-]", self.learned_shield_open),
        );
    }
}
