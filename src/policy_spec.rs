//! `--policy rule|WEIGHTS` and `--dpl-weights`: what drives the AV in `run`, `eval`,
//! `rollout` and `launch`, and the DPL encoder the policy's latents come from.

use anyhow::Context as _;
use socialdrive_dpl::DplEncoder;
use socialdrive_planner::learned::{LearnedConfig, LearnedPlanner};
use socialdrive_planner::lockstep::AvPlanner;
use socialdrive_planner::policy::{PolicyFile, PolicyKind};
use socialdrive_planner::rule_based::DEFAULT_CRUISE_BAND;
use socialdrive_sim::SimConfig;
use std::path::{Path, PathBuf};

/// The DPL weights used when neither `--dpl-weights` nor the policy file names any.
pub const DEFAULT_DPL_WEIGHTS: &str = "models/dpl/dpl.safetensors";

/// The trained policy that ships with the repository, `run`'s default.
pub const SHIPPED_POLICY: &str = "models/policy/pa-ppo/policy.safetensors";

/// `--policy advisor`: the advisor's veto (`PolicyKind::Advisor`).
pub const ADVISOR: &str = "advisor";

/// `--policy slow-down|cruise|speed-up`: one action at every decision (the reward audit's
/// fixed policies), by action index.
pub const FIXED: [&str; 3] = ["slow-down", "cruise", "speed-up"];

/// Whether `path` names one of the [`FIXED`] policies rather than a weights file.
fn is_fixed(path: &Path) -> bool {
    FIXED.iter().any(|f| Path::new(f) == path)
}

/// A policy given on the command line.
pub enum PolicySpec {
    Rule,
    Learned { path: PathBuf, policy: PolicyFile },
}

impl PolicySpec {
    /// `rule`, `advisor` (the advisor's veto, no weights), `slow-down` / `cruise` / `speed-up`
    /// (one action always) or a weights file (loaded and
    /// checked against the scenario now).
    pub fn load(arg: &str, sim: &SimConfig) -> anyhow::Result<Self> {
        if arg == "rule" {
            return Ok(PolicySpec::Rule);
        }
        if arg == ADVISOR {
            let mut config = socialdrive_planner::policy::PolicyConfig::advisor_veto();
            config.rows = sim.observation.vehicles_count;
            let net = socialdrive_planner::policy::PolicyNet::init(&config, 0, &candle_core::Device::Cpu)?;
            return Ok(PolicySpec::Learned {
                path: PathBuf::from(ADVISOR),
                policy: PolicyFile { net, version: 0, dpl_weights: None, reward: None },
            });
        }
        if let Some(action) = FIXED.iter().position(|&f| f == arg) {
            let config = socialdrive_planner::policy::PolicyConfig {
                priors: socialdrive_planner::policy::PriorsKind::None,
                advisor: false,
                rows: sim.observation.vehicles_count,
                ..Default::default()
            };
            let net = socialdrive_planner::policy::PolicyNet::constant(&config, action, &candle_core::Device::Cpu)?;
            return Ok(PolicySpec::Learned {
                path: PathBuf::from(arg),
                policy: PolicyFile { net, version: 0, dpl_weights: None, reward: None },
            });
        }
        let path = PathBuf::from(arg);
        let policy = PolicyFile::load(&path, &candle_core::Device::Cpu).context("--policy")?;
        policy.check_inputs(&path, sim.observation.vehicles_count, None).context("--policy")?;
        Ok(PolicySpec::Learned { path, policy })
    }

    /// A short name for reports.
    pub fn name(&self) -> String {
        match self {
            PolicySpec::Rule => "rule".to_owned(),
            PolicySpec::Learned { policy, .. } if policy.net.config.kind == PolicyKind::Advisor => ADVISOR.to_owned(),
            PolicySpec::Learned { path, .. } if is_fixed(path) => path.display().to_string(),
            PolicySpec::Learned { path, policy } => format!("{} (v{})", path.display(), policy.version),
        }
    }

    pub fn needs_latents(&self) -> bool {
        matches!(self, PolicySpec::Learned { policy, .. } if policy.net.config.priors.uses_latent())
    }

    /// The DPL weights the policy needs (none for the rule-based AV or a policy without
    /// latents): `dpl_weights`, else the ones recorded in the policy file, else the default.
    pub fn dpl_weights_path(&self, dpl_weights: Option<&Path>) -> Option<PathBuf> {
        let PolicySpec::Learned { policy, .. } = self else { return None };
        if !self.needs_latents() {
            return None;
        }
        Some(
            dpl_weights
                .map(Path::to_path_buf)
                .or_else(|| policy.dpl_weights.as_ref().map(PathBuf::from))
                .unwrap_or_else(|| PathBuf::from(DEFAULT_DPL_WEIGHTS)),
        )
    }

    /// The DPL encoder the policy needs (none for the rule-based AV or a policy without
    /// latents): `dpl_weights`, else the one recorded in the policy file, else the default.
    pub fn dpl(&self, dpl_weights: Option<&Path>) -> anyhow::Result<Option<DplEncoder>> {
        let PolicySpec::Learned { path, policy } = self else { return Ok(None) };
        let Some(weights) = self.dpl_weights_path(dpl_weights) else { return Ok(None) };
        let enc = DplEncoder::from_checkpoint(&weights)
            .with_context(|| format!("loading the DPL weights {} for {}", weights.display(), path.display()))?;
        policy.check_inputs(path, policy.net.config.rows, Some(enc.model().config.latent_size))?;
        Ok(Some(enc))
    }

    /// Sets the φ that `run` and `eval` score R_global with: `-p reward.phi:=…` when given
    /// (`phi_overridden`), else the φ the policy was trained for (stored in its file), else the
    /// scenario's, saying so when a learned policy's file has none.
    pub fn apply_scoring_phi(&self, sim: &mut SimConfig, phi_overridden: bool) {
        let PolicySpec::Learned { path, policy } = self else { return };
        match (&policy.reward, phi_overridden) {
            (_, true) => tracing::info!(phi = sim.reward.phi, "scoring with the φ given by -p reward.phi"),
            (Some(r), false) => {
                tracing::info!(phi = r.phi, "scoring with the φ the policy was trained for");
                sim.reward.phi = r.phi;
            }
            (None, false) if is_fixed(path) || path == Path::new(ADVISOR) => {}
            (None, false) => tracing::warn!(
                phi = sim.reward.phi,
                policy = %path.display(),
                "the policy file does not say which φ it was trained for (written before it was stored): scoring \
                 with the scenario's φ; pass -p reward.phi:=… to choose"
            ),
        }
    }

    /// Puts the shield in front of a learned policy (`eval --shield`); the rule-based AV has no
    /// policy to shield.
    pub fn put_shield(&mut self) -> anyhow::Result<()> {
        match self {
            PolicySpec::Rule => anyhow::bail!(
                "--shield: the rule-based AV (`rule`) has no policy to shield; use it with `advisor`, \
                 `slow-down`, `cruise`, `speed-up` or learned weights"
            ),
            PolicySpec::Learned { policy, .. } => {
                policy.net.config.shield = true;
                Ok(())
            }
        }
    }

    /// Takes the shield away from a learned policy trained behind it (`eval --no-shield`).
    pub fn remove_shield(&mut self) -> anyhow::Result<()> {
        match self {
            PolicySpec::Learned { policy, .. } if policy.net.config.shield => {
                policy.net.config.shield = false;
                Ok(())
            }
            _ => anyhow::bail!("--no-shield: the policy does not drive behind the shield (nothing to take away)"),
        }
    }

    /// Sets the odds of being open below which a learned policy's shield head closes an
    /// action (`eval --learned-shield-open`).
    pub fn set_learned_shield_open(&mut self, open_probability: f64) -> anyhow::Result<()> {
        anyhow::ensure!(
            open_probability > 0.0 && open_probability < 1.0,
            "--learned-shield-open {open_probability}: must be in (0, 1) [-]"
        );
        match self {
            PolicySpec::Learned { policy, .. } if policy.net.config.learned_shield => {
                policy.net.config.learned_shield_open = open_probability;
                Ok(())
            }
            _ => anyhow::bail!(
                "--learned-shield-open: the policy has no shield head (train one with `socialdrive train \
                 --shield-teacher`)"
            ),
        }
    }

    /// The pipeline's planner for `sim`.
    pub fn planner(&self, sim: &SimConfig, learned: LearnedConfig) -> anyhow::Result<AvPlanner> {
        Ok(match self {
            PolicySpec::Rule => AvPlanner::rule(sim, DEFAULT_CRUISE_BAND),
            // `load` checked the policy against the scenario.
            PolicySpec::Learned { policy, .. } => {
                AvPlanner::Learned(Box::new(LearnedPlanner::new(sim, policy.clone(), learned)))
            }
        })
    }
}
