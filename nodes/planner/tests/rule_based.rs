//! The rule-based AV, from observed states only, over many seeded episodes.

use socialdrive_planner::PlannerDriver;
use socialdrive_sim::{SimConfig, Simulator};

#[test]
fn rule_based_av_crosses_safely_in_most_episodes() {
    let mut sim = Simulator::new(SimConfig::default()).unwrap();
    let (mut arrived, mut collided, n) = (0u64, 0u64, 200u64);
    let mut travel = Vec::new();
    for seed in 0..n {
        sim.reset(seed);
        let mut driver = PlannerDriver::new(&sim);
        loop {
            let out = sim.step(&mut driver);
            if out.done {
                arrived += u64::from(out.arrived);
                collided += u64::from(out.collided);
                if out.arrived {
                    travel.push(out.time);
                }
                break;
            }
        }
        assert_eq!(driver.fallbacks, 0);
        assert_eq!(sim.stats().hv_collisions, 0);
    }
    let mean_travel = travel.iter().sum::<f64>() / travel.len().max(1) as f64;
    println!("rule-based AV: {arrived}/{n} arrived, {collided} collided, mean travel time {mean_travel:.1} s");
    // The README's figures: 0 collisions (held exactly), 167 of 200 arrivals (held ≥ 80 %).
    assert_eq!(collided, 0, "{collided} collisions in {n} episodes");
    assert!(arrived >= n * 8 / 10, "only {arrived}/{n} arrived");
}
