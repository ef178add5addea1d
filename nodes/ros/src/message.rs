//! The bridge between `socialdrive_msgs` types and ros2-client: [`Wire<M>`] is a transparent
//! newtype (same serde shape, so the same CDR bytes) that implements `ros2_client::Message`,
//! which the orphan rule does not let this crate implement on the message types themselves.

use serde::{Deserialize, Serialize};
use socialdrive_msgs::RosMessage;

/// A message as ros2-client sends and receives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
#[serde(bound = "M: RosMessage")]
pub struct Wire<M>(pub M);

impl<M: RosMessage> ros2_client::Message for Wire<M> {}

/// The ros2-client type name of `M` (`pkg`, `Type`), which becomes
/// `pkg::msg::dds_::Type_` on the wire.
pub fn type_name<M: RosMessage>() -> ros2_client::MessageTypeName {
    ros2_client::MessageTypeName::new(M::PACKAGE, M::NAME)
}
