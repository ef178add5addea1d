//! The node's clock: with `use_sim_time` it follows `/clock` (the newest time received; zero
//! before the first, as in rclcpp), otherwise the wall clock (time since the Unix epoch).

use crate::context::{RosNode, RosSubscription};
use crate::qos;
use socialdrive_msgs::builtin_interfaces::Time;
use socialdrive_msgs::rosgraph_msgs::Clock;
use std::time::{SystemTime, UNIX_EPOCH};

/// A ROS time source.
pub enum RosClock {
    Wall,
    Sim { clock: Box<RosSubscription<Clock>>, latest: Time },
}

impl RosClock {
    /// The clock of `node`: `/clock` when `use_sim_time`, else the wall clock.
    pub fn new(node: &mut RosNode, use_sim_time: bool) -> anyhow::Result<Self> {
        if use_sim_time {
            Ok(Self::Sim {
                clock: Box::new(node.subscription::<Clock>("/clock", &qos::clock())?),
                latest: Time::default(),
            })
        } else {
            Ok(Self::Wall)
        }
    }

    /// The current time.
    pub fn now(&mut self) -> Time {
        match self {
            Self::Wall => wall_time(),
            Self::Sim { clock, latest } => {
                while let Some(c) = clock.try_recv() {
                    *latest = c.clock;
                }
                latest.clone()
            }
        }
    }

    pub fn is_sim_time(&self) -> bool {
        matches!(self, Self::Sim { .. })
    }
}

/// Wall time as a ROS time.
pub fn wall_time() -> Time {
    let d = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default();
    Time { sec: d.as_secs().min(i32::MAX as u64) as i32, nanosec: d.subsec_nanos() }
}

/// Seconds from a ROS time.
pub fn secs(t: &Time) -> f64 {
    f64::from(t.sec) + f64::from(t.nanosec) * 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_time_is_now() {
        let t = wall_time();
        let now = SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs_f64();
        assert!((secs(&t) - now).abs() < 1.0);
        assert!(RosClock::Wall.now().sec > 1_600_000_000);
    }
}
