//! What produced a bag, as the suite's writers record it (`socialdrive_bags::Provenance` in the
//! bag's `custom_data`): the seed and episode count, the effective parameters, the policy and
//! DPL weights with their versions and SHA-256 hashes, and the suite's version.

use crate::policy_spec::PolicySpec;
use anyhow::Context as _;
use sha2::{Digest, Sha256};
use socialdrive_bags::Provenance;
use socialdrive_planner::learned::{ActionSelection, LearnedConfig};
use socialdrive_sim::SimConfig;
use std::path::Path;

/// The suite's version, as recorded in bags.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// SHA-256 of a file, lower-case hex.
pub fn sha256_file(path: &Path) -> anyhow::Result<String> {
    let mut file = std::fs::File::open(path).with_context(|| format!("hashing {}", path.display()))?;
    let mut hasher = Sha256::new();
    std::io::copy(&mut file, &mut hasher).with_context(|| format!("hashing {}", path.display()))?;
    Ok(hasher.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// `greedy`, `sample` or `epsilon_greedy`, as the params files spell it.
pub fn action_selection_name(a: ActionSelection) -> String {
    serde_json::to_value(a).ok().and_then(|v| v.as_str().map(str::to_owned)).unwrap_or_else(|| format!("{a:?}"))
}

/// The inverse of [`action_selection_name`]; an unknown name is an error naming it.
pub fn parse_action_selection(name: &str) -> anyhow::Result<ActionSelection> {
    serde_json::from_value(serde_json::Value::String(name.to_owned()))
        .map_err(|_| anyhow::anyhow!("action selection `{name}`: one of greedy, sample, epsilon_greedy"))
}

/// What a scenario bag of `episodes` episodes from `config.seed`, driven by `policy` (named
/// `policy_arg` on the command line) with `learned` settings and latents from `dpl_weights`,
/// was made with.
pub fn scenario_provenance(
    command: &str,
    config: &SimConfig,
    episodes: u32,
    policy_arg: &str,
    policy: &PolicySpec,
    learned: &LearnedConfig,
    dpl_weights: Option<&Path>,
) -> anyhow::Result<Provenance> {
    let params = socialdrive_params::to_params_yaml(config).context("rendering the parameters for the bag")?;
    let mut p = Provenance {
        version: VERSION.to_owned(),
        command: command.to_owned(),
        seed: config.seed,
        episodes,
        params,
        policy: Some(policy_arg.to_owned()),
        ..Default::default()
    };
    if let PolicySpec::Learned { path, policy: file } = policy {
        p.policy_version = Some(u64::from(file.version));
        if path.is_file() {
            p.policy_sha256 = Some(sha256_file(path)?);
        }
        p.action_selection = Some(action_selection_name(learned.action_selection));
        p.sample_seed = Some(learned.seed);
        if let Some(w) = dpl_weights {
            p.dpl_weights = Some(w.display().to_string());
            p.dpl_sha256 = Some(sha256_file(w)?);
        }
    }
    Ok(p)
}
