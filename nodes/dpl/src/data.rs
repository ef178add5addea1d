//! Training data: HV-only simulator episodes (random styles and intentions, no AV), each HV's
//! trajectory buffer taken as a window every `window_stride` samples, with its ground truth
//! and hand-made features; the train / validation / test split is by episode.

use crate::config::DataConfig;
use crate::features::{FEATURE_COUNT, features_and_gaps};
use crate::window::Window;
use indicatif::{ProgressBar, ProgressStyle};
use socialdrive_msgs::msg::{GroundTruthArray, HvTrajectoryArray};
use socialdrive_sim::convert::{ground_truth, hv_trajectories, time_from_secs};
use socialdrive_sim::{NoAv, SimConfig, Simulator};
use std::collections::HashMap;

/// What one sample instant of one episode recorded: the messages a live simulator publishes.
#[derive(Debug, Clone)]
pub struct Record {
    pub episode: u32,
    pub trajectories: HvTrajectoryArray,
    pub ground_truth: GroundTruthArray,
}

/// One window with its labels.
#[derive(Debug, Clone)]
pub struct Sample {
    pub episode: u32,
    pub id: u32,
    pub window: Window,
    /// `HvGroundTruth::STYLE_*`
    pub style: u8,
    /// `HvGroundTruth::INTENTION_*`
    pub intention: u8,
    /// See [`crate::features`].
    pub features: [f32; FEATURE_COUNT],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    Train,
    Validation,
    Test,
}

/// The split of `episode`: a hash of (split seed, episode) against the fractions, so whole
/// episodes go to one split and the assignment does not depend on the episode count.
pub fn split_of(episode: u32, cfg: &DataConfig) -> Split {
    let u = (splitmix64(cfg.seed ^ 0x5eed_5eed ^ ((episode as u64) << 20)) >> 11) as f64 / (1u64 << 53) as f64;
    if u < cfg.test_fraction {
        Split::Test
    } else if u < cfg.test_fraction + cfg.validation_fraction {
        Split::Validation
    } else {
        Split::Train
    }
}

fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// The simulator configuration data generation uses: the defaults without the AV.
pub fn sim_config(cfg: &DataConfig) -> SimConfig {
    let mut sim = SimConfig::default();
    sim.av.enabled = false;
    sim.max_episode_time = cfg.episode_time;
    sim.seed = cfg.seed;
    sim
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub fn progress(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    let style = ProgressStyle::with_template("{msg:>10} [{elapsed_precise}] {wide_bar} {pos}/{len} (eta {eta})")
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_message(what.to_string());
    bar
}

/// Runs `cfg.episodes` episodes (episode k from seed `cfg.seed + k`) and hands every sample
/// instant to `sink`. Deterministic for a seed.
pub fn generate(cfg: &DataConfig, mut sink: impl FnMut(Record) -> anyhow::Result<()>) -> anyhow::Result<()> {
    let sim_cfg = sim_config(cfg);
    let sample_every = ((sim_cfg.trajectory.sample_period * sim_cfg.sim_rate_hz).round() as u64).max(1);
    let record_every = sample_every * cfg.window_stride as u64;
    let mut sim = Simulator::new(sim_cfg).map_err(|e| anyhow::anyhow!("simulator config: {e}"))?;
    let bar = progress(cfg.episodes as u64, "episodes");
    for k in 0..cfg.episodes {
        sim.reset(cfg.seed.wrapping_add(k as u64));
        let mut substeps = 0u64;
        loop {
            let outcome = sim.advance(&mut NoAv);
            substeps += 1;
            if substeps.is_multiple_of(record_every) {
                let stamp = time_from_secs(sim.time());
                sink(Record {
                    episode: k,
                    trajectories: hv_trajectories(&sim, stamp.clone()),
                    ground_truth: ground_truth(&sim, stamp),
                })?;
            }
            if outcome.is_some_and(|o| o.done) {
                break;
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(())
}

/// The windows of one record with at least `min_valid` positions and a ground truth entry.
pub fn samples_of(record: &Record, min_valid: u8, out: &mut Vec<Sample>) {
    for (i, t) in record.trajectories.trajectories.iter().enumerate() {
        if t.valid < min_valid {
            continue;
        }
        let Some(gt) = record.ground_truth.vehicles.iter().find(|g| g.id == t.id) else { continue };
        let (features, gaps) = features_and_gaps(&record.trajectories, i);
        out.push(Sample {
            episode: record.episode,
            id: t.id,
            window: Window::from_msg(t).with_gaps(&gaps),
            style: gt.style,
            intention: gt.intention,
            features,
        });
    }
}

/// Gives every window its HV's future ([`Window::link_future`]) from the same HV's next
/// window in `samples` (in record order, as [`samples_of`] appends them), records being
/// `cfg.window_stride` trajectory samples apart.
pub fn link_futures(samples: &mut [Sample], cfg: &DataConfig) {
    let mut previous: HashMap<(u32, u32), usize> = HashMap::new();
    for i in 0..samples.len() {
        if let Some(p) = previous.insert((samples[i].episode, samples[i].id), i) {
            let next = samples[i].window;
            samples[p].window.link_future(&next, cfg.window_stride as usize);
        }
    }
}

/// All windows of a freshly simulated data set, in memory, with their futures.
pub fn generate_samples(cfg: &DataConfig) -> anyhow::Result<Vec<Sample>> {
    let mut samples = Vec::new();
    generate(cfg, |r| {
        samples_of(&r, cfg.min_valid, &mut samples);
        Ok(())
    })?;
    link_futures(&mut samples, cfg);
    Ok(samples)
}

/// The samples of one split.
pub fn split<'a>(samples: &'a [Sample], which: Split, cfg: &DataConfig) -> Vec<&'a Sample> {
    samples.iter().filter(|s| split_of(s.episode, cfg) == which).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> DataConfig {
        DataConfig { episodes: 6, episode_time: 6.0, ..DataConfig::default() }
    }

    #[test]
    fn generation_is_deterministic_and_labelled() {
        let a = generate_samples(&small()).unwrap();
        let b = generate_samples(&small()).unwrap();
        assert!(a.len() > 20, "only {} windows", a.len());
        assert_eq!(a.len(), b.len());
        assert!(a.iter().zip(&b).all(|(x, y)| x.window == y.window && x.style == y.style && x.id == y.id));
        assert!(a.iter().all(|s| s.window.valid >= small().min_valid && s.style <= 2 && s.intention <= 2));
        // Positions are in metres around the intersection and move.
        assert!(a.iter().any(|s| s.features[0] > 3.0));
        let styles: std::collections::BTreeSet<u8> = a.iter().map(|s| s.style).collect();
        assert!(styles.len() >= 2);
        // Most windows know the HV's next 2 s; each future starts one sample after the
        // window's last position, at the speed the window ends with.
        let linked: Vec<_> = a.iter().filter(|s| s.window.future_valid as usize == crate::config::FUTURE_LEN).collect();
        assert!(linked.len() * 2 > a.len(), "{} of {} windows have a future", linked.len(), a.len());
        for s in linked {
            let w = &s.window;
            let p = w.valid_positions();
            let (last, before) = (p[p.len() - 1], p[p.len() - 2]);
            let step = |a: [f32; 2], b: [f32; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
            assert!((step(w.future[0], last) - step(last, before)).abs() < 0.5, "{w:?}");
        }
    }

    #[test]
    fn splits_are_by_episode_and_roughly_sized() {
        let cfg = DataConfig::default();
        let mut counts = [0usize; 3];
        for e in 0..10_000 {
            counts[match split_of(e, &cfg) {
                Split::Train => 0,
                Split::Validation => 1,
                Split::Test => 2,
            }] += 1;
        }
        assert!((7_700..8_300).contains(&counts[0]), "{counts:?}");
        assert!((800..1_200).contains(&counts[1]) && (800..1_200).contains(&counts[2]), "{counts:?}");
    }

    #[test]
    fn an_episodes_split_depends_on_the_seed_and_fractions_not_the_episode_count() {
        let splits = |cfg: &DataConfig| (0..200).map(|e| split_of(e, cfg)).collect::<Vec<_>>();
        let small = DataConfig { episodes: 200, ..DataConfig::default() };
        let large = DataConfig { episodes: 100_000, ..DataConfig::default() };
        assert_eq!(splits(&small), splits(&large), "growing a data set must not move its episodes");
        let reseeded = DataConfig { seed: 2, ..DataConfig::default() };
        let moved = splits(&small).iter().zip(splits(&reseeded)).filter(|(a, b)| **a != *b).count();
        assert!(moved > 20, "another seed draws another split: only {moved} of 200 episodes moved");
        // No test share: nothing is a test episode, and the validation share takes its place.
        let no_test = DataConfig { test_fraction: 0.0, ..DataConfig::default() };
        assert!(splits(&no_test).iter().all(|s| *s != Split::Test));
    }
}
