//! The three driving styles of the paper (Table II) and the three intentions.

use crate::idm::IdmParams;
use serde::{Deserialize, Serialize};

/// A human driver's style. The discriminants match `socialdrive_msgs/HvGroundTruth`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Style {
    Aggressive = 0,
    Moderate = 1,
    Conservative = 2,
}

impl Style {
    pub const ALL: [Style; 3] = [Style::Aggressive, Style::Moderate, Style::Conservative];

    pub fn index(self) -> usize {
        self as usize
    }

    /// The paper's IDM parameters for the style; desired speeds (which the paper does not
    /// give) are 10 / 9 / 8 m/s around highway-env's 9 m/s target.
    pub fn default_idm(self) -> IdmParams {
        let (desired_speed, time_headway, jam_distance, max_acceleration, comfortable_deceleration) = match self {
            Style::Aggressive => (10.0, 1.0, 2.0, 5.0, 5.0),
            Style::Moderate => (9.0, 1.5, 5.0, 2.5, 4.0),
            Style::Conservative => (8.0, 2.0, 8.0, 1.5, 2.0),
        };
        IdmParams {
            desired_speed,
            time_headway,
            jam_distance,
            max_acceleration,
            comfortable_deceleration,
            exponent: 4.0,
        }
    }
}
