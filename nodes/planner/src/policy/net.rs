//! The policy network in candle (paper §V-C): a row encoder shared by every vehicle, multi-head
//! ego-attention (one query, from the AV's row), a linear layer combining the heads, and two
//! decoders: action logits over {SLOW_DOWN, CRUISE, SPEED_UP} and the state value. The `mlp`
//! kind replaces encoder and attention by an MLP over the flattened rows.
//!
//! Written with plain tensor ops on contiguous inputs (candle's `Linear` gives wrong numbers on
//! non-contiguous 3-D input, and `softmax_last_dim` carries no gradient: `ops::softmax` does).

use super::config::{PolicyConfig, PolicyKind};
use candle_core::{D, Device, Result, Tensor, Var};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// Number of high-level actions.
pub const ACTIONS: usize = 3;

/// A batch of decisions.
#[derive(Debug, Clone)]
pub struct PolicyBatch {
    /// (B, rows, row_width).
    pub rows: Tensor,
    /// (B, rows): 1 present, 0 padding.
    pub mask: Tensor,
    /// (P,) u32: the flat indices (sample · rows + row) of the present rows, the rows the
    /// row encoder encodes.
    pub present: Tensor,
    /// (B, 3): 1 for an action the shield leaves open, 0 for a closed one; `None` when no
    /// input of the batch is shielded.
    pub allowed: Option<Tensor>,
}

impl PolicyBatch {
    pub fn new(config: &PolicyConfig, inputs: &[&super::input::PolicyInput], device: &Device) -> Result<Self> {
        let (n, w) = (config.rows, config.row_width());
        let mut rows = Vec::with_capacity(inputs.len() * n * w);
        let mut mask = Vec::with_capacity(inputs.len() * n);
        for i in inputs {
            rows.extend_from_slice(&i.features);
            mask.extend_from_slice(&i.mask);
        }
        let present: Vec<u32> = (0..mask.len() as u32).filter(|&k| mask[k as usize] > 0.5).collect();
        let allowed = inputs.iter().any(|i| i.allowed.is_some()).then(|| {
            let flags: Vec<f32> = inputs
                .iter()
                .flat_map(|i| i.allowed.unwrap_or([true; ACTIONS]).map(|a| f32::from(u8::from(a))))
                .collect();
            Tensor::from_vec(flags, (inputs.len(), ACTIONS), device)
        });
        Ok(Self {
            rows: Tensor::from_vec(rows, (inputs.len(), n, w), device)?,
            mask: Tensor::from_vec(mask, (inputs.len(), n), device)?,
            present: Tensor::new(present, device)?,
            allowed: allowed.transpose()?,
        })
    }

    pub fn len(&self) -> usize {
        self.rows.dims()[0]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What the network gives for a batch.
#[derive(Debug, Clone)]
pub struct PolicyOutput {
    /// (B, 3) action logits.
    pub logits: Tensor,
    /// (B,) state values.
    pub value: Tensor,
    /// (B, heads, rows) attention of the AV's query over the rows (attention kind only).
    pub attention: Option<Tensor>,
    /// (B, 3) the shield head's logits of each action being open (`learned_shield` only).
    pub shield_logits: Option<Tensor>,
}

/// One batch evaluated for an update rule.
#[derive(Debug)]
pub struct Evaluation {
    /// (B,) ln π(a|s) of the actions taken, under the shield's mask where there is one.
    pub log_prob: Tensor,
    /// (B,) entropy of each (masked) distribution [nats].
    pub entropy: Tensor,
    /// (B,) the critic's values.
    pub value: Tensor,
    /// (B, 3) log-probabilities of every action (masked).
    pub log_probs: Tensor,
    /// (B, 3) the shield head's logits (`learned_shield` only).
    pub shield_logits: Option<Tensor>,
}

/// Every parameter of a network of `config`, with its shape, in a fixed order.
pub fn parameter_shapes(config: &PolicyConfig) -> Vec<(String, Vec<usize>)> {
    if config.kind == PolicyKind::Advisor {
        return Vec::new(); // a fixed rule on the input
    }
    let h = config.hidden_size;
    let mut out = Vec::new();
    let mut linear = |name: &str, o: usize, i: usize, bias: bool| {
        out.push((format!("{name}.weight"), vec![o, i]));
        if bias {
            out.push((format!("{name}.bias"), vec![o]));
        }
    };
    let trunk = |linear: &mut dyn FnMut(&str, usize, usize, bool), t: &str| {
        let a = config.attention_size;
        linear(&format!("{t}enc.l0"), h, config.row_width(), true);
        linear(&format!("{t}enc.l1"), h, h, true);
        linear(&format!("{t}att.query"), a, h, false);
        linear(&format!("{t}att.key"), a, h, false);
        linear(&format!("{t}att.value"), a, h, false);
        linear(&format!("{t}att.combine"), h, a, true);
    };
    let attention = config.kind == PolicyKind::Attention;
    let input = if attention {
        trunk(&mut linear, "");
        if config.separate_critic {
            trunk(&mut linear, "critic.");
        }
        h
    } else {
        // The flat observation: every row's features plus its presence.
        config.rows * (config.row_width() + 1)
    };
    for head in ["pi", "v"] {
        linear(&format!("{head}.l0"), h, input, true);
        linear(&format!("{head}.l1"), h, h, true);
        linear(&format!("{head}.out"), if head == "pi" { ACTIONS } else { 1 }, h, true);
    }
    // Last, so that the rest initialises as in a network without it. With attention the head
    // has its own trunk: learning the closures is not to bend the actor's.
    if config.learned_shield {
        if attention {
            trunk(&mut linear, "shield.");
        }
        linear("shield.l0", h, input, true);
        linear("shield.l1", h, h, true);
        linear("shield.out", ACTIONS, h, true);
    }
    out
}

/// The network.
#[derive(Clone)]
pub struct PolicyNet {
    pub config: PolicyConfig,
    pub vars: BTreeMap<String, Var>,
}

impl std::fmt::Debug for PolicyNet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyNet").field("config", &self.config).field("parameters", &self.vars.len()).finish()
    }
}

impl PolicyNet {
    /// PyTorch's default initialisation (uniform in ±1/√fan_in) from a seeded ChaCha8 stream
    /// (candle's CPU generator cannot be seeded); the action head is scaled by 0.01 so that
    /// the first policy is near uniform, and the value head by 1 (as CleanRL's PPO does with
    /// orthogonal init).
    pub fn init(config: &PolicyConfig, seed: u64, device: &Device) -> Result<Self> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut vars = BTreeMap::new();
        let shapes = parameter_shapes(config);
        let fan_in_of = |name: &str| -> usize {
            let layer = name.rsplit_once('.').map_or(name, |(l, _)| l);
            shapes.iter().find(|(n, _)| n == &format!("{layer}.weight")).map_or(1, |(_, s)| s[1])
        };
        for (name, shape) in shapes.clone() {
            let fan_in = fan_in_of(&name);
            let mut bound = 1.0 / (fan_in as f64).sqrt();
            if name.starts_with("pi.out") {
                bound *= 0.01;
            }
            let n: usize = shape.iter().product();
            let data: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..bound) as f32).collect();
            vars.insert(name, Var::from_tensor(&Tensor::from_vec(data, shape, device)?)?);
        }
        Ok(Self { config: config.clone(), vars })
    }

    /// A fixed policy: an MLP of `config` (its kind is set to `mlp`) whose weights are all 0
    /// and whose action bias puts e^−10 of the odds on every action but `action`, so greedy
    /// selection always picks `action` (the reward audit's always-SLOW_DOWN / CRUISE /
    /// SPEED_UP). Its value is 0 everywhere.
    pub fn constant(config: &PolicyConfig, action: usize, device: &Device) -> Result<Self> {
        if action >= ACTIONS {
            return Err(candle_core::Error::Msg(format!("constant policy: action {action} is not 0, 1 or 2")));
        }
        let config = PolicyConfig { kind: PolicyKind::Mlp, ..config.clone() };
        let mut vars = BTreeMap::new();
        for (name, shape) in parameter_shapes(&config) {
            let n: usize = shape.iter().product();
            let mut data = vec![0.0f32; n];
            if name == "pi.out.bias" {
                data[action] = 10.0;
            }
            vars.insert(name, Var::from_tensor(&Tensor::from_vec(data, shape, device)?)?);
        }
        Ok(Self { config, vars })
    }

    /// Sets the action head's bias (`pi.out.bias`), for an untrained policy's starting odds.
    pub fn set_action_bias(&self, bias: [f32; ACTIONS]) -> Result<()> {
        let var = self
            .vars
            .get("pi.out.bias")
            .ok_or_else(|| candle_core::Error::Msg("policy network: no `pi.out.bias`".into()))?;
        var.set(&Tensor::new(&bias, var.device())?)
    }

    /// Trainable parameters in a fixed order.
    pub fn parameters(&self) -> Vec<Var> {
        self.vars.values().cloned().collect()
    }

    fn var(&self, name: &str) -> Result<&Tensor> {
        self.vars
            .get(name)
            .map(|v| v.as_tensor())
            .ok_or_else(|| candle_core::Error::Msg(format!("policy network: no parameter `{name}`")))
    }

    /// x (M, in) → (M, out).
    fn linear(&self, name: &str, x: &Tensor) -> Result<Tensor> {
        let w = self.var(&format!("{name}.weight"))?;
        let y = x.matmul(&w.t()?)?;
        match self.vars.get(&format!("{name}.bias")) {
            Some(b) => y.broadcast_add(b.as_tensor()),
            None => Ok(y),
        }
    }

    fn mlp_head(&self, head: &str, x: &Tensor) -> Result<Tensor> {
        let h = self.linear(&format!("{head}.l0"), x)?.relu()?;
        let h = self.linear(&format!("{head}.l1"), &h)?.relu()?;
        self.linear(&format!("{head}.out"), &h)
    }

    /// The row encoder's output for every row, (B·N, H): the present rows encoded, the absent
    /// ones zero. Absent rows get attention weight exactly 0, so their encoding never reached
    /// the output; encoding only the present ones (about half of the 15 rows in the default
    /// traffic) saves the rest of the trunk's largest products, forward and backward.
    fn encode_present_rows(&self, prefix: &str, batch: &PolicyBatch) -> Result<Tensor> {
        let (b, n, w) = batch.rows.dims3()?;
        let l = |name: &str, x: &Tensor| self.linear(&format!("{prefix}{name}"), x);
        let all = Tensor::zeros((b * n, self.config.hidden_size), batch.rows.dtype(), batch.rows.device())?;
        if batch.present.dim(0)? == 0 {
            return Ok(all);
        }
        let x = batch.rows.reshape((b * n, w))?.index_select(&batch.present, 0)?;
        let e = l("enc.l1", &l("enc.l0", &x)?.relu()?)?.relu()?; // (P, H)
        all.index_add(&batch.present, &e, 0)
    }

    /// The ego-attention trunk whose parameters start with `prefix` ("" for the actor's,
    /// "critic." for a separate critic's): (B, H) features and (B, heads, N) attention.
    fn attention_trunk(&self, prefix: &str, batch: &PolicyBatch) -> Result<(Tensor, Tensor)> {
        let (b, n, _) = batch.rows.dims3()?;
        let hsz = self.config.hidden_size;
        let heads = self.config.attention_heads;
        let dk = self.config.attention_size / heads;
        let l = |name: &str, x: &Tensor| self.linear(&format!("{prefix}{name}"), x);
        let e = self.encode_present_rows(prefix, batch)?; // (B·N, H)
        let ego = e.reshape((b, n, hsz))?.narrow(1, 0, 1)?.reshape((b, hsz))?;
        let q = l("att.query", &ego)?.reshape((b, heads, dk))?;
        let rows = e.reshape((b, n, hsz))?;
        // Only the ego row queries, so the keys and values of all N rows need not be formed:
        // q·(W_k e_j) = (W_kᵀ q)·e_j, and Σ_j a_j W_v e_j = W_v Σ_j a_j e_j (neither projection
        // has a bias). The same function of the same parameters, at a third of the trunk's
        // multiply-adds (the N·H·A key and value projections were ~70 % of them).
        let per_head =
            |name: &str| -> Result<Tensor> { self.var(&format!("{prefix}{name}.weight"))?.reshape((heads, dk, hsz)) };
        let (w_key, w_value) = (per_head("att.key")?, per_head("att.value")?);
        let query_in_rows = q.transpose(0, 1)?.contiguous()?.matmul(&w_key)?; // (heads, B, H)
        // Rows times queries, then the small result transposed: the (B, N, H) rows are never
        // copied into a transposed layout.
        let scores = rows.matmul(&query_in_rows.permute((1, 2, 0))?.contiguous()?)?; // (B, N, heads)
        let scores = (scores.transpose(1, 2)?.contiguous()? / (dk as f64).sqrt())?; // (B, heads, N)
        // Absent rows get −1e9 before the softmax: their weight is exactly 0.
        let bias = ((batch.mask.ones_like()? - &batch.mask)? * -1e9)?.reshape((b, 1, n))?;
        let att = candle_nn::ops::softmax(&scores.broadcast_add(&bias)?, D::Minus1)?; // (B, heads, N)
        let pooled = att.matmul(&rows)?; // (B, heads, H)
        let out = pooled.transpose(0, 1)?.contiguous()?.matmul(&w_value.t()?.contiguous()?)?; // (heads, B, dk)
        let out = out.transpose(0, 1)?.contiguous()?.reshape((b, heads * dk))?;
        let z = (l("att.combine", &out)? + ego)?;
        Ok((z, att))
    }

    /// Logits, values and attention for a batch; actions the batch's shield closes get −1e9
    /// added to their logits, so their probability is exactly 0 after any softmax (and a DQN's
    /// Q-value of them is never the maximum).
    pub fn forward(&self, batch: &PolicyBatch) -> Result<PolicyOutput> {
        let mut out = self.forward_unshielded(batch)?;
        if let Some(open) = &batch.allowed {
            out.logits = (&out.logits + ((open.ones_like()? - open)? * -1e9)?)?;
        }
        Ok(out)
    }

    fn forward_unshielded(&self, batch: &PolicyBatch) -> Result<PolicyOutput> {
        let (b, n, w) = batch.rows.dims3()?;
        let (features, critic_features, shield_features, attention) = match self.config.kind {
            PolicyKind::Attention => {
                let (z, att) = self.attention_trunk("", batch)?;
                let trunk = |on: bool, prefix: &str| -> Result<Option<Tensor>> {
                    on.then(|| Ok(self.attention_trunk(prefix, batch)?.0)).transpose()
                };
                let zv = trunk(self.config.separate_critic, "critic.")?;
                let zs = trunk(self.config.learned_shield, "shield.")?;
                (z, zv, zs, Some(att))
            }
            PolicyKind::Advisor => return self.advisor_veto(batch),
            PolicyKind::Mlp | PolicyKind::Rule => {
                let presence = batch.mask.unsqueeze(2)?;
                let flat = Tensor::cat(&[&presence, &batch.rows], 2)?.reshape((b, n * (w + 1)))?;
                (flat, None, None, None)
            }
        };
        let logits = self.mlp_head("pi", &features)?;
        let value = self.mlp_head("v", critic_features.as_ref().unwrap_or(&features))?.squeeze(1)?;
        let shield_logits = self
            .config
            .learned_shield
            .then(|| self.mlp_head("shield", shield_features.as_ref().unwrap_or(&features)))
            .transpose()?;
        Ok(PolicyOutput { logits, value, attention, shield_logits })
    }

    /// Whether parameter `name` belongs to the critic alone (its head, and its trunk when
    /// separate); the rest is the actor's (or shared).
    pub fn is_critic_parameter(name: &str) -> bool {
        name.starts_with("v.") || name.starts_with("critic.")
    }

    /// The `advisor` kind: logits that put all but e^−30 of the probability on SLOW_DOWN where
    /// the AV row's advised acceleration is below −`advice_brake`, else on SPEED_UP; value 0.
    fn advisor_veto(&self, batch: &PolicyBatch) -> Result<PolicyOutput> {
        let (b, _, _) = batch.rows.dims3()?;
        let c = &self.config;
        let acc = batch.rows.narrow(1, 0, 1)?.narrow(2, c.advice_column(), 1)?.reshape(b)?;
        let threshold = (-c.advice_brake / c.advice_acceleration_scale) as f32;
        let brake: Vec<f32> = acc.to_vec1::<f32>()?.iter().map(|&a| f32::from(u8::from(a < threshold))).collect();
        let logits: Vec<f32> = brake.iter().flat_map(|&k| [30.0 * k - 30.0, -30.0, -30.0 * k]).collect();
        Ok(PolicyOutput {
            logits: Tensor::from_vec(logits, (b, ACTIONS), batch.rows.device())?,
            value: Tensor::zeros(b, candle_core::DType::F32, batch.rows.device())?,
            attention: None,
            shield_logits: None,
        })
    }

    /// Log-probabilities of `actions` (B,) u32, the entropy of each distribution and the values.
    pub fn evaluate(&self, batch: &PolicyBatch, actions: &Tensor) -> Result<(Tensor, Tensor, Tensor)> {
        let e = self.evaluation(batch, actions)?;
        Ok((e.log_prob, e.entropy, e.value))
    }

    /// Everything an update rule reads of one batch, `actions` (B,) u32 being those taken.
    pub fn evaluation(&self, batch: &PolicyBatch, actions: &Tensor) -> Result<Evaluation> {
        let out = self.forward(batch)?;
        let log_probs = candle_nn::ops::log_softmax(&out.logits, D::Minus1)?;
        let log_prob = log_probs.gather(&actions.unsqueeze(1)?, 1)?.squeeze(1)?;
        let entropy = (log_probs.exp()? * &log_probs)?.sum(1)?.neg()?;
        Ok(Evaluation { log_prob, entropy, value: out.value, log_probs, shield_logits: out.shield_logits })
    }

    /// The number of scalars in the network.
    pub fn parameter_count(&self) -> usize {
        self.vars.values().map(|v| v.elem_count()).sum()
    }

    /// A detached copy (for target networks and behaviour snapshots).
    pub fn detached_copy(&self) -> Result<Self> {
        let mut vars = BTreeMap::new();
        for (k, v) in &self.vars {
            vars.insert(k.clone(), Var::from_tensor(&v.as_tensor().copy()?.detach())?);
        }
        Ok(Self { config: self.config.clone(), vars })
    }
}

/// The actions a shield head's logits leave open: those it gives odds of at least
/// `open_probability` of being open, and SLOW_DOWN always (as the shield itself never closes
/// it).
pub fn learned_open(shield_logits: &[f32], open_probability: f64) -> [bool; ACTIONS] {
    let threshold = (open_probability / (1.0 - open_probability)).ln();
    let mut open = [false; ACTIONS];
    for (k, o) in open.iter_mut().enumerate() {
        *o = k == 0 || shield_logits.get(k).is_some_and(|&l| f64::from(l) >= threshold);
    }
    open
}

/// Closes, in one row of action `logits`, what the shield head's `shield_logits` predict the
/// shield would ([`learned_open`]): a closed action's logit falls by 10^9, so its probability
/// is exactly 0. Returns the open actions.
pub fn close_by_head(logits: &mut [f32], shield_logits: &[f32], open_probability: f64) -> [bool; ACTIONS] {
    let open = learned_open(shield_logits, open_probability);
    for (l, o) in logits.iter_mut().zip(open) {
        if !o {
            *l -= 1e9;
        }
    }
    open
}

/// Softmax probabilities of one row of logits, in f64 for sampling.
pub fn probabilities(logits: &[f32]) -> [f64; ACTIONS] {
    let m = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let e: Vec<f64> = logits.iter().map(|l| f64::from(l - m).exp()).collect();
    let s: f64 = e.iter().sum();
    let mut p = [0.0; ACTIONS];
    for (k, x) in e.iter().enumerate().take(ACTIONS) {
        p[k] = x / s;
    }
    p
}

/// Samples an action index from `p` with one uniform draw.
pub fn sample(p: &[f64; ACTIONS], rng: &mut impl Rng) -> usize {
    let u: f64 = rng.random();
    let mut acc = 0.0;
    for (k, x) in p.iter().enumerate() {
        acc += x;
        if u < acc {
            return k;
        }
    }
    ACTIONS - 1
}

/// The most probable action (lowest index on ties).
pub fn greedy(p: &[f64; ACTIONS]) -> usize {
    let mut best = 0;
    for k in 1..ACTIONS {
        if p[k] > p[best] {
            best = k;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::config::PriorsKind;

    #[test]
    fn the_action_bias_sets_the_untrained_odds_and_a_constant_policy_has_one_action() {
        let config = PolicyConfig { priors: PriorsKind::None, advisor: false, rows: 3, ..Default::default() };
        let net = PolicyNet::init(&config, 1, &Device::Cpu).unwrap();
        net.set_action_bias([0.0, 2.0, 0.0]).unwrap();
        let input = crate::policy::PolicyInput {
            features: vec![0.1; 3 * config.row_width()],
            mask: vec![1.0, 1.0, 0.0],
            rows_without_prior: 0,
            allowed: None,
        };
        let batch = PolicyBatch::new(&config, &[&input], &Device::Cpu).unwrap();
        let logits: Vec<Vec<f32>> = net.forward(&batch).unwrap().logits.to_vec2().unwrap();
        let p = probabilities(&logits[0]);
        // The action head starts at 0.01 of PyTorch's scale, so the bias all but sets the odds.
        let want = 2f64.exp() / (2.0 + 2f64.exp());
        assert!((p[1] - want).abs() < 0.02, "{p:?} vs {want}");
        let fixed = PolicyNet::constant(&config, 2, &Device::Cpu).unwrap();
        let logits: Vec<Vec<f32>> = fixed.forward(&batch).unwrap().logits.to_vec2().unwrap();
        assert_eq!(greedy(&probabilities(&logits[0])), 2);
        assert!(PolicyNet::constant(&config, 3, &Device::Cpu).is_err());
    }

    /// The ego-attention trunk as first written: keys and values of every row, then the ego
    /// row's query against them.
    fn trunk_with_every_key_and_value(net: &PolicyNet, batch: &PolicyBatch) -> (Tensor, Tensor) {
        let (b, n, w) = batch.rows.dims3().unwrap();
        let c = &net.config;
        let (hsz, heads) = (c.hidden_size, c.attention_heads);
        let dk = c.attention_size / heads;
        let l = |name: &str, x: &Tensor| net.linear(name, x).unwrap();
        let e = l("enc.l1", &l("enc.l0", &batch.rows.reshape((b * n, w)).unwrap()).relu().unwrap()).relu().unwrap();
        let ego = e.reshape((b, n, hsz)).unwrap().narrow(1, 0, 1).unwrap().reshape((b, hsz)).unwrap();
        let q = l("att.query", &ego).reshape((b, heads, 1, dk)).unwrap();
        let split = |t: Tensor| t.reshape((b, n, heads, dk)).unwrap().transpose(1, 2).unwrap().contiguous().unwrap();
        let (k, v) = (split(l("att.key", &e)), split(l("att.value", &e)));
        let scores = (q.matmul(&k.t().unwrap().contiguous().unwrap()).unwrap() / (dk as f64).sqrt()).unwrap();
        let bias =
            ((batch.mask.ones_like().unwrap() - &batch.mask).unwrap() * -1e9).unwrap().reshape((b, 1, 1, n)).unwrap();
        let att = candle_nn::ops::softmax(&scores.broadcast_add(&bias).unwrap(), D::Minus1).unwrap();
        let out = att.matmul(&v).unwrap().reshape((b, heads * dk)).unwrap();
        ((l("att.combine", &out) + ego).unwrap(), att.reshape((b, heads, n)).unwrap())
    }

    #[test]
    fn the_ego_attention_trunk_equals_its_every_key_and_value_form_in_value_and_gradient() {
        let config = PolicyConfig { priors: PriorsKind::None, advisor: false, rows: 5, ..Default::default() };
        let net = PolicyNet::init(&config, 7, &Device::Cpu).unwrap();
        let width = config.row_width();
        let inputs: Vec<crate::policy::PolicyInput> = (0..4)
            .map(|k| crate::policy::PolicyInput {
                features: (0..5 * width).map(|j| ((j * 37 + k * 11) % 17) as f32 / 8.0 - 1.0).collect(),
                mask: (0..5).map(|j| f32::from(u8::from(j <= k + 1))).collect(),
                rows_without_prior: 0,
                allowed: None,
            })
            .collect();
        let refs: Vec<&crate::policy::PolicyInput> = inputs.iter().collect();
        let batch = PolicyBatch::new(&config, &refs, &Device::Cpu).unwrap();
        let (z, att) = net.attention_trunk("", &batch).unwrap();
        let (z_ref, att_ref) = trunk_with_every_key_and_value(&net, &batch);
        let largest = |a: &Tensor, b: &Tensor| -> f32 {
            (a - b).unwrap().abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar().unwrap()
        };
        assert!(largest(&z, &z_ref) < 1e-5, "features differ by {}", largest(&z, &z_ref));
        assert!(largest(&att, &att_ref) < 1e-6, "attention differs by {}", largest(&att, &att_ref));
        // The last row is present in the fourth input only; elsewhere it weighs exactly nothing.
        let absent: f32 = att.narrow(0, 0, 3).unwrap().narrow(2, 4, 1).unwrap().sum_all().unwrap().to_scalar().unwrap();
        assert_eq!(absent, 0.0);
        // The same gradients for every parameter of the trunk.
        let loss = |t: &Tensor| (t * t).unwrap().sum_all().unwrap();
        let (g, g_ref) = (loss(&z).backward().unwrap(), loss(&z_ref).backward().unwrap());
        for name in ["enc.l0.weight", "enc.l1.weight", "att.query.weight", "att.key.weight", "att.value.weight"] {
            let v = net.vars.get(name).unwrap().as_tensor();
            let (a, b) = (g.get(v).unwrap(), g_ref.get(v).unwrap());
            let scale: f32 = b.abs().unwrap().flatten_all().unwrap().max(0).unwrap().to_scalar().unwrap();
            assert!(
                largest(a, b) <= 1e-4 * scale.max(1.0),
                "{name}: gradients differ by {} (scale {scale})",
                largest(a, b)
            );
        }
    }
}
