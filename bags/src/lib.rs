//! rosbag2-profile MCAP bags: writer, readers, recovery, recorder and player
