//! The simulator's state as `socialdrive_msgs` messages: what the simulator node publishes and
//! what in-process recordings write, built by one set of functions so the two never differ.

use crate::sim::{Simulator, StepOutcome};
use crate::vehicle::Role;
use socialdrive_msgs::builtin_interfaces::Time;
use socialdrive_msgs::msg;
use socialdrive_msgs::std_msgs::Header;

/// Frame of every position: the intersection frame (origin at the centre, x east, y north).
pub const FRAME_ID: &str = "intersection";

/// A ROS time from seconds (rounded to the nanosecond; negative and non-finite clamp to 0).
pub fn time_from_secs(t: f64) -> Time {
    let ns = if t.is_finite() && t > 0.0 { (t * 1e9).round() as u64 } else { 0 };
    time_from_nanos(ns)
}

pub fn time_from_nanos(ns: u64) -> Time {
    Time { sec: (ns / 1_000_000_000).min(i32::MAX as u64) as i32, nanosec: (ns % 1_000_000_000) as u32 }
}

pub fn nanos_from_time(t: &Time) -> u64 {
    (t.sec.max(0) as u64) * 1_000_000_000 + u64::from(t.nanosec)
}

fn header(stamp: Time) -> Header {
    Header { stamp, frame_id: FRAME_ID.to_string() }
}

/// Every vehicle, the AV first.
pub fn vehicle_states(sim: &Simulator, stamp: Time) -> msg::VehicleStateArray {
    let vehicles = sim
        .vehicles()
        .iter()
        .map(|v| {
            let vel = v.velocity();
            msg::VehicleState {
                id: v.id,
                role: match v.role {
                    Role::Av => msg::VehicleState::ROLE_AV,
                    Role::Hv => msg::VehicleState::ROLE_HV,
                },
                x: v.state.position.x,
                y: v.state.position.y,
                vx: vel.x,
                vy: vel.y,
                heading: v.state.heading,
                speed: v.state.speed,
                length: v.length,
                width: v.width,
            }
        })
        .collect();
    msg::VehicleStateArray { header: header(stamp), vehicles }
}

/// Each HV's buffer of its last positions, oldest first, zero-padded after `valid`.
pub fn hv_trajectories(sim: &Simulator, stamp: Time) -> msg::HvTrajectoryArray {
    let trajectories = sim
        .vehicles()
        .iter()
        .filter(|v| v.role == Role::Hv)
        .map(|v| {
            let mut t = msg::HvTrajectory { id: v.id, ..Default::default() };
            for (slot, p) in t.positions.iter_mut().zip(v.history.oldest_first()) {
                *slot = msg::Position2D { x: p.x, y: p.y };
                t.valid += 1;
            }
            t
        })
        .collect();
    msg::HvTrajectoryArray { header: header(stamp), sample_period: sim.config().trajectory.sample_period, trajectories }
}

/// Style, intention and origin of every HV (for evaluating the DPL only).
pub fn ground_truth(sim: &Simulator, stamp: Time) -> msg::GroundTruthArray {
    let vehicles = sim
        .ground_truth()
        .iter()
        .map(|g| msg::HvGroundTruth {
            id: g.id,
            style: g.style as u8,
            intention: g.intention as u8,
            origin_arm: g.origin as u8,
        })
        .collect();
    msg::GroundTruthArray { header: header(stamp), vehicles }
}

/// A policy step's outcome; `phi` is the coordination tendency it was rewarded with [rad].
pub fn step_outcome(out: &StepOutcome, phi: f64, stamp: Time) -> msg::StepOutcome {
    let r = &out.reward;
    msg::StepOutcome {
        header: header(stamp),
        episode: out.episode,
        step: out.step,
        r_c: r.r_c,
        r_e: r.r_e,
        r_a: r.r_a,
        r_ego: r.r_ego,
        r_coord: r.r_coord,
        r_global: r.r_global,
        phi,
        collided: out.collided,
        arrived: out.arrived,
        timed_out: out.timed_out,
        done: out.done,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{NoAv, SimConfig};

    #[test]
    fn times_round_trip_through_nanoseconds() {
        let t = time_from_secs(12.345_678_901);
        assert_eq!((t.sec, t.nanosec), (12, 345_678_901));
        assert_eq!(nanos_from_time(&t), 12_345_678_901);
        assert_eq!(time_from_secs(f64::NAN), Time { sec: 0, nanosec: 0 });
    }

    #[test]
    fn messages_carry_the_simulator_state() {
        let mut sim = Simulator::new(SimConfig::default()).unwrap();
        sim.reset(4);
        for _ in 0..3 {
            sim.step(&mut NoAv);
        }
        let stamp = time_from_secs(sim.time());
        let states = vehicle_states(&sim, stamp.clone());
        assert_eq!(states.vehicles.len(), sim.vehicles().len());
        assert_eq!(states.vehicles[0].role, msg::VehicleState::ROLE_AV);
        assert_eq!(states.header.frame_id, FRAME_ID);
        let v = &sim.vehicles()[1];
        let m = &states.vehicles[1];
        assert_eq!((m.id, m.x, m.y, m.speed), (v.id, v.state.position.x, v.state.position.y, v.state.speed));
        let traj = hv_trajectories(&sim, stamp.clone());
        assert_eq!(traj.trajectories.len(), sim.vehicles().len() - 1);
        let t = &traj.trajectories[0];
        let hist: Vec<_> = sim.vehicles()[1].history.oldest_first().collect();
        assert_eq!(t.valid as usize, hist.len());
        assert_eq!(t.positions[t.valid as usize - 1].x, hist.last().unwrap().x);
        assert!(t.positions[t.valid as usize..].iter().all(|p| p.x == 0.0 && p.y == 0.0));
        let gt = ground_truth(&sim, stamp);
        assert_eq!(gt.vehicles.len(), traj.trajectories.len());
    }
}
