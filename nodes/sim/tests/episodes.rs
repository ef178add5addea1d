//! Whole episodes with the AV: determinism, termination, rewards, observation.

use socialdrive_sim::vehicle::Role;
use socialdrive_sim::{ActionDriver, HighLevelAction, SimConfig, Simulator, StepOutcome};

/// Plays one episode with a seeded pseudo-random action sequence; returns every outcome and
/// the final vehicle states.
fn random_episode(seed: u64) -> (Vec<StepOutcome>, Vec<socialdrive_sim::vehicle::Vehicle>) {
    let mut sim = Simulator::new(SimConfig::default()).unwrap();
    sim.reset(seed);
    let mut driver = ActionDriver::new(&sim);
    let mut outcomes = Vec::new();
    let mut x = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    loop {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        driver.set_action(HighLevelAction::from_index((x >> 33) as usize % 3).unwrap());
        let out = sim.step(&mut driver);
        let done = out.done;
        outcomes.push(out);
        if done {
            break;
        }
    }
    (outcomes, sim.vehicles().to_vec())
}

#[test]
fn same_seed_and_actions_give_bit_identical_episodes() {
    for seed in [1, 7, 42] {
        let (a, va) = random_episode(seed);
        let (b, vb) = random_episode(seed);
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.reward.r_global.to_bits(), y.reward.r_global.to_bits());
            let fx: Vec<u64> = x.observation.flat().iter().map(|f| f.to_bits()).collect();
            let fy: Vec<u64> = y.observation.flat().iter().map(|f| f.to_bits()).collect();
            assert_eq!(fx, fy);
        }
        assert_eq!(va, vb);
    }
    // And different seeds give different traffic.
    let (a, _) = random_episode(1);
    let (b, _) = random_episode(2);
    assert_ne!(a[0].observation, b[0].observation);
}

#[test]
fn reset_reproduces_the_episode_whatever_ran_before() {
    let mut sim = Simulator::new(SimConfig::default()).unwrap();
    let first = sim.reset(5);
    let mut driver = ActionDriver::new(&sim);
    for _ in 0..5 {
        sim.step(&mut driver);
    }
    sim.reset(99);
    assert_eq!(sim.reset(5), first);
}

#[test]
fn observation_rows_are_relative_to_the_av_and_sorted_by_distance() {
    let mut sim = Simulator::new(SimConfig::default()).unwrap();
    for seed in 0..20 {
        let obs = sim.reset(seed);
        let av = sim.av().unwrap();
        assert_eq!(obs.rows.len(), 15);
        assert_eq!(obs.rows[0][0], 1.0);
        assert_eq!((obs.rows[0][1], obs.rows[0][2]), (av.state.position.x, av.state.position.y));
        let mut last = 0.0;
        for (row, id) in obs.rows.iter().zip(&obs.ids).skip(1) {
            match id {
                Some(id) => {
                    let v = sim.vehicles().iter().find(|v| v.id == *id).unwrap();
                    assert_eq!(v.role, Role::Hv);
                    let rel = v.state.position - av.state.position;
                    assert!((row[1] - rel.x).abs() < 1e-12 && (row[2] - rel.y).abs() < 1e-12);
                    let d = rel.norm();
                    assert!(d >= last && d <= 100.0);
                    last = d;
                }
                None => assert_eq!(*row, [0.0; 5]),
            }
        }
        // No HV starts within the clearance of the AV.
        for v in sim.vehicles().iter().skip(1) {
            assert!((v.state.position - av.state.position).norm() >= 20.0);
        }
    }
}

#[test]
fn standing_still_times_out_and_earns_no_efficiency() {
    let mut sim = Simulator::new(SimConfig::default()).unwrap();
    sim.reset(3);
    let mut driver = ActionDriver::new(&sim);
    let mut last = None;
    // 20 s at 5 decisions per second.
    let steps = (sim.config().max_episode_time * sim.config().policy_rate_hz).round() as u32;
    for _ in 0..steps + 10 {
        driver.set_action(HighLevelAction::SlowDown);
        let out = sim.step(&mut driver);
        let done = out.done;
        last = Some(out);
        if done {
            break;
        }
    }
    let out = last.unwrap();
    assert!(out.timed_out && out.done && !out.arrived && !out.collided, "{out:?}");
    assert_eq!(out.step, steps);
    assert_eq!(steps, 100);
    assert_eq!(out.reward.r_e, 0.0);
    assert!(sim.av().unwrap().state.speed < 0.01);
}

#[test]
fn always_speeding_up_crashes_sometimes_and_arrives_sometimes() {
    // The HVs do not all yield to a reckless AV: there is something to learn.
    let mut sim = Simulator::new(SimConfig::default()).unwrap();
    let (mut arrived, mut collided) = (0, 0);
    for seed in 0..200 {
        sim.reset(seed);
        let mut driver = ActionDriver::new(&sim);
        loop {
            driver.set_action(HighLevelAction::SpeedUp);
            let out = sim.step(&mut driver);
            if out.done {
                arrived += u32::from(out.arrived);
                collided += u32::from(out.collided);
                break;
            }
        }
    }
    println!("always speed up: {arrived}/200 arrived, {collided} collided");
    assert!(collided > 5 && arrived > 50, "arrived {arrived}, collided {collided}");
}

#[test]
fn hv_buffers_hold_the_last_20_positions_sampled_every_200_ms() {
    let mut sim = Simulator::new(SimConfig::default()).unwrap();
    sim.reset(11);
    let mut driver = ActionDriver::new(&sim);
    // Record every HV's position at each sub-step to compare with the buffers.
    let mut track: std::collections::HashMap<u32, Vec<socialdrive_sim::geometry::Vec2>> = Default::default();
    for _ in 0..(8 * 15) {
        sim.advance(&mut driver);
        for v in sim.vehicles().iter().filter(|v| v.role == Role::Hv) {
            track.entry(v.id).or_default().push(v.state.position);
        }
    }
    let truth = sim.ground_truth();
    let mut full = 0;
    for v in sim.vehicles().iter().filter(|v| v.role == Role::Hv) {
        let buf: Vec<_> = v.history.oldest_first().collect();
        assert!(buf.len() <= 20);
        assert_eq!(*buf.last().unwrap(), v.state.position, "newest entry is the latest sample");
        let seen = &track[&v.id];
        if buf.len() == 20 && seen.len() >= 60 {
            full += 1;
            // Every third sub-step (0.2 s at 15 Hz), oldest first.
            let n = seen.len();
            for (k, p) in buf.iter().enumerate() {
                let sub = n - 1 - 3 * (19 - k);
                assert_eq!(*p, seen[sub], "vehicle {} entry {k}", v.id);
            }
        }
        let gt = truth.iter().find(|g| g.id == v.id).unwrap();
        assert_eq!(gt.style, v.style);
        assert_eq!(gt.intention, sim.route_of(v).turn);
    }
    assert!(full > 0, "no HV had a full buffer");
}

/// How far the AV rolls from 9 m/s once the policy starts saying SLOW_DOWN, at a decision
/// rate [m]: the ladder 9 → 4.5 → 0 m/s takes two decisions.
fn stopping_distance(policy_rate_hz: f64) -> f64 {
    let config = SimConfig {
        policy_rate_hz,
        traffic: socialdrive_sim::config::TrafficConfig {
            arrival_rate: 0.0,
            initial_attempts: 0,
            ..Default::default()
        },
        ..Default::default()
    };
    let mut sim = Simulator::new(config).unwrap();
    let mut driver = ActionDriver::new(&sim);
    let start = sim.av().unwrap().s;
    while sim.av().unwrap().state.speed > 0.05 {
        driver.set_action(HighLevelAction::SlowDown);
        sim.step(&mut driver);
    }
    sim.av().unwrap().s - start
}

#[test]
fn deciding_at_5_hz_stops_the_av_sooner_than_at_1_hz() {
    let (at_1, at_5) = (stopping_distance(1.0), stopping_distance(5.0));
    println!("stopping distance from 9 m/s under SLOW_DOWN: {at_1:.1} m at 1 Hz, {at_5:.1} m at 5 Hz");
    // At 1 Hz the second step down comes a second later, ~4.5 m further on.
    assert!(at_1 - at_5 > 2.0, "1 Hz: {at_1:.2} m, 5 Hz: {at_5:.2} m");
}
