//! One HV's trajectory window (δ = 20 positions, oldest first, `valid` of them real) and its
//! conversion into the network's input tensors.

use crate::config::{DecoderOutput, FUTURE_LEN, ModelConfig, Normalisation, WINDOW_LEN};
use crate::features::{NO_LEADER_GAP, gaps_ahead};
use candle_core::{Device, Tensor};
use socialdrive_msgs::msg::{HvTrajectory, HvTrajectoryArray};

/// Distance that fixes a window's initial direction of travel (`Normalisation::FirstPose`) [m].
pub const HEADING_MIN_DISTANCE: f32 = 0.5;

/// Positions of one HV [m] in the intersection frame; entries from `valid` on are unused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub positions: [[f32; 2]; WINDOW_LEN],
    /// Number of valid positions, 0..=20, at the start of `positions`.
    pub valid: u8,
    /// Gap to the nearest other HV ahead at each valid position [m]
    /// ([`crate::features::gaps_ahead`]; [`NO_LEADER_GAP`] where none is known).
    pub gaps: [f32; WINDOW_LEN],
    /// The HV's positions after the window's last one [m], `future_valid` of them: what
    /// `model.decoder_output: positions_and_future` predicts. Only data sets know them
    /// ([`Window::link_future`]); a live window has none.
    pub future: [[f32; 2]; FUTURE_LEN],
    pub future_valid: u8,
}

impl Window {
    /// A window with no vehicle known ahead.
    pub fn new(positions: [[f32; 2]; WINDOW_LEN], valid: u8) -> Self {
        Window {
            positions,
            valid,
            gaps: [NO_LEADER_GAP as f32; WINDOW_LEN],
            future: [[0.0; 2]; FUTURE_LEN],
            future_valid: 0,
        }
    }

    /// Sets this window's future from `next`, the same HV's window `new_samples` trajectory
    /// samples later: its last `new_samples` positions (at most [`FUTURE_LEN`]), provided the
    /// position before them is this window's last (both buffers hold the same samples).
    /// Nothing when they do not line up (another HV under the id, a gap in the records).
    pub fn link_future(&mut self, next: &Window, new_samples: usize) {
        let (Some(last), later) = (self.valid_positions().last(), next.valid_positions()) else { return };
        if new_samples == 0 || later.len() <= new_samples || later[later.len() - new_samples - 1] != *last {
            return;
        }
        let ahead = &later[later.len() - new_samples..];
        let n = ahead.len().min(FUTURE_LEN);
        self.future[..n].copy_from_slice(&ahead[..n]);
        self.future_valid = n as u8;
    }

    /// Trajectory `index` of `msg`, with the gaps ahead to the message's other HVs; `None`
    /// past the end.
    pub fn from_array(msg: &HvTrajectoryArray, index: usize) -> Option<Self> {
        Some(Self::from_msg(msg.trajectories.get(index)?).with_gaps(&gaps_ahead(msg, index)))
    }

    /// This window with `gaps` [m] ([`crate::features::gaps_ahead`] of its trajectory) at its
    /// valid positions.
    pub fn with_gaps(mut self, gaps: &[f64]) -> Self {
        for (slot, g) in self.gaps.iter_mut().zip(gaps).take(self.valid as usize) {
            *slot = *g as f32;
        }
        self
    }

    /// The windows of every trajectory of `msg`, in its order ([`Self::from_array`]).
    pub fn all_of(msg: &HvTrajectoryArray) -> Vec<Self> {
        (0..msg.trajectories.len()).filter_map(|i| Self::from_array(msg, i)).collect()
    }

    /// From a message entry alone (no vehicle known ahead); a `valid` beyond 20 (a malformed
    /// peer message) is clamped.
    pub fn from_msg(t: &HvTrajectory) -> Self {
        let mut positions = [[0.0f32; 2]; WINDOW_LEN];
        let valid = (t.valid as usize).min(WINDOW_LEN);
        for (slot, p) in positions.iter_mut().zip(&t.positions).take(valid) {
            let finite = p.x.is_finite() && p.y.is_finite();
            *slot = if finite { [p.x as f32, p.y as f32] } else { [0.0, 0.0] };
        }
        Self::new(positions, valid as u8)
    }

    pub fn valid_positions(&self) -> &[[f32; 2]] {
        &self.positions[..self.valid as usize]
    }

    /// Unit vector of the initial direction of travel: towards the first position at least
    /// [`HEADING_MIN_DISTANCE`] from the first; +x for a window that never moves that far.
    pub fn initial_direction(&self) -> [f32; 2] {
        let p = self.valid_positions();
        let Some(first) = p.first() else { return [1.0, 0.0] };
        for q in &p[1..] {
            let d = [q[0] - first[0], q[1] - first[1]];
            let len = d[0].hypot(d[1]);
            if len >= HEADING_MIN_DISTANCE {
                return [d[0] / len, d[1] / len];
            }
        }
        [1.0, 0.0]
    }

    /// Network input of this window: normalised positions, zero after `valid`.
    pub fn normalised(&self, model: &ModelConfig) -> [[f32; 2]; WINDOW_LEN] {
        let mut out = [[0.0f32; 2]; WINDOW_LEN];
        self.normalise_into(self.valid_positions(), model, &mut out);
        out
    }

    /// The future positions in the same frame as [`Self::normalised`], zero after `future_valid`.
    pub fn normalised_future(&self, model: &ModelConfig) -> [[f32; 2]; FUTURE_LEN] {
        let mut out = [[0.0f32; 2]; FUTURE_LEN];
        self.normalise_into(&self.future[..self.future_valid as usize], model, &mut out);
        out
    }

    /// `points` [m] in this window's frame and scale, into the start of `out`.
    fn normalise_into(&self, points: &[[f32; 2]], model: &ModelConfig, out: &mut [[f32; 2]]) {
        let first = self.positions[0];
        let (origin, dir) = match model.normalisation {
            _ if self.valid == 0 => ([0.0, 0.0], [1.0, 0.0]),
            Normalisation::FirstPosition => (first, [1.0, 0.0]),
            Normalisation::FirstPose => (first, self.initial_direction()),
            Normalisation::IntersectionCentre => ([0.0, 0.0], [1.0, 0.0]),
        };
        let inv = 1.0 / model.position_scale as f32;
        for (o, p) in out.iter_mut().zip(points) {
            let d = [p[0] - origin[0], p[1] - origin[1]];
            // Rotate by −heading: (along, left of) the initial direction.
            *o = [(d[0] * dir[0] + d[1] * dir[1]) * inv, (-d[0] * dir[1] + d[1] * dir[0]) * inv];
        }
    }
}

/// A batch of windows as tensors.
pub struct WindowBatch {
    /// Normalised positions, (B, T, 2), zero at invalid steps.
    pub inputs: Tensor,
    /// Each step's gap ahead divided by `position_scale`, (B, T, 1), zero at invalid steps:
    /// what the encoder reads besides the positions ([`crate::config::EncoderInput`]) or the decoder
    /// reconstructs besides them ([`crate::config::DecoderOutput`]); `None` when neither
    /// uses it ([`ModelConfig::uses_gaps`]).
    pub gaps: Option<Tensor>,
    /// 1 at valid steps, 0 after, (B, T).
    pub mask: Tensor,
    /// Valid positions per window, at least 1 (to divide by), (B,).
    pub valid_counts: Tensor,
    /// 1 at each window's last valid step, 0 elsewhere (all 0 without valid steps), (B, T).
    pub last_valid: Tensor,
    /// The normalised future positions (B, F, 2) and their mask (B, F) when the decoder
    /// predicts them ([`DecoderOutput::PositionsAndFuture`]), else `None`.
    pub future: Option<(Tensor, Tensor)>,
}

impl WindowBatch {
    pub fn new<'a>(
        windows: impl IntoIterator<Item = &'a Window>,
        model: &ModelConfig,
        device: &Device,
    ) -> candle_core::Result<Self> {
        let mut inputs = Vec::new();
        let mut mask = Vec::new();
        let mut counts = Vec::new();
        let mut last = Vec::new();
        let mut gaps = Vec::new();
        let reads_gaps = model.uses_gaps();
        let gap_scale = 1.0 / model.position_scale as f32;
        let predicts_future = model.decoder_output == DecoderOutput::PositionsAndFuture;
        let (mut future, mut future_mask): (Vec<f32>, Vec<f32>) = (Vec::new(), Vec::new());
        for w in windows {
            if predicts_future {
                future.extend(w.normalised_future(model).iter().flatten());
                future_mask.extend((0..FUTURE_LEN).map(|k| if k < w.future_valid as usize { 1.0f32 } else { 0.0 }));
            }
            for (t, p) in w.normalised(model).iter().enumerate() {
                inputs.extend_from_slice(p);
                if reads_gaps {
                    gaps.push(if t < w.valid as usize { w.gaps[t] * gap_scale } else { 0.0 });
                }
                mask.push(if t < w.valid as usize { 1.0f32 } else { 0.0 });
                last.push(if t + 1 == w.valid as usize { 1.0f32 } else { 0.0 });
            }
            counts.push((w.valid as f32).max(1.0));
        }
        let b = counts.len();
        let gaps = if reads_gaps { Some(Tensor::from_vec(gaps, (b, WINDOW_LEN, 1), device)?) } else { None };
        let future = if predicts_future {
            Some((
                Tensor::from_vec(future, (b, FUTURE_LEN, 2), device)?,
                Tensor::from_vec(future_mask, (b, FUTURE_LEN), device)?,
            ))
        } else {
            None
        };
        Ok(WindowBatch {
            inputs: Tensor::from_vec(inputs, (b, WINDOW_LEN, 2), device)?,
            gaps,
            mask: Tensor::from_vec(mask, (b, WINDOW_LEN), device)?,
            valid_counts: Tensor::from_vec(counts, b, device)?,
            last_valid: Tensor::from_vec(last, (b, WINDOW_LEN), device)?,
            future,
        })
    }

    pub fn len(&self) -> usize {
        self.valid_counts.dims1().unwrap_or(0)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use socialdrive_msgs::msg::Position2D;

    fn msg_with(valid: u8) -> HvTrajectory {
        let mut t = HvTrajectory { id: 3, valid, ..Default::default() };
        for i in 0..valid as usize {
            t.positions[i] = Position2D { x: 10.0 + i as f64, y: -5.0 };
        }
        t
    }

    #[test]
    fn normalised_relative_to_first_position_and_zero_after_valid() {
        let w = Window::from_msg(&msg_with(4));
        let cfg = ModelConfig::default();
        let n = w.normalised(&cfg);
        assert_eq!(n[0], [0.0, 0.0]);
        assert!((n[3][0] - 3.0 / cfg.position_scale as f32).abs() < 1e-6);
        assert!(n[4..].iter().all(|p| *p == [0.0, 0.0]));
        let centre = ModelConfig { normalisation: Normalisation::IntersectionCentre, ..cfg.clone() };
        assert!((w.normalised(&centre)[0][0] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn first_pose_turns_the_initial_direction_to_plus_x() {
        // Heading north (+y) from (3, −20), then bending west (left): must come out heading
        // +x and bending to +y.
        let mut w = Window::new([[0.0; 2]; WINDOW_LEN], 3);
        w.positions[0] = [3.0, -20.0];
        w.positions[1] = [3.0, -18.0];
        w.positions[2] = [2.0, -17.0];
        let cfg =
            ModelConfig { normalisation: Normalisation::FirstPose, position_scale: 1.0, ..ModelConfig::default() };
        let n = w.normalised(&cfg);
        assert_eq!(n[0], [0.0, 0.0]);
        assert!((n[1][0] - 2.0).abs() < 1e-6 && n[1][1].abs() < 1e-6, "{:?}", n[1]);
        assert!((n[2][0] - 3.0).abs() < 1e-6 && (n[2][1] - 1.0).abs() < 1e-6, "{:?}", n[2]);
        let still = Window::new([[5.0, 5.0]; WINDOW_LEN], 20);
        assert_eq!(still.initial_direction(), [1.0, 0.0]);
    }

    #[test]
    fn batch_masks_match_valid_counts() {
        let ws = [Window::from_msg(&msg_with(20)), Window::from_msg(&msg_with(7)), Window::from_msg(&msg_with(0))];
        let b = WindowBatch::new(&ws, &ModelConfig::default(), &Device::Cpu).unwrap();
        assert_eq!(b.inputs.dims(), &[3, WINDOW_LEN, 2]);
        let mask: Vec<Vec<f32>> = b.mask.to_vec2().unwrap();
        assert_eq!(mask[0].iter().sum::<f32>(), 20.0);
        assert_eq!(mask[1].iter().sum::<f32>(), 7.0);
        assert_eq!(&mask[1][6..8], &[1.0, 0.0]);
        assert_eq!(mask[2].iter().sum::<f32>(), 0.0);
        assert_eq!(b.valid_counts.to_vec1::<f32>().unwrap(), vec![20.0, 7.0, 1.0]);
        let last: Vec<Vec<f32>> = b.last_valid.to_vec2().unwrap();
        assert_eq!((last[0][19], last[1][6], last[1].iter().sum::<f32>()), (1.0, 1.0, 1.0));
        assert_eq!(last[2].iter().sum::<f32>(), 0.0);
    }

    #[test]
    fn the_gap_ahead_comes_from_the_other_trajectories_and_enters_the_batch_scaled() {
        // Me eastwards from x = 10; a leader 12 m ahead on the same line, its buffer as long.
        let me = msg_with(7);
        let mut leader = msg_with(7);
        leader.id = 4;
        for p in &mut leader.positions[..7] {
            p.x += 12.0;
        }
        let msg =
            HvTrajectoryArray { sample_period: 0.2, trajectories: vec![me.clone(), leader], ..Default::default() };
        let w = Window::from_array(&msg, 0).unwrap();
        assert_eq!(w.positions, Window::from_msg(&me).positions);
        assert!(w.gaps[..7].iter().all(|&g| (g - 7.0).abs() < 1e-6), "12 m less one length: {:?}", w.gaps);
        assert!(w.gaps[7..].iter().all(|&g| g == NO_LEADER_GAP as f32));
        assert_eq!(Window::from_array(&msg, 1).unwrap().gaps[0], NO_LEADER_GAP as f32, "nobody ahead of the leader");
        assert!(Window::from_array(&msg, 2).is_none());
        assert_eq!(Window::all_of(&msg), vec![w, Window::from_array(&msg, 1).unwrap()]);
        assert_eq!(Window::from_msg(&me).gaps, [NO_LEADER_GAP as f32; WINDOW_LEN], "alone, nobody is known ahead");

        let plain = ModelConfig::default();
        assert!(WindowBatch::new(&[w], &plain, &Device::Cpu).unwrap().gaps.is_none());
        let cfg = ModelConfig { encoder_input: crate::config::EncoderInput::PositionsAndGapAhead, ..plain };
        let b = WindowBatch::new(&[w], &cfg, &Device::Cpu).unwrap();
        let extra = b.gaps.unwrap();
        assert_eq!(extra.dims(), &[1, WINDOW_LEN, 1]);
        let g: Vec<f32> = extra.flatten_all().unwrap().to_vec1().unwrap();
        assert!(g[..7].iter().all(|&x| (x - 0.7).abs() < 1e-6), "divided by the 10 m scale: {g:?}");
        assert!(g[7..].iter().all(|&x| x == 0.0), "zero after the last valid step");
    }

    #[test]
    fn the_future_is_what_the_next_window_adds_in_this_windows_frame() {
        // Eastwards 1 m a sample from x = 10; the next window, 10 samples later, drops the
        // first 10 positions and adds 10 new ones.
        let mut w = Window::from_msg(&msg_with(20));
        let mut t = msg_with(20);
        for p in &mut t.positions {
            p.x += 10.0;
        }
        let next = Window::from_msg(&t);
        w.link_future(&next, 10);
        assert_eq!(w.future_valid as usize, FUTURE_LEN);
        assert_eq!(w.future[0], [30.0, -5.0]);
        assert_eq!(w.future[9], [39.0, -5.0]);
        let cfg = ModelConfig { decoder_output: DecoderOutput::PositionsAndFuture, ..ModelConfig::default() };
        let f = w.normalised_future(&cfg);
        assert!((f[0][0] - 2.0).abs() < 1e-6 && f[0][1].abs() < 1e-6, "20 m on from the first position: {f:?}");
        let b = WindowBatch::new(&[w, Window::from_msg(&msg_with(5))], &cfg, &Device::Cpu).unwrap();
        let (targets, mask) = b.future.unwrap();
        assert_eq!(targets.dims(), &[2, FUTURE_LEN, 2]);
        let mask: Vec<Vec<f32>> = mask.to_vec2().unwrap();
        assert_eq!((mask[0].iter().sum::<f32>(), mask[1].iter().sum::<f32>()), (10.0, 0.0), "no future known");
        assert!(WindowBatch::new(&[w], &ModelConfig::default(), &Device::Cpu).unwrap().future.is_none());
        // A short window whose next one only grew: the new positions follow its last.
        let mut short = Window::from_msg(&msg_with(5));
        short.link_future(&Window::from_msg(&msg_with(8)), 3);
        assert_eq!((short.future_valid, short.future[0], short.future[2]), (3, [15.0, -5.0], [17.0, -5.0]));
        // Windows that share no position give no future.
        let mut far = Window::from_msg(&msg_with(20));
        let mut t = msg_with(20);
        t.positions.iter_mut().for_each(|p| p.x += 100.0);
        far.link_future(&Window::from_msg(&t), 10);
        assert_eq!(far.future_valid, 0);
        let mut early = Window::from_msg(&msg_with(5));
        early.link_future(&Window::from_msg(&msg_with(8)), 2);
        assert_eq!(early.future_valid, 0, "a sample count that does not line up");
    }

    #[test]
    fn malformed_valid_count_is_clamped() {
        let mut t = msg_with(20);
        t.valid = 200;
        t.positions[5].x = f64::NAN;
        let w = Window::from_msg(&t);
        assert_eq!(w.valid, 20);
        assert_eq!(w.positions[5], [0.0, 0.0]);
    }
}
