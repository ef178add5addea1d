//! [`Provenance`]: what produced a bag, in rosbag2's `custom_data`, so that the bag alone is
//! enough to make it again (`socialdrive regress`).
//!
//! The keys, all prefixed `socialdrive.`, are plain strings (rosbag2's `custom_data` is a
//! string map), readable by `ros2 bag info` users, rosbags and the `mcap` CLI alike:
//!
//! | key | value |
//! | --- | --- |
//! | `socialdrive.version` | the suite's version (Cargo package version) |
//! | `socialdrive.command` | what wrote the bag: `rollout`, `launch`, `dpl data` |
//! | `socialdrive.seed` | seed of episode 0 (episode k uses seed + k) |
//! | `socialdrive.episodes` | episodes in the bag |
//! | `socialdrive.params` | the effective parameters, as the params file `socialdrive params` prints |
//! | `socialdrive.policy` | `rule`, `advisor` or the policy weights' path as given |
//! | `socialdrive.policy_version` | the weights' version (learned policies) |
//! | `socialdrive.policy_sha256` | SHA-256 of the weights file (learned policies) |
//! | `socialdrive.action_selection` | `greedy`, `sample` or `epsilon_greedy` (learned policies) |
//! | `socialdrive.sample_seed` | seed of the action sampler (learned policies) |
//! | `socialdrive.dpl_weights` | the DPL weights' path (policies with latent priors) |
//! | `socialdrive.dpl_sha256` | SHA-256 of the DPL weights file |

use std::collections::BTreeMap;

/// The prefix of every key this suite writes into `custom_data`.
pub const KEY_PREFIX: &str = "socialdrive.";

/// What produced a bag. Absent optional fields are absent keys.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Provenance {
    /// The suite's version.
    pub version: String,
    /// What wrote the bag (`rollout`, `launch`, `dpl data`).
    pub command: String,
    /// Seed of episode 0; episode k uses `seed + k`.
    pub seed: u64,
    /// Episodes in the bag.
    pub episodes: u32,
    /// The effective parameters as a ROS 2 params file.
    pub params: String,
    /// `rule`, `advisor` or a weights path (absent for bags without an AV, e.g. DPL data).
    pub policy: Option<String>,
    /// The weights' version.
    pub policy_version: Option<u64>,
    /// SHA-256 of the weights file, lower-case hex.
    pub policy_sha256: Option<String>,
    /// How the learned policy picked actions (`greedy`, `sample`, `epsilon_greedy`).
    pub action_selection: Option<String>,
    /// Seed of the learned policy's action sampler.
    pub sample_seed: Option<u64>,
    /// The DPL weights' path.
    pub dpl_weights: Option<String>,
    /// SHA-256 of the DPL weights file, lower-case hex.
    pub dpl_sha256: Option<String>,
    /// Windows messages per DPL encoding (the DPL node's `node.refresh_decisions`); absent:
    /// every message, as before the setting existed.
    pub dpl_refresh_decisions: Option<u32>,
}

/// A bag's `custom_data` does not say how to remake it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ProvenanceError {
    /// A required key is missing.
    #[error(
        "custom_data has no `{0}`: the bag does not say how it was made (bags written before provenance was recorded; remake it with its command)"
    )]
    Missing(String),
    /// A key's value does not parse.
    #[error("custom_data `{key}` = `{value}`: {reason}")]
    Invalid {
        /// The key.
        key: String,
        /// Its value.
        value: String,
        /// What is wrong.
        reason: String,
    },
}

fn key(name: &str) -> String {
    format!("{KEY_PREFIX}{name}")
}

impl Provenance {
    /// The `custom_data` entries.
    pub fn to_custom_data(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert(key("version"), self.version.clone());
        m.insert(key("command"), self.command.clone());
        m.insert(key("seed"), self.seed.to_string());
        m.insert(key("episodes"), self.episodes.to_string());
        m.insert(key("params"), self.params.clone());
        let mut opt = |name: &str, v: Option<String>| {
            if let Some(v) = v {
                m.insert(key(name), v);
            }
        };
        opt("policy", self.policy.clone());
        opt("policy_version", self.policy_version.map(|v| v.to_string()));
        opt("policy_sha256", self.policy_sha256.clone());
        opt("action_selection", self.action_selection.clone());
        opt("sample_seed", self.sample_seed.map(|v| v.to_string()));
        opt("dpl_weights", self.dpl_weights.clone());
        opt("dpl_sha256", self.dpl_sha256.clone());
        opt("dpl_refresh_decisions", self.dpl_refresh_decisions.map(|v| v.to_string()));
        m
    }

    /// Reads the entries back; a missing required key or a value that does not parse is an
    /// error naming the key. Keys of other writers are ignored.
    pub fn from_custom_data(data: &BTreeMap<String, String>) -> Result<Provenance, ProvenanceError> {
        let required = |name: &str| data.get(&key(name)).cloned().ok_or_else(|| ProvenanceError::Missing(key(name)));
        fn number<T: std::str::FromStr>(name: &str, v: String) -> Result<T, ProvenanceError>
        where
            T::Err: std::fmt::Display,
        {
            v.trim().parse::<T>().map_err(|e| ProvenanceError::Invalid {
                key: key(name),
                value: v.clone(),
                reason: format!("not an unsigned integer ({e})"),
            })
        }
        let optional = |name: &str| data.get(&key(name)).cloned();
        Ok(Provenance {
            version: required("version")?,
            command: required("command")?,
            seed: number("seed", required("seed")?)?,
            episodes: number("episodes", required("episodes")?)?,
            params: required("params")?,
            policy: optional("policy"),
            policy_version: optional("policy_version").map(|v| number("policy_version", v)).transpose()?,
            policy_sha256: optional("policy_sha256"),
            action_selection: optional("action_selection"),
            sample_seed: optional("sample_seed").map(|v| number("sample_seed", v)).transpose()?,
            dpl_weights: optional("dpl_weights"),
            dpl_sha256: optional("dpl_sha256"),
            dpl_refresh_decisions: optional("dpl_refresh_decisions")
                .map(|v| number("dpl_refresh_decisions", v))
                .transpose()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example() -> Provenance {
        Provenance {
            version: "0.1.0".into(),
            command: "rollout".into(),
            seed: 7,
            episodes: 2,
            params: "/**:\n  ros__parameters:\n    seed: 7\n".into(),
            policy: Some("models/p.safetensors".into()),
            policy_version: Some(3),
            policy_sha256: Some("ab".repeat(32)),
            action_selection: Some("sample".into()),
            sample_seed: Some(11),
            dpl_weights: None,
            dpl_sha256: None,
            dpl_refresh_decisions: Some(5),
        }
    }

    #[test]
    fn custom_data_round_trips() {
        let p = example();
        let data = p.to_custom_data();
        assert_eq!(data["socialdrive.seed"], "7");
        assert_eq!(data["socialdrive.policy_version"], "3");
        assert!(!data.contains_key("socialdrive.dpl_weights"), "absent fields are absent keys");
        assert_eq!(Provenance::from_custom_data(&data).unwrap(), p);
    }

    #[test]
    fn a_missing_or_bad_key_is_named() {
        let mut data = example().to_custom_data();
        data.remove("socialdrive.params");
        let e = Provenance::from_custom_data(&data).unwrap_err().to_string();
        assert!(e.contains("`socialdrive.params`"), "{e}");
        let mut data = example().to_custom_data();
        data.insert("socialdrive.seed".into(), "-3".into());
        let e = Provenance::from_custom_data(&data).unwrap_err().to_string();
        assert!(e.contains("`socialdrive.seed` = `-3`"), "{e}");
    }
}
