//! The trainer's state on disk, for a bit-exact `--resume`: one safetensors file holding the
//! network, Adam's moments, and (DQN) the target network and replay buffer as tensors, and in
//! its header metadata the config (as a params file), Adam's scalars, the counters and the
//! generator's position. Floats in the metadata are written with Rust's shortest round-trip
//! formatting and read back with the standard parser, so they come back bit for bit. Written
//! atomically (temporary file + rename).

use crate::config::{NODE_NAME, TrainerConfig};
use crate::dqn::{DqnState, ReplayBuffer, ReplayItem};
use crate::error::TrainerError;
use crate::optim::Adam;
use crate::trainer::TrainerState;
use candle_core::{DType, Device, Tensor, Var};
use rand_chacha::ChaCha8Rng;
use socialdrive_planner::policy::net::parameter_shapes;
use socialdrive_planner::policy::{PolicyConfig, PolicyInput, PolicyNet};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// Value of the `format` metadata key.
/// (2: the safety multiplier and the return normaliser; a /1 state is refused by name.)
pub const FORMAT: &str = "socialdrive-trainer-state/2";

fn state_error(path: &Path, message: impl Into<String>) -> TrainerError {
    TrainerError::State { path: path.to_owned(), message: message.into() }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(s: &str) -> Option<[u8; 32]> {
    if s.len() != 64 {
        return None;
    }
    let mut out = [0u8; 32];
    for (k, o) in out.iter_mut().enumerate() {
        *o = u8::from_str_radix(s.get(2 * k..2 * k + 2)?, 16).ok()?;
    }
    Some(out)
}

fn net_tensors(prefix: &str, net: &PolicyNet, out: &mut Vec<(String, Tensor)>) {
    for (k, v) in &net.vars {
        out.push((format!("{prefix}{k}"), v.as_tensor().clone()));
    }
}

fn take(path: &Path, tensors: &mut HashMap<String, Tensor>, name: &str) -> Result<Tensor, TrainerError> {
    tensors.remove(name).ok_or_else(|| state_error(path, format!("tensor `{name}` is missing")))
}

fn net_from(
    path: &Path,
    prefix: &str,
    config: &PolicyConfig,
    tensors: &mut HashMap<String, Tensor>,
) -> Result<PolicyNet, TrainerError> {
    let mut vars = BTreeMap::new();
    for (name, shape) in parameter_shapes(config) {
        let t = take(path, tensors, &format!("{prefix}{name}"))?;
        if t.dims() != shape.as_slice() {
            return Err(state_error(
                path,
                format!("tensor `{prefix}{name}` has shape {:?}, the config needs {shape:?}", t.dims()),
            ));
        }
        vars.insert(name, Var::from_tensor(&t.to_dtype(DType::F32)?)?);
    }
    Ok(PolicyNet { config: config.clone(), vars })
}

/// Rows of a replay buffer as tensors: (features, mask, rows_without_prior) for `pick`.
fn inputs_tensors(
    items: &[ReplayItem],
    pick: impl Fn(&ReplayItem) -> &PolicyInput,
) -> candle_core::Result<[Tensor; 3]> {
    let n = items.len();
    let f = pick(&items[0]).features.len();
    let r = pick(&items[0]).mask.len();
    let features: Vec<f32> = items.iter().flat_map(|i| pick(i).features.iter().copied()).collect();
    let mask: Vec<f32> = items.iter().flat_map(|i| pick(i).mask.iter().copied()).collect();
    let without: Vec<u32> = items.iter().map(|i| pick(i).rows_without_prior as u32).collect();
    Ok([
        Tensor::from_vec(features, (n, f), &Device::Cpu)?,
        Tensor::from_vec(mask, (n, r), &Device::Cpu)?,
        Tensor::from_vec(without, n, &Device::Cpu)?,
    ])
}

impl TrainerState {
    /// Writes the state to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<(), TrainerError> {
        let mut meta = HashMap::new();
        let config_yaml =
            socialdrive_params::to_params_yaml(&self.config).map_err(|e| state_error(path, e.to_string()))?;
        meta.insert("format".to_owned(), FORMAT.to_owned());
        meta.insert("config".to_owned(), config_yaml);
        meta.insert("policy_config".to_owned(), serde_json::to_string(&self.net.config).expect("config serialises"));
        meta.insert("version".to_owned(), self.version.to_string());
        meta.insert("updates".to_owned(), self.updates.to_string());
        meta.insert("decisions".to_owned(), self.decisions.to_string());
        meta.insert("multiplier".to_owned(), format!("{:?}", self.multiplier));
        let r = &self.returns;
        meta.insert("returns".to_owned(), format!("{:?} {:?} {:?}", r.count, r.mean, r.m2));
        let a = &self.adam;
        meta.insert(
            "adam".to_owned(),
            format!("{:?} {:?} {:?} {:?} {}", a.learning_rate, a.beta1, a.beta2, a.epsilon, a.steps),
        );
        meta.insert(
            "rng".to_owned(),
            format!("{} {} {}", hex(&self.rng.get_seed()), self.rng.get_stream(), self.rng.get_word_pos()),
        );
        let mut tensors = Vec::new();
        net_tensors("net.", &self.net, &mut tensors);
        for (k, t) in &a.m {
            tensors.push((format!("adam.m.{k}"), t.clone()));
        }
        for (k, t) in &a.v {
            tensors.push((format!("adam.v.{k}"), t.clone()));
        }
        if let Some(d) = &self.dqn {
            meta.insert("dqn".to_owned(), format!("{} {} {:?}", d.replay.capacity, d.replay.head, d.step_carry));
            net_tensors("dqn.target.", &d.target, &mut tensors);
            let items = &d.replay.items;
            if !items.is_empty() {
                let n = items.len();
                let [f, m, w] = inputs_tensors(items, |i| &i.input)?;
                let [nf, nm, nw] = inputs_tensors(items, |i| &i.next_input)?;
                for (name, t) in [
                    ("features", f),
                    ("mask", m),
                    ("without_prior", w),
                    ("next_features", nf),
                    ("next_mask", nm),
                    ("next_without_prior", nw),
                ] {
                    tensors.push((format!("dqn.replay.{name}"), t));
                }
                for (name, pick) in [("allowed", true), ("next_allowed", false)] {
                    let open: Vec<u8> = items
                        .iter()
                        .flat_map(|i| {
                            let input = if pick { &i.input } else { &i.next_input };
                            input.allowed.unwrap_or([true; 3]).map(u8::from)
                        })
                        .collect();
                    tensors.push((format!("dqn.replay.{name}"), Tensor::from_vec(open, (n, 3), &Device::Cpu)?));
                }
                let actions: Vec<u32> = items.iter().map(|i| i.action).collect();
                let rewards: Vec<f64> = items.iter().map(|i| i.reward).collect();
                let terminal: Vec<u8> = items.iter().map(|i| u8::from(i.terminal)).collect();
                tensors.push(("dqn.replay.actions".into(), Tensor::from_vec(actions, n, &Device::Cpu)?));
                tensors.push(("dqn.replay.rewards".into(), Tensor::from_vec(rewards, n, &Device::Cpu)?));
                tensors.push(("dqn.replay.terminal".into(), Tensor::from_vec(terminal, n, &Device::Cpu)?));
            }
        }
        let bytes = safetensors::serialize(tensors.iter().map(|(k, t)| (k.as_str(), t)), Some(meta))
            .map_err(|e| state_error(path, e.to_string()))?;
        let bytes = socialdrive_planner::policy::file::with_sorted_header(bytes);
        let write = |e| TrainerError::Write { path: path.to_owned(), source: e };
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        let name = path.file_name().map_or("trainer-state".into(), |n| n.to_string_lossy().into_owned());
        let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
        std::fs::write(&tmp, &bytes).map_err(write)?;
        std::fs::rename(&tmp, path).map_err(write)
    }

    /// Reads a state written by [`TrainerState::save`], checking every tensor's presence and
    /// shape.
    pub fn load(path: &Path) -> Result<Self, TrainerError> {
        let bytes = std::fs::read(path).map_err(|e| state_error(path, format!("cannot read: {e}")))?;
        let (_, header) = safetensors::SafeTensors::read_metadata(&bytes)
            .map_err(|e| state_error(path, format!("not a safetensors file: {e}")))?;
        let meta = header.metadata().clone().unwrap_or_default();
        let key = |k: &str| meta.get(k).cloned().ok_or_else(|| state_error(path, format!("metadata `{k}` is missing")));
        let bad = |k: &str, m: String| state_error(path, format!("metadata `{k}`: {m}"));
        let format = key("format")?;
        if format != FORMAT {
            return Err(bad(
                "format",
                format!(
                    "`{format}`, expected `{FORMAT}` (a state from before the safety multiplier and the \
                     return normaliser were saved cannot be resumed bit for bit: start the run again)"
                ),
            ));
        }
        let config: TrainerConfig =
            socialdrive_params::from_yaml_str(&key("config")?, &path.display().to_string(), NODE_NAME)
                .map_err(|e| bad("config", e.to_string()))?;
        let policy: PolicyConfig =
            serde_json::from_str(&key("policy_config")?).map_err(|e| bad("policy_config", e.to_string()))?;
        let int = |k: &str| -> Result<u64, TrainerError> { key(k)?.parse::<u64>().map_err(|e| bad(k, e.to_string())) };
        let version = u32::try_from(int("version")?).map_err(|e| bad("version", e.to_string()))?;
        let (updates, decisions) = (int("updates")?, int("decisions")?);
        let words =
            |k: &str| -> Result<Vec<String>, TrainerError> { Ok(key(k)?.split(' ').map(str::to_owned).collect()) };
        let f = |k: &str, s: &str| s.parse::<f64>().map_err(|e| bad(k, e.to_string()));
        let adam_words = words("adam")?;
        let [lr, b1, b2, eps, steps] = adam_words.as_slice() else {
            return Err(bad("adam", "expected 5 fields".into()));
        };
        let rng_words = words("rng")?;
        let [seed, stream, word_pos] = rng_words.as_slice() else { return Err(bad("rng", "expected 3 fields".into())) };
        let mut rng =
            <ChaCha8Rng as rand::SeedableRng>::from_seed(unhex(seed).ok_or_else(|| bad("rng", "bad seed".into()))?);
        rng.set_stream(stream.parse().map_err(|e: std::num::ParseIntError| bad("rng", e.to_string()))?);
        rng.set_word_pos(word_pos.parse().map_err(|e: std::num::ParseIntError| bad("rng", e.to_string()))?);

        let mut tensors = candle_core::safetensors::load_buffer(&bytes, &Device::Cpu)
            .map_err(|e| state_error(path, format!("tensors: {e}")))?;
        let net = net_from(path, "net.", &policy, &mut tensors)?;
        let (mut m, mut v) = (BTreeMap::new(), BTreeMap::new());
        for (name, var) in &net.vars {
            for (store, prefix) in [(&mut m, "adam.m."), (&mut v, "adam.v.")] {
                let t = take(path, &mut tensors, &format!("{prefix}{name}"))?;
                if t.dims() != var.dims() {
                    return Err(state_error(
                        path,
                        format!("tensor `{prefix}{name}` has shape {:?}, the network {:?}", t.dims(), var.dims()),
                    ));
                }
                store.insert(name.clone(), t);
            }
        }
        let adam = Adam {
            learning_rate: f("adam", lr)?,
            beta1: f("adam", b1)?,
            beta2: f("adam", b2)?,
            epsilon: f("adam", eps)?,
            steps: steps.parse().map_err(|e: std::num::ParseIntError| bad("adam", e.to_string()))?,
            m,
            v,
        };
        let dqn = match meta.get("dqn") {
            None => None,
            Some(d) => {
                let w: Vec<&str> = d.split(' ').collect();
                let [capacity, head, carry] = w.as_slice() else { return Err(bad("dqn", "expected 3 fields".into())) };
                let capacity: usize =
                    capacity.parse().map_err(|e: std::num::ParseIntError| bad("dqn", e.to_string()))?;
                let head: usize = head.parse().map_err(|e: std::num::ParseIntError| bad("dqn", e.to_string()))?;
                let target = net_from(path, "dqn.target.", &policy, &mut tensors)?;
                let items = replay_items(path, &mut tensors)?;
                Some(DqnState { target, replay: ReplayBuffer { capacity, items, head }, step_carry: f("dqn", carry)? })
            }
        };
        if let Some(name) = tensors.keys().next() {
            return Err(state_error(path, format!("unexpected tensor `{name}`")));
        }
        let multiplier = f("multiplier", &key("multiplier")?)?;
        let returns_words = words("returns")?;
        let [count, mean, m2] = returns_words.as_slice() else {
            return Err(bad("returns", "expected 3 fields".into()));
        };
        let returns = crate::normalize::ReturnNormalizer {
            count: f("returns", count)?,
            mean: f("returns", mean)?,
            m2: f("returns", m2)?,
        };
        Ok(TrainerState { config, net, adam, rng, dqn, version, updates, decisions, multiplier, returns })
    }
}

fn replay_items(path: &Path, tensors: &mut HashMap<String, Tensor>) -> Result<Vec<ReplayItem>, TrainerError> {
    if !tensors.contains_key("dqn.replay.actions") {
        return Ok(Vec::new());
    }
    let mut get = |name: &str| take(path, tensors, &format!("dqn.replay.{name}"));
    let rows = |t: Tensor| -> Result<Vec<Vec<f32>>, TrainerError> { Ok(t.to_dtype(DType::F32)?.to_vec2()?) };
    let counts = |t: Tensor| -> Result<Vec<u32>, TrainerError> { Ok(t.to_dtype(DType::U32)?.to_vec1()?) };
    let (f, m, w) = (rows(get("features")?)?, rows(get("mask")?)?, counts(get("without_prior")?)?);
    let (nf, nm, nw) = (rows(get("next_features")?)?, rows(get("next_mask")?)?, counts(get("next_without_prior")?)?);
    // The shield's open actions (absent in states written before the shield existed).
    let mut open = |name: &str| -> Result<Vec<Option<[bool; 3]>>, TrainerError> {
        if !tensors.contains_key(&format!("dqn.replay.{name}")) {
            return Ok(Vec::new());
        }
        let flags: Vec<Vec<u8>> = take(path, tensors, &format!("dqn.replay.{name}"))?.to_dtype(DType::U8)?.to_vec2()?;
        Ok(flags
            .iter()
            .map(|f| {
                let a = [f.first() != Some(&0), f.get(1) != Some(&0), f.get(2) != Some(&0)];
                (a != [true; 3]).then_some(a)
            })
            .collect())
    };
    let (allowed, next_allowed) = (open("allowed")?, open("next_allowed")?);
    let mut get = |name: &str| take(path, tensors, &format!("dqn.replay.{name}"));
    let actions = counts(get("actions")?)?;
    let rewards: Vec<f64> = get("rewards")?.to_dtype(DType::F64)?.to_vec1()?;
    let terminal: Vec<u8> = get("terminal")?.to_dtype(DType::U8)?.to_vec1()?;
    let n = actions.len();
    if [f.len(), m.len(), w.len(), nf.len(), nm.len(), nw.len(), rewards.len(), terminal.len()].iter().any(|&l| l != n)
    {
        return Err(state_error(path, "replay buffer tensors disagree in length"));
    }
    let mut items = Vec::with_capacity(n);
    for k in 0..n {
        items.push(ReplayItem {
            input: PolicyInput {
                features: f[k].clone(),
                mask: m[k].clone(),
                rows_without_prior: w[k] as usize,
                allowed: allowed.get(k).copied().flatten(),
            },
            action: actions[k],
            reward: rewards[k],
            next_input: PolicyInput {
                features: nf[k].clone(),
                mask: nm[k].clone(),
                rows_without_prior: nw[k] as usize,
                allowed: next_allowed.get(k).copied().flatten(),
            },
            terminal: terminal[k] != 0,
        });
    }
    Ok(items)
}
