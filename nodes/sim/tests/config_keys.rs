//! Every scenario key does something, or is refused by name.

use socialdrive_sim::kinematics::Control;
use socialdrive_sim::{AvCommand, SimConfig, Simulator};

fn load(overrides: &[(&str, &str)]) -> Result<SimConfig, String> {
    let o: Vec<(String, String)> = overrides.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    socialdrive_params::load::<SimConfig>(&[] as &[&str], &o, "/simulator").map_err(|e| e.to_string())
}

/// The AV's speed gain over one sub-step when commanded `accel` [m/s²].
fn av_gain(config: SimConfig, accel: f64) -> f64 {
    let mut sim = Simulator::new(config).unwrap();
    let before = sim.av().unwrap().state.speed;
    sim.substep(Some(AvCommand { control: Control { acceleration: accel, steering: 0.0 }, committed: None }));
    (sim.av().unwrap().state.speed - before) / sim.config().dt()
}

#[test]
fn av_max_acceleration_limits_every_command() {
    let default = SimConfig::default();
    assert_eq!(default.av.max_acceleration, 5.0);
    assert!((av_gain(default, 20.0) - 5.0).abs() < 1e-9);
    // Below the former hidden floor of 5 m/s² the key now takes effect (with the rule-based
    // IDM's acceleration under it).
    let low = load(&[("av.max_acceleration", "3.0"), ("av.rule_based_idm.max_acceleration", "2.0")]).unwrap();
    assert!((av_gain(low, 20.0) - 3.0).abs() < 1e-9);
    let high = load(&[("av.max_acceleration", "7.5")]).unwrap();
    assert!((av_gain(high, 20.0) - 7.5).abs() < 1e-9);
}

#[test]
fn a_rule_based_idm_faster_than_the_av_can_go_is_refused() {
    let e = load(&[("av.max_acceleration", "2.0")]).unwrap_err();
    assert!(e.contains("av.rule_based_idm.max_acceleration") && e.contains("av.max_acceleration (2)"), "{e}");
}

#[test]
fn mobil_keys_are_refused_in_the_single_lane_layout() {
    let e = load(&[("mobil.politeness", "0.5")]).unwrap_err();
    assert!(e.contains("mobil"), "{e}");
}

#[test]
fn style_weights_that_sum_to_infinity_are_refused_not_sampled() {
    let e = load(&[("traffic.style_weights", "[1.0e308, 1.0e308, 1.0]")]).unwrap_err();
    assert!(e.contains("traffic.style_weights") && e.contains("finite"), "{e}");
    let e = load(&[("traffic.intention_weights", "[0.0, 0.0, 0.0]")]).unwrap_err();
    assert!(e.contains("traffic.intention_weights"), "{e}");
    // A weight of its own that is infinite is named by index.
    let e = load(&[("traffic.style_weights", "[.inf, 1.0, 1.0]")]).unwrap_err();
    assert!(e.contains("traffic.style_weights[0]"), "{e}");
}
