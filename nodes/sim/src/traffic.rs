//! Background traffic: who appears where, with which style and intention.

use crate::config::TrafficConfig;
use crate::layout::{Arm, Turn};
use crate::style::Style;
use rand::Rng;
use rand::distr::Distribution;
use rand::distr::weighted::WeightedIndex;
use rand_chacha::ChaCha8Rng;
use rand_distr::Normal;

/// A new HV to place.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpawnRequest {
    pub arm: Arm,
    pub turn: Turn,
    pub style: Style,
    /// Distance before the intersection [m].
    pub distance: f64,
    /// Initial speed [m/s].
    pub speed: f64,
}

/// Draws arrivals and their attributes from the seeded generator.
#[derive(Debug, Clone)]
pub struct TrafficSampler {
    config: TrafficConfig,
    styles: WeightedIndex<f64>,
    intentions: WeightedIndex<f64>,
    speed: Normal<f64>,
}

impl TrafficSampler {
    /// `config` must have been validated (weights non-negative with a positive sum).
    pub fn new(config: TrafficConfig) -> Self {
        Self {
            config,
            styles: WeightedIndex::new(config.style_weights).expect("validated style weights"),
            intentions: WeightedIndex::new(config.intention_weights).expect("validated intention weights"),
            speed: Normal::new(config.spawn_speed_mean, config.spawn_speed_std).expect("validated speed spread"),
        }
    }

    fn request(&self, rng: &mut ChaCha8Rng, distance: f64, max_speed: f64) -> SpawnRequest {
        let arm = Arm::from_index(rng.random_range(0..4));
        let style = Style::ALL[self.styles.sample(rng)];
        let turn = Turn::ALL[self.intentions.sample(rng)];
        let speed = self.speed.sample(rng).clamp(0.0, max_speed);
        SpawnRequest { arm, turn, style, distance, speed }
    }

    /// The HVs to try to place at reset.
    pub fn initial(&self, rng: &mut ChaCha8Rng, max_speed: f64) -> Vec<SpawnRequest> {
        let [near, far] = self.config.initial_distance_range;
        (0..self.config.initial_attempts)
            .filter_map(|_| {
                let place = rng.random::<f64>() < self.config.initial_probability;
                let distance = near + (far - near) * rng.random::<f64>();
                let req = self.request(rng, distance, max_speed);
                place.then_some(req)
            })
            .collect()
    }

    /// An arrival during a sub-step of `dt` [s], if one occurs.
    pub fn arrival(&self, rng: &mut ChaCha8Rng, dt: f64, max_speed: f64) -> Option<SpawnRequest> {
        let p = 1.0 - (-self.config.arrival_rate * dt).exp();
        (rng.random::<f64>() < p).then(|| self.request(rng, self.config.spawn_distance, max_speed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn arrivals_follow_the_configured_rate_and_weights() {
        let cfg = TrafficConfig { arrival_rate: 0.6, style_weights: [1.0, 0.0, 3.0], ..Default::default() };
        let sampler = TrafficSampler::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let dt = 1.0 / 15.0;
        let steps = 15 * 10_000;
        let arrivals: Vec<_> = (0..steps).filter_map(|_| sampler.arrival(&mut rng, dt, 10.0)).collect();
        let rate = arrivals.len() as f64 / 10_000.0;
        assert!((rate - 0.6).abs() < 0.03, "rate {rate}");
        assert!(arrivals.iter().all(|a| a.style != Style::Moderate));
        let conservative = arrivals.iter().filter(|a| a.style == Style::Conservative).count() as f64;
        assert!((conservative / arrivals.len() as f64 - 0.75).abs() < 0.03);
        for arm in Arm::ALL {
            let share = arrivals.iter().filter(|a| a.arm == arm).count() as f64 / arrivals.len() as f64;
            assert!((share - 0.25).abs() < 0.03, "{arm:?}: {share}");
        }
    }
}
