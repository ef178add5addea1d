//! Latent refresh: the DPL node re-encodes the HVs' windows every `every` windows messages
//! instead of on each one, and sooner whenever a message holds a vehicle the last encoding did
//! not see. A window moves by one of its 20 positions per decision, so a latent a few
//! decisions old carries nearly the same style, at a fraction of the encoder's cost.
//!
//! Every windows message still gets its latents message, stamped with the windows' stamp: the
//! synchronous planner waits for the latents of each decision's stamp, and a skipped message
//! would make it wait out `node.prior_wait`. Between encodings each HV's latent is the one its
//! last encoding gave. The rule reads nothing but the messages, so the DPL node and the
//! in-process pipeline, which both see one continuous stream of windows across episodes,
//! encode on the same messages.

use crate::encoder::DplEncoder;
use socialdrive_msgs::msg::{DrivingPrior, DrivingPriorArray, HvTrajectory, HvTrajectoryArray, Position2D};
use std::collections::HashMap;

/// The most windows messages between two encodings: beyond this a vehicle could leave and a
/// new one with its id fill a whole window unnoticed.
pub const MAX_REFRESH_DECISIONS: u32 = 10;

/// A vehicle's window as the last encoding saw it: how many positions it held and its oldest.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seen {
    valid: u8,
    oldest: (f64, f64),
}

impl Seen {
    fn of(t: &HvTrajectory) -> Self {
        let Position2D { x, y } = t.positions[0];
        Seen { valid: t.valid, oldest: (x, y) }
    }

    /// Whether `t` can be the window of the same vehicle later on: a window only grows until it
    /// is full, and keeps its oldest position until then.
    fn continued_by(&self, t: &HvTrajectory) -> bool {
        let full = usize::from(self.valid) >= t.positions.len();
        t.valid >= self.valid && (full || Seen::of(t).oldest == self.oldest)
    }
}

/// When to encode: every `every` messages, and on any message with a vehicle the last encoding
/// did not see (a new id, or an id whose window restarted: a new vehicle, say in a new episode).
#[derive(Debug, Clone)]
pub struct LatentRefresh {
    every: u32,
    /// Messages since the last encoding (`None`: nothing encoded yet).
    since: Option<u32>,
    seen: HashMap<u32, Seen>,
    /// The last encoding's latent of each HV.
    cache: HashMap<u32, DrivingPrior>,
}

impl LatentRefresh {
    /// Refresh every `every` messages (1: each message, as without a refresh); `every` must be
    /// in 1..=[`MAX_REFRESH_DECISIONS`] (the configs that set it check this).
    pub fn new(every: u32) -> Self {
        LatentRefresh {
            every: every.clamp(1, MAX_REFRESH_DECISIONS),
            since: None,
            seen: HashMap::new(),
            cache: HashMap::new(),
        }
    }

    /// Whether `msg` is to be encoded.
    pub fn due(&self, msg: &HvTrajectoryArray) -> bool {
        match self.since {
            None => true,
            Some(n) if n + 1 >= self.every => true,
            Some(_) => msg.trajectories.iter().any(|t| self.seen.get(&t.id).is_none_or(|s| !s.continued_by(t))),
        }
    }

    /// Takes note of `msg`: encoded (its latents published) or skipped.
    pub fn record(&mut self, msg: &HvTrajectoryArray, encoded: bool) {
        if encoded {
            self.since = Some(0);
            self.seen = msg.trajectories.iter().map(|t| (t.id, Seen::of(t))).collect();
        } else if let Some(n) = &mut self.since {
            *n += 1;
        }
    }

    /// The latents of `msg`, stamped with its stamp: encoded when due, else each HV's latent
    /// from the last encoding; and whether it was encoded. An encoder failure is returned and
    /// makes the next message due, so it is tried again.
    pub fn latents(
        &mut self,
        encoder: &DplEncoder,
        msg: &HvTrajectoryArray,
    ) -> candle_core::Result<(DrivingPriorArray, bool)> {
        if self.due(msg) {
            let out = encoder.latents(msg).inspect_err(|_| self.since = None)?;
            self.record(msg, true);
            self.cache = out.priors.iter().map(|p| (p.id, p.clone())).collect();
            return Ok((out, true));
        }
        self.record(msg, false);
        // Not due: every HV of `msg` was in the last encoding.
        let priors = msg.trajectories.iter().filter_map(|t| self.cache.get(&t.id).cloned()).collect();
        Ok((DrivingPriorArray { header: msg.header.clone(), priors }, false))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Vehicles `(id, valid, oldest x)`.
    fn windows(vehicles: &[(u32, u8, f64)]) -> HvTrajectoryArray {
        let trajectories = vehicles
            .iter()
            .map(|&(id, valid, x)| {
                let mut t = HvTrajectory { id, valid, ..Default::default() };
                for (i, p) in t.positions.iter_mut().take(usize::from(valid)).enumerate() {
                    *p = Position2D { x: x + i as f64, y: 0.0 };
                }
                t
            })
            .collect();
        HvTrajectoryArray { sample_period: 0.2, trajectories, ..Default::default() }
    }

    /// Feeds `messages`, returning which were encoded.
    fn encoded(every: u32, messages: &[HvTrajectoryArray]) -> Vec<bool> {
        let mut r = LatentRefresh::new(every);
        messages
            .iter()
            .map(|m| {
                let due = r.due(m);
                r.record(m, due);
                due
            })
            .collect()
    }

    #[test]
    fn every_kth_message_of_the_same_vehicles_is_encoded() {
        let msgs: Vec<_> = (0..7u8).map(|k| windows(&[(3, 1 + k, -40.0), (5, 20, 7.0 + f64::from(k))])).collect();
        assert_eq!(encoded(3, &msgs), [true, false, false, true, false, false, true]);
        assert_eq!(encoded(1, &msgs), [true; 7]);
    }

    #[test]
    fn a_new_vehicle_or_a_restarted_window_is_encoded_at_once() {
        let first = windows(&[(3, 4, -40.0)]);
        // A new id.
        assert_eq!(encoded(5, &[first.clone(), windows(&[(3, 5, -40.0), (8, 1, 30.0)])]), [true, true]);
        // The same id with a shorter window, and with another oldest position: new vehicles.
        assert_eq!(encoded(5, &[first.clone(), windows(&[(3, 2, -40.0)])]), [true, true]);
        assert_eq!(encoded(5, &[first.clone(), windows(&[(3, 5, 12.0)])]), [true, true]);
        // A vehicle that left changes nothing.
        assert_eq!(encoded(5, &[windows(&[(3, 4, -40.0), (4, 9, 1.0)]), windows(&[(3, 5, -40.0)])]), [true, false]);
    }

    #[test]
    fn the_setting_is_bounded() {
        assert_eq!(LatentRefresh::new(0).every, 1);
        assert_eq!(LatentRefresh::new(99).every, MAX_REFRESH_DECISIONS);
    }

    #[test]
    fn between_encodings_each_hv_keeps_its_latent_under_the_new_stamp() {
        use crate::config::ModelConfig;
        let dir = tempfile::tempdir().unwrap();
        let cfg = ModelConfig { embedding_size: 6, hidden_size: 10, latent_size: 4, ..ModelConfig::default() };
        let path = dir.path().join("w.safetensors");
        crate::weights::Weights::init(&cfg, 21, &candle_core::Device::Cpu).unwrap().save(&path).unwrap();
        let enc = DplEncoder::from_safetensors(&path, &cfg).unwrap();
        let mut first = windows(&[(3, 4, -40.0), (5, 9, 2.0)]);
        first.header.stamp.sec = 10;
        let mut second = windows(&[(5, 10, 2.0)]);
        second.header.stamp.sec = 11;
        let mut r = LatentRefresh::new(4);
        let (a, encoded) = r.latents(&enc, &first).unwrap();
        assert!(encoded);
        assert_eq!(a, enc.latents(&first).unwrap());
        let (b, encoded) = r.latents(&enc, &second).unwrap();
        assert!(!encoded);
        assert_eq!(b.header.stamp, second.header.stamp, "stamped like the windows it answers");
        assert_eq!(b.priors, vec![a.priors[1].clone()], "HV 5's latent from the first encoding; HV 3 left");
        assert_ne!(b, enc.latents(&second).unwrap(), "a fresh encoding of the longer window differs");
        // With a refresh of 1 every message is encoded.
        let mut every = LatentRefresh::new(1);
        every.latents(&enc, &first).unwrap();
        assert_eq!(every.latents(&enc, &second).unwrap(), (enc.latents(&second).unwrap(), true));
    }
}
