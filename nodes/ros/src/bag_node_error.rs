//! The error of the recorder and the player: the bag's own, or a DDS / ROS 2 failure.

use socialdrive_bags::BagError;

/// Why recording or playing failed.
#[derive(Debug, thiserror::Error)]
pub enum BagNodeError {
    /// Writing or reading the bag failed, or an option is invalid (names the bag).
    #[error(transparent)]
    Bag(#[from] BagError),
    /// A DDS / ROS 2 operation failed: what was being done, and the middleware's reason.
    #[error("DDS: {0}")]
    Dds(String),
}

impl BagNodeError {
    /// The bag error, if it is one (e.g. the damage a player met).
    pub fn bag(&self) -> Option<&BagError> {
        match self {
            Self::Bag(e) => Some(e),
            Self::Dds(_) => None,
        }
    }
}
