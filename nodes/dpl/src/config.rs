//! Configuration of every DPL component, with defaults, units and validation.
//!
//! One [`DplConfig`] is loaded from `config/dpl.yaml` (ROS 2 params-file form) with
//! [`socialdrive_params::load`]; its sections are [`ModelConfig`], [`DataConfig`],
//! [`TrainConfig`] and [`EvalConfig`].

use crate::gru::GruImpl;
use serde::{Deserialize, Serialize};
use socialdrive_params::{Validate, Validator};

/// Positions per window, δ (the paper's 20; fixed by `HvTrajectory.positions[20]`).
pub const WINDOW_LEN: usize = 20;
/// Positions after a window that `model.decoder_output: positions_and_future` predicts: 2 s at
/// the trajectory buffer's 0.2 s sample period [-].
pub const FUTURE_LEN: usize = 10;

/// How window positions are turned into network inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Normalisation {
    /// Positions relative to the window's first (oldest) position, divided by
    /// `position_scale`: translation invariant, so the latent describes the motion (speed,
    /// braking, turning) rather than where on the map the vehicle happens to be.
    FirstPosition,
    /// As `FirstPosition`, then rotated so that the initial direction of travel (towards the
    /// first position at least `HEADING_MIN_DISTANCE` away) is +x: a left turn then bends to
    /// +y whichever arm it starts from, so style and intention are the same shape everywhere.
    FirstPose,
    /// Positions relative to the intersection centre, divided by `position_scale`.
    IntersectionCentre,
}

/// What the decoder reads besides the latent z at every step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DecoderInput {
    /// z only (the paper).
    #[default]
    Latent,
    /// z and the window's first displacement (its second normalised position less its first,
    /// zero with fewer than two valid positions): the decoder knows the initial velocity, so
    /// the latent need not spend itself on it.
    LatentAndFirstVelocity,
    /// z, the first displacement and, at every step, the gap to the nearest HV ahead (the
    /// last valid one held over a predicted future): a conditional decoder, told the traffic
    /// the HV drove in, so that the latent is left with how the HV answered it, its style.
    LatentFirstVelocityAndGapAhead,
}

impl DecoderInput {
    /// Entries the decoder reads besides z.
    pub fn extra_inputs(self) -> usize {
        match self {
            DecoderInput::Latent => 0,
            DecoderInput::LatentAndFirstVelocity => 2,
            DecoderInput::LatentFirstVelocityAndGapAhead => 3,
        }
    }

    /// Whether the decoder's input changes from step to step (else it is one row per window,
    /// the same at every step).
    pub fn per_step(self) -> bool {
        self == DecoderInput::LatentFirstVelocityAndGapAhead
    }
}

/// What the encoder reads at every step besides the normalised position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum EncoderInput {
    /// The position only (the paper).
    #[default]
    Positions,
    /// The position and the gap to the nearest other HV ahead at that step (divided by
    /// `position_scale`, [`crate::features::NO_LEADER_GAP`] without one): the headway a
    /// driver keeps is what tells styles apart most, and one vehicle's positions alone do
    /// not show it. Computed from the same trajectory message the encoder reads.
    PositionsAndGapAhead,
}

impl EncoderInput {
    /// Entries per step the encoder reads besides the position.
    pub fn extra_inputs(self) -> usize {
        match self {
            EncoderInput::Positions => 0,
            EncoderInput::PositionsAndGapAhead => 1,
        }
    }
}

/// What the decoder reconstructs at every step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DecoderOutput {
    /// The normalised position (the paper).
    #[default]
    Positions,
    /// The position and the gap to the nearest other HV ahead (the encoder's
    /// `positions_and_gap_ahead` input, divided by `position_scale`): the latent must then
    /// describe how the HV keeps its headway, not only where it went.
    PositionsAndGapAhead,
    /// The window's positions, then the HV's next [`FUTURE_LEN`] positions (from its next
    /// window in the data set; masked where unknown), in the window's frame: the latent must
    /// then say where the HV goes next, which is its intention.
    PositionsAndFuture,
}

impl DecoderOutput {
    /// Entries per step the decoder outputs.
    pub fn width(self) -> usize {
        match self {
            DecoderOutput::Positions => 2,
            DecoderOutput::PositionsAndGapAhead => 3,
            DecoderOutput::PositionsAndFuture => 2,
        }
    }

    /// Steps the decoder runs: the window's, and the future's when it predicts one.
    pub fn steps(self) -> usize {
        match self {
            DecoderOutput::PositionsAndFuture => WINDOW_LEN + FUTURE_LEN,
            _ => WINDOW_LEN,
        }
    }
}

/// Sizes and input handling of the DPL variational autoencoder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    /// Width of the per-step embedding layer [-] (paper: 128).
    pub embedding_size: usize,
    /// Hidden size of every GRU layer [-] (paper: 256).
    pub hidden_size: usize,
    /// GRU layers in the encoder and in the decoder [-] (paper: 2).
    pub gru_layers: usize,
    /// Latent size m: entries of μ and σ [-].
    pub latent_size: usize,
    /// Input normalisation.
    pub normalisation: Normalisation,
    /// Length that divides the positions before they enter the network [m].
    pub position_scale: f64,
    /// Implementation of the GRU layers: `fused` (one op per layer) or `reference` (op by
    /// op); the same weights and equations, equal to float rounding.
    pub gru: GruImpl,
    /// What the decoder reads besides z: `latent` (z only), `latent_and_first_velocity` or
    /// `latent_first_velocity_and_gap_ahead`.
    pub decoder_input: DecoderInput,
    /// What the encoder reads at each step: `positions` or `positions_and_gap_ahead`.
    pub encoder_input: EncoderInput,
    /// What the decoder reconstructs at each step: `positions`, `positions_and_gap_ahead` or
    /// `positions_and_future` (then also the next 2 s).
    pub decoder_output: DecoderOutput,
    /// Weight of the future-prediction term against the window's reconstruction, with
    /// `decoder_output: positions_and_future` (unused otherwise) [-].
    pub future_weight: f64,
}

impl ModelConfig {
    /// Whether a batch needs each step's gap ahead: the encoder or the decoder reads it, or
    /// the decoder reconstructs it.
    pub fn uses_gaps(&self) -> bool {
        self.encoder_input == EncoderInput::PositionsAndGapAhead
            || self.decoder_output == DecoderOutput::PositionsAndGapAhead
            || self.decoder_input == DecoderInput::LatentFirstVelocityAndGapAhead
    }

    /// The paper's sizes (§VI-B): embedding 128, two GRU layers of 256.
    pub fn paper() -> Self {
        Self { embedding_size: 128, hidden_size: 256, ..Self::default() }
    }

    /// A preset by name: `default` or `paper`.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "default" => Some(Self::default()),
            "paper" => Some(Self::paper()),
            _ => None,
        }
    }
}

impl Default for ModelConfig {
    /// Sized to a 2-core CPU: chosen by the latent quality measured in `models/dpl/README.md`.
    fn default() -> Self {
        Self {
            embedding_size: 32,
            hidden_size: 64,
            gru_layers: 2,
            latent_size: 16,
            normalisation: Normalisation::FirstPose,
            position_scale: 10.0,
            gru: GruImpl::Fused,
            decoder_input: DecoderInput::Latent,
            encoder_input: EncoderInput::Positions,
            decoder_output: DecoderOutput::Positions,
            future_weight: 1.0,
        }
    }
}

impl Validate for ModelConfig {
    fn validate(&self, v: &mut Validator) {
        v.check("embedding_size", (1..=4096).contains(&self.embedding_size), "must be in 1..=4096");
        v.check("hidden_size", (1..=4096).contains(&self.hidden_size), "must be in 1..=4096");
        v.check("gru_layers", (1..=4).contains(&self.gru_layers), "must be in 1..=4");
        v.check("latent_size", (1..=256).contains(&self.latent_size), "must be in 1..=256");
        v.positive("position_scale", self.position_scale, "m");
        v.check("future_weight", self.future_weight.is_finite() && self.future_weight >= 0.0, "must be finite and ≥ 0");
    }
}

/// Data generation: HV-only simulator episodes cut into trajectory windows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DataConfig {
    /// Simulated episodes (the paper: 10⁴) [-].
    pub episodes: u32,
    /// Seed of episode 0; episode k runs from `seed + k` [-].
    pub seed: u64,
    /// Length of each episode [s].
    pub episode_time: f64,
    /// A window is taken from every HV every this many trajectory samples (one sample is the
    /// simulator's `trajectory.sample_period`, 0.2 s) [-]. 20 gives non-overlapping windows.
    pub window_stride: u32,
    /// Windows with fewer valid positions are not used [-].
    pub min_valid: u8,
    /// Share of episodes in the validation split [-].
    pub validation_fraction: f64,
    /// Share of episodes in the test split [-].
    pub test_fraction: f64,
}

impl Default for DataConfig {
    fn default() -> Self {
        Self {
            episodes: 10_000,
            seed: 1,
            episode_time: 20.0,
            window_stride: 10,
            min_valid: 5,
            validation_fraction: 0.1,
            test_fraction: 0.1,
        }
    }
}

impl Validate for DataConfig {
    fn validate(&self, v: &mut Validator) {
        v.check("episodes", self.episodes >= 1, "must be ≥ 1");
        v.positive("episode_time", self.episode_time, "s");
        v.check("window_stride", self.window_stride >= 1, "must be ≥ 1");
        v.check("min_valid", (1..=WINDOW_LEN as u8).contains(&self.min_valid), "must be in 1..=20");
        v.in_range("validation_fraction", self.validation_fraction, 0.0, 0.5, "");
        v.in_range("test_fraction", self.test_fraction, 0.0, 0.5, "");
    }
}

/// Training: Adam on the reconstruction + KL loss, early stopping on validation loss.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Adam learning rate (the paper: 5e-4) [-].
    pub learning_rate: f64,
    /// Windows per optimiser step (the paper: 1024) [-].
    pub batch_size: usize,
    /// Ceiling on epochs (the paper: 500) [-].
    pub max_epochs: u32,
    /// Stop after this many epochs without a better validation loss [-].
    pub patience: u32,
    /// Weight β of the KL term against the reconstruction loss (mean squared error per
    /// coordinate in `position_scale` units); small β keeps the latent informative [-].
    pub kl_weight: f64,
    /// KL warm-up: training's β rises linearly, epoch e using β·e/N, until epoch N, and stays β
    /// after it; validation always uses β, and early stopping waits for the warm-up's end
    /// (0: β from the start) [epochs].
    pub kl_warmup_epochs: u32,
    /// Use at most this many training windows per epoch, drawn anew each epoch (0: all) [-].
    pub max_train_windows: usize,
    /// Use at most this many validation windows (0: all) [-].
    pub max_validation_windows: usize,
    /// Stop training after this much wall time, keeping the best checkpoint (0: no limit) [s].
    pub max_wall_time: f64,
    /// Seed of the initial weights, the shuffling and the noise ε [-].
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            learning_rate: 5e-4,
            batch_size: 1024,
            max_epochs: 500,
            patience: 10,
            kl_weight: 1e-3,
            kl_warmup_epochs: 0,
            max_train_windows: 50_000,
            max_validation_windows: 20_000,
            max_wall_time: 1320.0,
            seed: 7,
        }
    }
}

impl Validate for TrainConfig {
    fn validate(&self, v: &mut Validator) {
        v.in_range("learning_rate", self.learning_rate, 1e-7, 1.0, "");
        v.check("batch_size", (1..=1 << 20).contains(&self.batch_size), "must be in 1..=1048576");
        v.check("max_epochs", self.max_epochs >= 1, "must be ≥ 1");
        v.check("patience", self.patience >= 1, "must be ≥ 1");
        v.non_negative("kl_weight", self.kl_weight, "");
        v.non_negative("max_wall_time", self.max_wall_time, "s");
    }
}

/// Evaluation of the latents: probes against hand-made features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// Probe training windows drawn from the training split (0: all) [-].
    pub probe_train_windows: usize,
    /// Test windows evaluated (0: all) [-].
    pub test_windows: usize,
    /// Full-batch gradient steps of the linear probe [-].
    pub probe_iterations: u32,
    /// L2 penalty of the linear probe [-].
    pub probe_l2: f64,
    /// Points drawn in the 2-D projection [-].
    pub projection_points: usize,
    /// Neighbours of the k-NN probe [-].
    pub knn_k: usize,
    /// Reference windows of the k-NN probe, drawn at random (fixed seed) from the probe
    /// training windows [-].
    pub knn_reference_windows: usize,
    /// Test windows the k-NN probe classifies, drawn at random (fixed seed) from the test
    /// windows [-].
    pub knn_test_windows: usize,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            probe_train_windows: 30_000,
            test_windows: 0,
            probe_iterations: 300,
            probe_l2: 1e-4,
            projection_points: 4000,
            knn_k: 15,
            knn_reference_windows: 20_000,
            knn_test_windows: 10_000,
        }
    }
}

impl Validate for EvalConfig {
    fn validate(&self, v: &mut Validator) {
        v.check("probe_iterations", self.probe_iterations >= 1, "must be ≥ 1");
        v.non_negative("probe_l2", self.probe_l2, "");
        v.check("knn_k", self.knn_k >= 1, "must be ≥ 1");
        v.check("knn_reference_windows", self.knn_reference_windows >= self.knn_k, "must be ≥ knn_k");
        v.check("knn_test_windows", self.knn_test_windows >= 1, "must be ≥ 1");
    }
}

/// Everything `dpl data`, `dpl train` and `dpl eval` read from `config/dpl.yaml`. (The DPL
/// node's parameters are its own: `node.weights`, `node.trajectories_topic`.)
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DplConfig {
    pub model: ModelConfig,
    pub data: DataConfig,
    pub train: TrainConfig,
    pub eval: EvalConfig,
}

/// The shipped weights, relative to the repository root.
pub const SHIPPED_WEIGHTS: &str = "models/dpl/dpl.safetensors";

impl Validate for DplConfig {
    fn validate(&self, v: &mut Validator) {
        v.nested("model", &self.model);
        v.nested("data", &self.data);
        v.nested("train", &self.train);
        v.nested("eval", &self.eval);
    }
}
