//! The DPL variational autoencoder (paper §V-B): per-step embedding → GRU encoder → FC →
//! FC_μ, FC_σ; z = μ + εσ; z repeated over the δ steps → GRU decoder → FC → FC → positions.
//!
//! Departures from the paper, with the reason:
//! - FC_σ predicts log σ² (σ = exp(½·log σ²)): σ stays positive without clamping, and the KL
//!   term takes the usual closed form.
//! - The encoder's FC reads the last layer's state after the last *valid* position rather
//!   than all δ outputs, so windows with fewer than 20 valid positions need no padding
//!   convention.
//! - The decoder reads z at every step (the paper reshapes z into an m × δ matrix, which
//!   would make the latent δ times larger than the prior fed to the policy); with
//!   `model.decoder_input: latent_and_first_velocity` it also reads the window's first
//!   displacement (a try: the latent need not encode the initial speed), and with
//!   `latent_first_velocity_and_gap_ahead` each step's gap ahead too (a try: a decoder told
//!   the traffic leaves the latent the HV's answer to it).
//! - With `model.decoder_output: positions_and_gap_ahead` the decoder's last FC also outputs
//!   each step's gap ahead, and the loss adds its squared error (a try: the latent must carry
//!   the headway the HV keeps, which tells the styles apart most).
//! - With `model.decoder_output: positions_and_future` the decoder runs 10 steps more and
//!   predicts the HV's next 2 s (from its next window in the data set), and the loss adds
//!   their squared error (a try: the latent must carry where the HV goes, its intention).

use crate::config::{DecoderInput, DecoderOutput, EncoderInput, FUTURE_LEN, ModelConfig, WINDOW_LEN};
use crate::fused_gru::{gru_sequence_prepared, prepare};
use crate::gru::{GruImpl, GruInput, GruLayer};
use crate::gru_kernel::Prepared;
use crate::weights::Weights;
use crate::window::WindowBatch;
use candle_core::{D, Result, Tensor};

/// The model: its config and its weights.
#[derive(Clone)]
pub struct DplModel {
    pub config: ModelConfig,
    pub weights: Weights,
}

/// Encoder output for a batch.
pub struct Encoded {
    /// (B, m)
    pub mu: Tensor,
    /// log σ², (B, m)
    pub logvar: Tensor,
}

impl Encoded {
    /// σ = exp(½ log σ²), (B, m).
    pub fn sigma(&self) -> Result<Tensor> {
        (&self.logvar * 0.5)?.exp()
    }
}

/// The encoder's GRU layers [`prepare`]d once, for a model whose weights no longer change
/// (inference: [`crate::encoder::DplEncoder`]); it gives the same results to the bit.
pub struct PreparedEncoder {
    layers: Vec<Prepared>,
}

/// Loss terms of a batch (scalars).
pub struct Loss {
    /// Reconstruction + gap reconstruction + `future_weight` · future prediction + β·KL.
    pub total: Tensor,
    /// Mean squared error per valid position coordinate, in `position_scale` units².
    pub reconstruction: Tensor,
    /// Mean squared error of the gap ahead per valid step, in `position_scale` units²; zero
    /// unless the decoder reconstructs it ([`DecoderOutput::PositionsAndGapAhead`]).
    pub gap_reconstruction: Tensor,
    /// Mean squared error per known future position coordinate, in `position_scale` units²;
    /// zero unless the decoder predicts the future ([`DecoderOutput::PositionsAndFuture`]).
    pub future_prediction: Tensor,
    /// KL(q(z|x) ‖ N(0, I)) per window, summed over the latent entries.
    pub kl: Tensor,
}

impl DplModel {
    pub fn new(config: ModelConfig, weights: Weights) -> Self {
        DplModel { config, weights }
    }

    fn linear(&self, name: &str, x: &Tensor) -> Result<Tensor> {
        // x 2-D and contiguous: candle 0.11's Linear gives wrong numbers on non-contiguous 3-D
        // views (upstream huggingface/candle#3744).
        let w = self.weights.get(&format!("{name}.weight"));
        let b = self.weights.get(&format!("{name}.bias"));
        x.contiguous()?.matmul(&w.t()?)?.broadcast_add(b)
    }

    fn gru(&self, part: &str, layer: usize) -> GruLayer<'_> {
        let p = |t: &str| self.weights.get(&format!("{part}.gru{layer}.{t}"));
        GruLayer { w_ih: p("w_ih"), w_hh: p("w_hh"), b_ih: p("b_ih"), b_hh: p("b_hh") }
    }

    /// The encoder's GRU layers prepared for [`Self::encode_prepared`]: valid while the
    /// weights keep their current values.
    pub fn prepare_encoder(&self) -> Result<PreparedEncoder> {
        let layers = (0..self.config.gru_layers).map(|l| prepare(&self.gru("enc", l))).collect::<Result<_>>()?;
        Ok(PreparedEncoder { layers })
    }

    /// μ and log σ² of every window of the batch.
    pub fn encode(&self, batch: &WindowBatch) -> Result<Encoded> {
        self.encode_prepared(batch, None)
    }

    /// [`Self::encode`] with the encoder's GRU layers prepared by [`Self::prepare_encoder`]
    /// from the current weights (used with the fused GRU, in inference).
    pub fn encode_prepared(&self, batch: &WindowBatch, prepared: Option<&PreparedEncoder>) -> Result<Encoded> {
        let (b, t) = (batch.inputs.dim(0)?, batch.inputs.dim(1)?);
        // Time-major rows from here on, (T·B, ·): each GRU step is one contiguous block.
        let per_step = match (self.config.encoder_input, &batch.gaps) {
            (EncoderInput::PositionsAndGapAhead, Some(gaps)) => Tensor::cat(&[&batch.inputs, gaps], 2)?,
            (EncoderInput::PositionsAndGapAhead, None) => candle_core::bail!("the encoder reads gaps the batch lacks"),
            (EncoderInput::Positions, _) => batch.inputs.clone(),
        };
        let width = per_step.dim(2)?;
        let flat = per_step.transpose(0, 1)?.contiguous()?.reshape((t * b, width))?;
        let mut rows = self.linear("enc.embed", &flat)?.relu()?;
        for l in 0..self.config.gru_layers {
            // No per-step mask: states after a window's last valid step are computed but
            // never read (each layer only feeds later steps and the layer above).
            let input = GruInput::Rows { input: &rows, steps: t };
            rows = match (self.config.gru, prepared) {
                (GruImpl::Fused, Some(p)) => {
                    gru_sequence_prepared(&self.gru("enc", l), Some(&p.layers[l]), &input, None, None)?
                }
                (how, _) => self.gru("enc", l).run_with(how, input, None)?,
            };
        }
        // The last layer's state at each window's last valid step, (B, H).
        let last = batch.last_valid.t()?.contiguous()?.unsqueeze(2)?; // (T, B, 1)
        let h = rows.reshape((t, b, self.config.hidden_size))?.broadcast_mul(&last)?.sum(0)?;
        let features = self.linear("enc.fc", &h)?.relu()?;
        Ok(Encoded { mu: self.linear("enc.fc_mu", &features)?, logvar: self.linear("enc.fc_logvar", &features)? })
    }

    /// What the decoder reads: z (B, m), with `model.decoder_input` also the batch's first
    /// displacements (B, 2) beside it — one row per window, read at every step — or, with
    /// [`DecoderInput::LatentFirstVelocityAndGapAhead`], each step's row of z, the first
    /// displacement and that step's scaled gap ahead, time-major (S·B, m + 3) for the
    /// decoder's S steps.
    pub fn decoder_input(&self, z: &Tensor, batch: &WindowBatch) -> Result<Tensor> {
        match self.config.decoder_input {
            DecoderInput::Latent => Ok(z.clone()),
            DecoderInput::LatentAndFirstVelocity => Tensor::cat(&[z, &first_displacement(batch)?], 1),
            DecoderInput::LatentFirstVelocityAndGapAhead => {
                let Some(gaps) = &batch.gaps else { candle_core::bail!("the decoder reads gaps the batch lacks") };
                let constant = Tensor::cat(&[z, &first_displacement(batch)?], 1)?;
                let (b, width) = constant.dims2()?;
                let steps = self.config.decoder_output.steps();
                let mut per_step = gaps.clone(); // (B, δ, 1)
                if steps > WINDOW_LEN {
                    // Past the window the gap is unknown: the last valid one is held.
                    let last = (gaps.squeeze(2)? * &batch.last_valid)?.sum_keepdim(1)?; // (B, 1)
                    let held = last.unsqueeze(2)?.broadcast_as((b, steps - WINDOW_LEN, 1))?.contiguous()?;
                    per_step = Tensor::cat(&[&per_step, &held], 1)?;
                }
                let repeated = constant.unsqueeze(1)?.broadcast_as((b, steps, width))?.contiguous()?;
                let rows = Tensor::cat(&[&repeated, &per_step], 2)?; // (B, S, m + 3)
                rows.transpose(0, 1)?.contiguous()?.reshape((steps * b, width + 1))
            }
        }
    }

    /// Reconstructed normalised positions (B, δ, 2) — and, with
    /// [`DecoderOutput::PositionsAndGapAhead`], the scaled gap ahead as a third column
    /// (B, δ, 3), and with [`DecoderOutput::PositionsAndFuture`] the future positions after
    /// the window's (B, δ + F, 2) — from the decoder's input (B, m + extra):
    /// [`Self::decoder_input`].
    pub fn decode(&self, input: &Tensor) -> Result<Tensor> {
        let how = self.config.gru;
        let steps = self.config.decoder_output.steps();
        let (b, first) = if self.config.decoder_input.per_step() {
            (input.dim(0)? / steps, GruInput::Rows { input, steps })
        } else {
            (input.dim(0)?, GruInput::Constant { input, steps })
        };
        let mut rows = self.gru("dec", 0).run_with(how, first, None)?;
        for l in 1..self.config.gru_layers {
            rows = self.gru("dec", l).run_with(how, GruInput::Rows { input: &rows, steps }, None)?;
        }
        // Rows (T·B, H) → outputs (T, B, width) → (B, T, width).
        let hidden = self.linear("dec.fc1", &rows)?.relu()?;
        let width = self.config.decoder_output.width();
        self.linear("dec.fc2", &hidden)?.reshape((steps, b, width))?.transpose(0, 1)?.contiguous()
    }

    /// The loss of a batch with noise ε (B, m); ε = 0 evaluates at z = μ.
    pub fn loss(&self, batch: &WindowBatch, eps: &Tensor, kl_weight: f64) -> Result<Loss> {
        let enc = self.encode(batch)?;
        let z = (&enc.mu + (eps * enc.sigma()?)?)?;
        let out = self.decode(&self.decoder_input(&z, batch)?)?;
        let positions = out.narrow(1, 0, WINDOW_LEN)?.narrow(2, 0, 2)?;
        let sq = (positions - &batch.inputs)?.sqr()?.sum(D::Minus1)?; // (B, T)
        let valid = batch.mask.sum_all()?.maximum(1.0)?;
        let reconstruction = ((sq * &batch.mask)?.sum_all()? / (&valid * 2.0)?)?;
        let gap_reconstruction = match (self.config.decoder_output, &batch.gaps) {
            (DecoderOutput::Positions | DecoderOutput::PositionsAndFuture, _) => reconstruction.zeros_like()?,
            (DecoderOutput::PositionsAndGapAhead, Some(gaps)) => {
                let sq = (out.narrow(2, 2, 1)? - gaps)?.sqr()?.squeeze(2)?; // (B, T)
                ((sq * &batch.mask)?.sum_all()? / &valid)?
            }
            (DecoderOutput::PositionsAndGapAhead, None) => {
                candle_core::bail!("the decoder reconstructs gaps the batch lacks")
            }
        };
        let future_prediction = match (self.config.decoder_output, &batch.future) {
            (DecoderOutput::PositionsAndFuture, Some((targets, mask))) => {
                let predicted = out.narrow(1, WINDOW_LEN, FUTURE_LEN)?;
                let sq = (predicted - targets)?.sqr()?.sum(D::Minus1)?; // (B, F)
                let known = mask.sum_all()?.maximum(1.0)?;
                ((sq * mask)?.sum_all()? / (known * 2.0)?)?
            }
            (DecoderOutput::PositionsAndFuture, None) => {
                candle_core::bail!("the decoder predicts a future the batch lacks")
            }
            _ => reconstruction.zeros_like()?,
        };
        // KL = ½ Σ (μ² + σ² − 1 − log σ²), averaged over the batch.
        let kl_terms = ((enc.mu.sqr()? + enc.logvar.exp()?)? - 1.0)?;
        let kl = ((kl_terms - &enc.logvar)?.sum(D::Minus1)? * 0.5)?.mean_all()?;
        let weighted_future = (&future_prediction * self.config.future_weight)?;
        let total = (((&reconstruction + &gap_reconstruction)? + weighted_future)? + (&kl * kl_weight)?)?;
        Ok(Loss { total, reconstruction, gap_reconstruction, future_prediction, kl })
    }
}

/// Each window's first displacement, its second normalised position less its first (B, 2):
/// zero unless the second position is valid.
fn first_displacement(batch: &WindowBatch) -> Result<Tensor> {
    let first = batch.inputs.narrow(1, 0, 1)?.squeeze(1)?;
    let second = batch.inputs.narrow(1, 1, 1)?.squeeze(1)?;
    let valid = batch.mask.narrow(1, 1, 1)?;
    (second - first)?.broadcast_mul(&valid)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::weights::parameter_shapes;
    use crate::window::Window;
    use candle_core::Device;

    fn tiny() -> ModelConfig {
        ModelConfig { embedding_size: 8, hidden_size: 12, latent_size: 3, ..ModelConfig::default() }
    }

    fn windows(n: usize) -> Vec<Window> {
        (0..n)
            .map(|i| {
                let mut w = Window::new([[0.0; 2]; WINDOW_LEN], (5 + i % 16) as u8);
                for t in 0..w.valid as usize {
                    w.positions[t] = [t as f32 * (1.0 + i as f32 * 0.1), (i % 3) as f32 * t as f32 * 0.2];
                }
                w
            })
            .collect()
    }

    #[test]
    fn paper_preset_has_the_paper_shapes() {
        let cfg = ModelConfig::paper();
        let shapes: std::collections::HashMap<_, _> = parameter_shapes(&cfg).into_iter().collect();
        assert_eq!(shapes["enc.embed.weight"], vec![128, 2]);
        assert_eq!(shapes["enc.gru0.w_ih"], vec![768, 128]);
        assert_eq!(shapes["enc.gru1.w_hh"], vec![768, 256]);
        assert_eq!(shapes["dec.gru0.w_ih"], vec![768, cfg.latent_size]);
        assert_eq!(shapes["dec.fc2.weight"], vec![2, 256]);
        assert!(!shapes.contains_key("enc.gru2.w_ih"));
        let model = DplModel::new(cfg.clone(), Weights::init(&cfg, 1, &Device::Cpu).unwrap());
        let batch = WindowBatch::new(&windows(3), &cfg, &Device::Cpu).unwrap();
        let enc = model.encode(&batch).unwrap();
        assert_eq!(enc.mu.dims(), &[3, cfg.latent_size]);
        assert_eq!(model.decode(&model.decoder_input(&enc.mu, &batch).unwrap()).unwrap().dims(), &[3, WINDOW_LEN, 2]);
    }

    #[test]
    fn the_decoder_can_read_the_first_velocity_beside_z() {
        let cfg = ModelConfig { decoder_input: DecoderInput::LatentAndFirstVelocity, ..tiny() };
        let shapes: std::collections::HashMap<_, _> = parameter_shapes(&cfg).into_iter().collect();
        assert_eq!(shapes["dec.gru0.w_ih"], vec![3 * 12, 3 + 2]);
        assert_eq!(shapes["enc.gru0.w_ih"], vec![3 * 12, 8], "the encoder is unchanged");
        let model = DplModel::new(cfg.clone(), Weights::init(&cfg, 5, &Device::Cpu).unwrap());
        let mut ws = windows(3);
        ws[2].valid = 1; // no second position: no velocity
        let batch = WindowBatch::new(&ws, &cfg, &Device::Cpu).unwrap();
        let z = Tensor::ones((3, 3), candle_core::DType::F32, &Device::Cpu).unwrap();
        let input: Vec<Vec<f32>> = model.decoder_input(&z, &batch).unwrap().to_vec2().unwrap();
        for (w, row) in ws.iter().zip(&input) {
            assert_eq!(&row[..3], &[1.0; 3], "z first");
            let n = w.normalised(&cfg);
            let expected = if w.valid >= 2 { [n[1][0] - n[0][0], n[1][1] - n[0][1]] } else { [0.0, 0.0] };
            assert_eq!(&row[3..], &expected, "the first displacement of {w:?}");
        }
        assert!(input[0][3] > 0.0, "first_pose: the first displacement points along +x");
        // It trains: the loss has a gradient for the decoder's input weights.
        let eps = Tensor::zeros((3, 3), candle_core::DType::F32, &Device::Cpu).unwrap();
        let loss = model.loss(&batch, &eps, 1e-3).unwrap();
        let grads = loss.total.backward().unwrap();
        let g = grads.get(model.weights.get("dec.gru0.w_ih")).unwrap();
        assert_eq!(g.dims(), &[36, 5]);
        assert!(g.abs().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap() > 0.0);
        // A latent-only model's weights do not fit this config.
        let plain = ModelConfig { decoder_input: DecoderInput::Latent, ..cfg };
        assert_ne!(parameter_shapes(&plain), parameter_shapes(&model.config));
    }

    #[test]
    fn the_decoder_can_read_each_steps_gap_ahead_beside_z_and_the_first_velocity() {
        let positions_only = ModelConfig { decoder_input: DecoderInput::LatentFirstVelocityAndGapAhead, ..tiny() };
        for cfg in [
            positions_only.clone(),
            ModelConfig { decoder_output: DecoderOutput::PositionsAndFuture, ..positions_only.clone() },
        ] {
            let steps = cfg.decoder_output.steps();
            let shapes: std::collections::HashMap<_, _> = parameter_shapes(&cfg).into_iter().collect();
            assert_eq!(shapes["dec.gru0.w_ih"], vec![3 * 12, 3 + 3]);
            assert_eq!(shapes["enc.embed.weight"], vec![8, 2], "the encoder is unchanged");
            let model = DplModel::new(cfg.clone(), Weights::init(&cfg, 5, &Device::Cpu).unwrap());
            let mut ws = windows(3);
            for (i, w) in ws.iter_mut().enumerate() {
                for t in 0..w.valid as usize {
                    w.gaps[t] = 5.0 + t as f32 + 10.0 * i as f32;
                }
            }
            let batch = WindowBatch::new(&ws, &cfg, &Device::Cpu).unwrap();
            assert!(batch.gaps.is_some(), "a decoder that reads gaps makes the batch carry them");
            let z = Tensor::ones((3, 3), candle_core::DType::F32, &Device::Cpu).unwrap();
            let rows: Vec<Vec<f32>> = model.decoder_input(&z, &batch).unwrap().to_vec2().unwrap();
            assert_eq!(rows.len(), steps * 3, "time-major: one row per step and window");
            let plain = ModelConfig { decoder_input: DecoderInput::LatentAndFirstVelocity, ..cfg.clone() };
            let plain_model = DplModel::new(plain.clone(), Weights::init(&plain, 5, &Device::Cpu).unwrap());
            let constant: Vec<Vec<f32>> = plain_model.decoder_input(&z, &batch).unwrap().to_vec2().unwrap();
            for (b, w) in ws.iter().enumerate() {
                let last = w.valid as usize - 1;
                for t in 0..steps {
                    let row = &rows[t * 3 + b];
                    assert_eq!(&row[..5], &constant[b][..], "z and the first displacement at every step");
                    let expected = match t {
                        t if t <= last => w.gaps[t] / 10.0,
                        t if t < WINDOW_LEN => 0.0,
                        _ => w.gaps[last] / 10.0, // held past the window
                    };
                    assert!((row[5] - expected).abs() < 1e-6, "window {b} step {t}: {} vs {expected}", row[5]);
                }
            }
            // The decoder reads it: another gap moves the output; the shape is as without it.
            let out = model.decode(&model.decoder_input(&z, &batch).unwrap()).unwrap();
            assert_eq!(out.dims(), &[3, steps, 2]);
            let mut near = ws.clone();
            near[1].gaps[0] = 1.0;
            let near_batch = WindowBatch::new(&near, &cfg, &Device::Cpu).unwrap();
            let moved = model.decode(&model.decoder_input(&z, &near_batch).unwrap()).unwrap().to_vec3::<f32>().unwrap();
            let out = out.to_vec3::<f32>().unwrap();
            // The op-by-op GRU reads the per-step rows alike.
            let reference =
                DplModel::new(ModelConfig { gru: GruImpl::Reference, ..cfg.clone() }, model.weights.clone());
            let by_ops =
                reference.decode(&reference.decoder_input(&z, &batch).unwrap()).unwrap().to_vec3::<f32>().unwrap();
            let worst = by_ops
                .iter()
                .flatten()
                .flatten()
                .zip(out.iter().flatten().flatten())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max);
            assert!(worst < 1e-5, "fused and reference decoders differ by {worst}");
            assert_ne!(moved[1], out[1]);
            assert_eq!((&moved[0], &moved[2]), (&out[0], &out[2]), "only window 1's output moves");
            // It trains: the decoder's gap column gets a gradient.
            let eps = Tensor::zeros((3, 3), candle_core::DType::F32, &Device::Cpu).unwrap();
            let grads = model.loss(&batch, &eps, 1e-3).unwrap().total.backward().unwrap();
            let g = grads.get(model.weights.get("dec.gru0.w_ih")).unwrap().narrow(1, 5, 1).unwrap();
            assert!(g.abs().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap() > 0.0);
        }
    }

    #[test]
    fn the_encoder_can_read_the_gap_ahead_beside_the_position() {
        let cfg = ModelConfig { encoder_input: crate::config::EncoderInput::PositionsAndGapAhead, ..tiny() };
        let shapes: std::collections::HashMap<_, _> = parameter_shapes(&cfg).into_iter().collect();
        assert_eq!(shapes["enc.embed.weight"], vec![8, 3]);
        assert_eq!(shapes["dec.fc2.weight"], vec![2, 12], "it still reconstructs positions only");
        let model = DplModel::new(cfg.clone(), Weights::init(&cfg, 5, &Device::Cpu).unwrap());
        let mu = |ws: &[Window], cfg: &ModelConfig, model: &DplModel| -> Vec<Vec<f32>> {
            model.encode(&WindowBatch::new(ws, cfg, &Device::Cpu).unwrap()).unwrap().mu.to_vec2().unwrap()
        };
        let ws = windows(3);
        let clean = mu(&ws, &cfg, &model);
        // A leader 8 m ahead at the first valid step of window 0 moves its μ, and only its μ.
        let mut near = ws.clone();
        near[0].gaps[0] = 8.0;
        let moved = mu(&near, &cfg, &model);
        assert_ne!(moved[0], clean[0]);
        assert_eq!(&moved[1..], &clean[1..]);
        // A gap after the last valid step is not read.
        let mut late = ws.clone();
        let after = late[1].valid as usize;
        late[1].gaps[after] = 1.0;
        assert_eq!(mu(&late, &cfg, &model), clean);
        // A positions-only model ignores the gaps altogether.
        let plain = tiny();
        let plain_model = DplModel::new(plain.clone(), Weights::init(&plain, 5, &Device::Cpu).unwrap());
        assert_eq!(mu(&near, &plain, &plain_model), mu(&ws, &plain, &plain_model));
        // It trains: the embedding's gap column gets a gradient.
        let batch = WindowBatch::new(&near, &cfg, &Device::Cpu).unwrap();
        let eps = Tensor::zeros((3, 3), candle_core::DType::F32, &Device::Cpu).unwrap();
        let grads = model.loss(&batch, &eps, 1e-3).unwrap().total.backward().unwrap();
        let g = grads.get(model.weights.get("enc.embed.weight")).unwrap().narrow(1, 2, 1).unwrap();
        assert!(g.abs().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap() > 0.0);
    }

    /// The loss at z = μ of `ws` as one batch, and the decoder's output there.
    fn loss_and_decoded(model: &DplModel, ws: &[Window]) -> (WindowBatch, Tensor, Loss, Vec<Vec<Vec<f32>>>) {
        let batch = WindowBatch::new(ws, &model.config, &Device::Cpu).unwrap();
        let eps = Tensor::zeros((ws.len(), model.config.latent_size), candle_core::DType::F32, &Device::Cpu).unwrap();
        let loss = model.loss(&batch, &eps, 1e-3).unwrap();
        let enc = model.encode(&batch).unwrap();
        let out = model.decode(&model.decoder_input(&enc.mu, &batch).unwrap()).unwrap().to_vec3().unwrap();
        (batch, eps, loss, out)
    }

    /// Checks that `term` (one of `loss`'s extra terms) equals `by_hand` and that the total is
    /// reconstruction + term + 10⁻³·KL; returns the term and that total.
    fn check_extra_term(loss: &Loss, term: &Tensor, by_hand: f64) -> (f64, f64) {
        let value = |t: &Tensor| t.to_scalar::<f32>().unwrap() as f64;
        let got = value(term);
        assert!((got - by_hand).abs() < 1e-5 * by_hand, "{got} vs {by_hand}");
        let parts = value(&loss.reconstruction) + got + 1e-3 * value(&loss.kl);
        assert!((value(&loss.total) - parts).abs() < 1e-5 * parts);
        (got, parts)
    }

    #[test]
    fn the_decoder_can_reconstruct_the_gap_ahead_beside_the_position() {
        // Positions-only encoder: the decoder's gap target alone makes the batch carry gaps.
        let cfg = ModelConfig { decoder_output: DecoderOutput::PositionsAndGapAhead, ..tiny() };
        let shapes: std::collections::HashMap<_, _> = parameter_shapes(&cfg).into_iter().collect();
        assert_eq!(shapes["dec.fc2.weight"], vec![3, 12]);
        assert_eq!(shapes["enc.embed.weight"], vec![8, 2], "the encoder is unchanged");
        let model = DplModel::new(cfg.clone(), Weights::init(&cfg, 5, &Device::Cpu).unwrap());
        let mut ws = windows(3);
        for (i, w) in ws.iter_mut().enumerate() {
            for t in 0..WINDOW_LEN {
                w.gaps[t] = 5.0 + i as f32 + t as f32;
            }
        }
        let (batch, eps, loss, out) = loss_and_decoded(&model, &ws);
        let enc = model.encode(&batch).unwrap();
        // The gap term, by hand: the decoder's third column against gap / position_scale at
        // the valid steps only.
        let (mut sum, mut n) = (0.0f64, 0.0f64);
        for (w, rows) in ws.iter().zip(&out) {
            for (row, gap) in rows.iter().zip(&w.gaps).take(w.valid as usize) {
                sum += (row[2] as f64 - *gap as f64 / cfg.position_scale).powi(2);
                n += 1.0;
            }
        }
        check_extra_term(&loss, &loss.gap_reconstruction, sum / n);
        // A gap after the last valid step changes nothing.
        let mut late = ws.clone();
        let after = late[0].valid as usize;
        late[0].gaps[after] = 100.0;
        let late_loss = model.loss(&WindowBatch::new(&late, &cfg, &Device::Cpu).unwrap(), &eps, 1e-3).unwrap();
        assert_eq!(late_loss.total.to_scalar::<f32>().unwrap(), loss.total.to_scalar::<f32>().unwrap());
        // ...and the encoder does not read the gaps: μ is the same without them.
        let mut none = ws.clone();
        none.iter_mut().for_each(|w| w.gaps = [0.0; WINDOW_LEN]);
        let mu_none: Vec<Vec<f32>> =
            model.encode(&WindowBatch::new(&none, &cfg, &Device::Cpu).unwrap()).unwrap().mu.to_vec2().unwrap();
        assert_eq!(mu_none, enc.mu.to_vec2::<f32>().unwrap());
        // It trains: the gap row of the last FC gets a gradient.
        let grads = loss.total.backward().unwrap();
        let g = grads.get(model.weights.get("dec.fc2.weight")).unwrap().narrow(0, 2, 1).unwrap();
        assert!(g.abs().unwrap().sum_all().unwrap().to_scalar::<f32>().unwrap() > 0.0);
        // A positions-only model has no gap term.
        let plain = tiny();
        let plain_model = DplModel::new(plain.clone(), Weights::init(&plain, 5, &Device::Cpu).unwrap());
        let plain_batch = WindowBatch::new(&ws, &plain, &Device::Cpu).unwrap();
        assert!(plain_batch.gaps.is_none());
        let plain_loss = plain_model.loss(&plain_batch, &eps, 1e-3).unwrap();
        assert_eq!(plain_loss.gap_reconstruction.to_scalar::<f32>().unwrap(), 0.0);
    }

    #[test]
    fn the_decoder_can_predict_the_future_after_the_window() {
        let cfg = ModelConfig { decoder_output: DecoderOutput::PositionsAndFuture, ..tiny() };
        let plain = tiny();
        assert_eq!(parameter_shapes(&cfg), parameter_shapes(&plain), "the same weights run longer");
        let model = DplModel::new(cfg.clone(), Weights::init(&cfg, 5, &Device::Cpu).unwrap());
        let mut ws = windows(3);
        // Windows 0 and 1 know 10 and 4 positions ahead; window 2 none.
        for (w, known) in ws.iter_mut().zip([FUTURE_LEN, 4, 0]) {
            for k in 0..known {
                w.future[k] = [w.positions[0][0] + 3.0 + k as f32, w.positions[0][1] - 1.0];
            }
            w.future_valid = known as u8;
        }
        let (batch, eps, loss, out) = loss_and_decoded(&model, &ws);
        assert_eq!(out[0].len(), WINDOW_LEN + FUTURE_LEN);
        // The future term by hand: the steps after the window against the known future
        // positions, in the window's frame.
        let (mut sum, mut n) = (0.0f64, 0.0f64);
        for (w, rows) in ws.iter().zip(&out) {
            let target = w.normalised_future(&cfg);
            for k in 0..w.future_valid as usize {
                for c in 0..2 {
                    sum += (rows[WINDOW_LEN + k][c] as f64 - target[k][c] as f64).powi(2);
                    n += 1.0;
                }
            }
        }
        let (future, parts) = check_extra_term(&loss, &loss.future_prediction, sum / n);
        // The window's own reconstruction is the same as the plain model's with these weights:
        // the first δ decoder steps do not depend on the ones after.
        let plain_model = DplModel::new(plain.clone(), model.weights.clone());
        let plain_loss = plain_model.loss(&WindowBatch::new(&ws, &plain, &Device::Cpu).unwrap(), &eps, 1e-3).unwrap();
        let (a, b) =
            (loss.reconstruction.to_scalar::<f32>().unwrap(), plain_loss.reconstruction.to_scalar::<f32>().unwrap());
        assert!((a - b).abs() < 1e-6 * b.max(1e-6), "{a} vs {b}");
        assert_eq!(plain_loss.future_prediction.to_scalar::<f32>().unwrap(), 0.0);
        // The weight scales the future term in the total.
        let light = DplModel::new(ModelConfig { future_weight: 0.25, ..cfg.clone() }, model.weights.clone());
        let light_loss = light.loss(&batch, &eps, 1e-3).unwrap();
        let expected = parts - 0.75 * future;
        assert!((light_loss.total.to_scalar::<f32>().unwrap() as f64 - expected).abs() < 1e-5 * expected);
        // An unknown future position changes nothing.
        let mut other = ws.clone();
        other[1].future[6] = [99.0, 99.0];
        let other_loss = model.loss(&WindowBatch::new(&other, &cfg, &Device::Cpu).unwrap(), &eps, 1e-3).unwrap();
        assert_eq!(other_loss.total.to_scalar::<f32>().unwrap(), loss.total.to_scalar::<f32>().unwrap());
    }

    #[test]
    fn the_encoder_reads_the_state_at_the_last_valid_step() {
        let cfg = tiny();
        let model = DplModel::new(cfg.clone(), Weights::init(&cfg, 3, &Device::Cpu).unwrap());
        let ws = windows(4);
        assert!(ws.iter().all(|w| (w.valid as usize) < WINDOW_LEN), "every window has invalid steps");
        let batch = WindowBatch::new(&ws, &cfg, &Device::Cpu).unwrap();
        let mu = |b: &WindowBatch| -> Vec<Vec<f32>> { model.encode(b).unwrap().mu.to_vec2().unwrap() };
        let clean = mu(&batch);
        // The network's inputs after each window's last valid step, replaced by large values
        // (Window::normalised would have zeroed them): the GRU runs over them, so only the
        // last-valid selection keeps μ unchanged; reading the final state would not.
        let mut inputs: Vec<Vec<[f32; 2]>> = batch
            .inputs
            .to_vec3::<f32>()
            .unwrap()
            .into_iter()
            .map(|w| w.into_iter().map(|p| [p[0], p[1]]).collect())
            .collect();
        for (w, window) in inputs.iter_mut().zip(&ws) {
            for p in &mut w[window.valid as usize..] {
                *p = [9.9, -4.2];
            }
        }
        let flat: Vec<f32> = inputs.iter().flatten().flatten().copied().collect();
        let dirty = WindowBatch {
            inputs: Tensor::from_vec(flat.clone(), (ws.len(), WINDOW_LEN, 2), &Device::Cpu).unwrap(),
            ..WindowBatch::new(&ws, &cfg, &Device::Cpu).unwrap()
        };
        assert_eq!(mu(&dirty), clean);
        // And a change at a valid step does move μ (the comparison above is not vacuous).
        let mut moved = flat;
        moved[0] += 1.0;
        let moved = WindowBatch {
            inputs: Tensor::from_vec(moved, (ws.len(), WINDOW_LEN, 2), &Device::Cpu).unwrap(),
            ..WindowBatch::new(&ws, &cfg, &Device::Cpu).unwrap()
        };
        assert_ne!(mu(&moved)[0], clean[0]);
    }

    #[test]
    fn loss_is_reconstruction_plus_weighted_kl() {
        let cfg = tiny();
        let model = DplModel::new(cfg.clone(), Weights::init(&cfg, 5, &Device::Cpu).unwrap());
        let batch = WindowBatch::new(&windows(6), &cfg, &Device::Cpu).unwrap();
        let eps = Tensor::zeros((6, 3), candle_core::DType::F32, &Device::Cpu).unwrap();
        let loss = model.loss(&batch, &eps, 0.1).unwrap();
        let (t, r, k) = (
            loss.total.to_scalar::<f32>().unwrap(),
            loss.reconstruction.to_scalar::<f32>().unwrap(),
            loss.kl.to_scalar::<f32>().unwrap(),
        );
        assert!(t.is_finite() && r > 0.0 && k >= 0.0);
        assert!((t - (r + 0.1 * k)).abs() < 1e-5);
    }
}
