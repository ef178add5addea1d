//! HV-only traffic never collides and never locks up (the paper's DPL data runs without an AV).
//!
//! CI runs `SOCIALDRIVE_SAFETY_EPISODES` episodes (default 500); the full 10,000-episode check
//! is `cargo test --release -p socialdrive_sim --test traffic_safety -- --ignored`.

use socialdrive_sim::{NoAv, SimConfig, Simulator};

/// No HV stands still for longer than this [s] (measured worst over 10,000 episodes: see the
/// project README).
const STANDSTILL_BOUND: f64 = 30.0;

struct Summary {
    episodes: u64,
    hv_collisions: u64,
    spawned: u64,
    exited: u64,
    worst_standstill: f64,
    worst_episode: u64,
}

fn run(episodes: u64, density: f64) -> Summary {
    let mut config = SimConfig::default();
    config.av.enabled = false;
    config.max_episode_time = 60.0;
    config.traffic = config.traffic.scaled(density);
    let mut sim = Simulator::new(config).expect("default config is valid");
    let mut s = Summary { episodes, hv_collisions: 0, spawned: 0, exited: 0, worst_standstill: 0.0, worst_episode: 0 };
    for seed in 0..episodes {
        sim.reset(seed);
        while !sim.step(&mut NoAv).done {}
        let st = sim.stats();
        s.hv_collisions += u64::from(st.hv_collisions);
        s.spawned += u64::from(st.hvs_spawned);
        s.exited += u64::from(st.hvs_exited);
        if st.max_hv_standstill > s.worst_standstill {
            s.worst_standstill = st.max_hv_standstill;
            s.worst_episode = seed;
        }
    }
    println!(
        "{} episodes × 60 s, density ×{density}: {} HV–HV collisions, {} HVs spawned, {} exited, longest standstill {:.1} s (seed {})",
        s.episodes, s.hv_collisions, s.spawned, s.exited, s.worst_standstill, s.worst_episode
    );
    s
}

fn check(s: &Summary) {
    assert_eq!(s.hv_collisions, 0, "HVs collided");
    assert!(
        s.worst_standstill < STANDSTILL_BOUND,
        "an HV stood still {:.1} s (seed {})",
        s.worst_standstill,
        s.worst_episode
    );
    // Traffic flows: most HVs that entered also left.
    assert!(s.exited as f64 > 0.7 * s.spawned as f64, "{} of {} HVs left", s.exited, s.spawned);
}

#[test]
fn hv_traffic_is_collision_free_and_flows() {
    let n = std::env::var("SOCIALDRIVE_SAFETY_EPISODES").ok().and_then(|v| v.parse().ok()).unwrap_or(500);
    check(&run(n, 1.0));
}

#[test]
fn dense_hv_traffic_is_collision_free() {
    let s = run(100, 4.0);
    assert_eq!(s.hv_collisions, 0);
}

#[test]
#[ignore = "10,000 episodes: run with --release -- --ignored"]
fn ten_thousand_episodes_without_collision_or_deadlock() {
    check(&run(10_000, 1.0));
}
