"""QoS profiles of ROS 2 that the Cyclone DDS peers use, so each peer matches the nodes' topics
with the same settings."""
from cyclonedds.core import Policy, Qos
from cyclonedds.util import duration

# rmw's default profile (rmw_qos_profile_default): reliable, volatile, keep last 10. The nodes'
# topics and the parameter services use it.
DEFAULT = Qos(Policy.Reliability.Reliable(duration(seconds=1)), Policy.Durability.Volatile,
              Policy.History.KeepLast(10))
