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

    pub fn name(self) -> &'static str {
        match self {
            PriorsKind::None => "none",
            PriorsKind::Latent => "latent",
            PriorsKind::Features => "features",
            PriorsKind::LatentFeatures => "latent+features",
        }
    }
}

/// The policy network and its inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyConfig {
    /// Network: `rule`, `attention` or `mlp`.
    pub kind: PolicyKind,
    /// Per-HV priors: `none`, `latent`, `features` or `latent+features`.
    pub priors: PriorsKind,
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
}

impl Default for PolicyConfig {
    /// The paper's network (§V-C): encoder 64×64, 2 heads, attention size 128, decoder 64×64;
    /// scales as highway-env's observation normalisation (±100 m, ±20 m/s).
    fn default() -> Self {
        Self {
            kind: PolicyKind::Attention,
            priors: PriorsKind::Latent,
            rows: 15,
            latent_size: 16,
            position_scale: 100.0,
            velocity_scale: 20.0,
            feature_scales: [10.0, 5.0, 50.0, std::f64::consts::PI],
            hidden_size: 64,
            attention_heads: 2,
            attention_size: 128,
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

    /// Features per row: x, y, vx, vy, the priors, and (with priors) a flag set when the row
    /// has none (the AV row, an HV without a window yet, or missing latents).
    pub fn row_width(&self) -> usize {
        let p = self.prior_width();
        4 + p + usize::from(p > 0)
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
    }
}
