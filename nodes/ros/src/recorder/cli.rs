//! `socialdrive record …`: flags after `ros2 bag record`, plus `--ros-args`.

use std::path::PathBuf;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{Context as _, bail};
use clap::Parser;
use socialdrive_bags::{Compression, WriterOptions};

use super::{RecordConfig, record};
use crate::args::{RosArgs, parse_ros_args};
use crate::shutdown::Shutdown;

/// Chunk compression on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CompressionArg {
    /// zstd-compressed chunks.
    Zstd,
    /// Uncompressed chunks.
    None,
}

/// Records ROS 2 topics into a rosbag2 MCAP bag (stop with Ctrl-C).
#[derive(Debug, Clone, Parser)]
#[command(name = "socialdrive record")]
pub struct RecordArgs {
    /// Topics to record, e.g. /simulator/vehicle_states.
    pub topics: Vec<String>,
    /// Record every discovered topic.
    #[arg(short = 'a', long)]
    pub all: bool,
    /// Bag directory [default: rosbag2_YYYY_MM_DD-HH_MM_SS, UTC].
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// Stop after this many seconds [s].
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub max_duration: Option<f64>,
    /// Stop after this many messages.
    #[arg(long, value_name = "COUNT")]
    pub max_messages: Option<u64>,
    /// Chunk compression.
    #[arg(long, value_enum, default_value = "zstd")]
    pub compression: CompressionArg,
    /// With --all: also /rosout, /parameter_events and non-ROS DDS topics.
    #[arg(long)]
    pub include_hidden_topics: bool,
    /// With --all: also service request / reply topics (rq/, rr/).
    #[arg(long)]
    pub include_services: bool,
    /// Log times from /clock (same as `--ros-args -p use_sim_time:=true`).
    #[arg(long)]
    pub use_sim_time: bool,
    /// Subscription history depth [samples].
    #[arg(long, default_value_t = 1000)]
    pub history_depth: u32,
    /// Longest time between flushes to disk [ms]: what a SIGKILL of the recorder can lose at
    /// most (also the ROS parameter `flush_interval_ms`, which overrides it).
    #[arg(long, default_value_t = 500, value_name = "MS")]
    pub flush_interval_ms: u64,
}

impl RecordArgs {
    /// The recorder's configuration (`use_sim_time` from the flag or the ROS parameter).
    pub fn to_config(&self, ros_args: RosArgs) -> anyhow::Result<RecordConfig> {
        if !self.all && self.topics.is_empty() {
            bail!("name the topics to record, or pass -a/--all");
        }
        let max_duration = match self.max_duration {
            None => None,
            Some(s) if s.is_finite() && s > 0.0 => Some(Duration::from_secs_f64(s)),
            Some(s) => bail!("--max-duration {s}: must be a positive number of seconds"),
        };
        let flush_interval_ms = param_u64(&ros_args, "flush_interval_ms")?.unwrap_or(self.flush_interval_ms);
        if flush_interval_ms == 0 {
            bail!("--flush-interval-ms / flush_interval_ms 0: must be ≥ 1 ms");
        }
        let use_sim_time = self.use_sim_time || param_bool(&ros_args, "use_sim_time")?.unwrap_or(false);
        Ok(RecordConfig {
            output: self.output.clone().unwrap_or_else(default_bag_name),
            topics: self.topics.clone(),
            all: self.all,
            include_hidden_topics: self.include_hidden_topics,
            include_services: self.include_services,
            writer: WriterOptions {
                compression: match self.compression {
                    CompressionArg::Zstd => Compression::Zstd,
                    CompressionArg::None => Compression::None,
                },
                ..WriterOptions::default()
            },
            history_depth: self.history_depth,
            flush_interval: Duration::from_millis(flush_interval_ms),
            max_duration,
            max_messages: self.max_messages,
            use_sim_time,
            ros_args,
            ..RecordConfig::default()
        })
    }
}

/// The last `-p name:=value` of a boolean parameter.
pub(crate) fn param_bool(ros_args: &RosArgs, name: &str) -> anyhow::Result<Option<bool>> {
    match ros_args.param_overrides.iter().rev().find(|(k, _)| k == name) {
        None => Ok(None),
        Some((_, v)) => match v.trim().to_ascii_lowercase().as_str() {
            "true" => Ok(Some(true)),
            "false" => Ok(Some(false)),
            other => bail!("-p {name}:={other}: must be true or false"),
        },
    }
}

/// The last `-p name:=value` of an unsigned integer parameter.
pub(crate) fn param_u64(ros_args: &RosArgs, name: &str) -> anyhow::Result<Option<u64>> {
    match ros_args.param_overrides.iter().rev().find(|(k, _)| k == name) {
        None => Ok(None),
        Some((_, v)) => match v.trim().parse() {
            Ok(n) => Ok(Some(n)),
            Err(_) => bail!("-p {name}:={v}: must be a whole number ≥ 0"),
        },
    }
}

/// Parses `args` (what follows `socialdrive record`, `--ros-args …` included).
pub fn parse_record_args(args: &[String]) -> anyhow::Result<Option<(RecordArgs, RosArgs)>> {
    let (ros_args, rest) = parse_ros_args(args)?;
    match RecordArgs::try_parse_from(std::iter::once("socialdrive record".to_string()).chain(rest)) {
        Ok(a) => Ok(Some((a, ros_args))),
        Err(e) if matches!(e.kind(), clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion) => {
            print!("{e}");
            Ok(None)
        }
        Err(e) => Err(anyhow::anyhow!("{e}")),
    }
}

/// `socialdrive record [TOPICS]… [-a] [-o DIR] … [--ros-args …]`: records until Ctrl-C /
/// SIGTERM or a limit, then prints the bag's summary. `args` are the arguments after the
/// subcommand.
pub fn record_command(args: &[String]) -> anyhow::Result<()> {
    let Some((args, ros_args)) = parse_record_args(args)? else { return Ok(()) };
    let config = args.to_config(ros_args)?;
    let shutdown = Shutdown::on_signals().context("installing the SIGINT / SIGTERM handlers")?;
    let summary = record(&config, &shutdown)?;
    println!(
        "recorded {} messages on {} topics in {} ({:.3} s)",
        summary.message_count,
        summary.topic_message_counts.len(),
        summary.dir.display(),
        summary.duration_ns() as f64 * 1e-9
    );
    for (topic, count) in &summary.topic_message_counts {
        println!("  {topic}: {count}");
    }
    Ok(())
}

/// `rosbag2_YYYY_MM_DD-HH_MM_SS` of the current UTC time.
fn default_bag_name() -> PathBuf {
    let secs = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    PathBuf::from(bag_name_at(secs))
}

fn bag_name_at(unix_secs: u64) -> String {
    let days = (unix_secs / 86_400) as i64;
    let rem = unix_secs % 86_400;
    let (y, m, d) = civil_from_days(days);
    format!("rosbag2_{y:04}_{m:02}_{d:02}-{:02}_{:02}_{:02}", rem / 3600, rem % 3600 / 60, rem % 60)
}

/// (year, month, day) of a day count since 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn flags_like_ros2_bag_record_become_the_config() {
        let (a, ros) = parse_record_args(&s(&[
            "/a",
            "b/c",
            "-o",
            "out",
            "--max-duration",
            "2.5",
            "--compression",
            "none",
            "--ros-args",
            "-p",
            "use_sim_time:=true",
        ]))
        .unwrap()
        .unwrap();
        let c = a.to_config(ros).unwrap();
        assert_eq!(c.topics, vec!["/a", "b/c"]);
        assert_eq!(c.output, PathBuf::from("out"));
        assert_eq!(c.max_duration, Some(Duration::from_millis(2500)));
        assert_eq!(c.writer.compression, Compression::None);
        assert!(c.use_sim_time);
        assert!(!c.all);
        assert_eq!(c.flush_interval, Duration::from_millis(500), "the default SIGKILL loss bound");
    }

    #[test]
    fn the_flush_interval_is_a_flag_and_a_ros_parameter() {
        let (a, ros) = parse_record_args(&s(&["-a", "--flush-interval-ms", "200"])).unwrap().unwrap();
        assert_eq!(a.to_config(ros).unwrap().flush_interval, Duration::from_millis(200));
        let (a, ros) =
            parse_record_args(&s(&["-a", "--flush-interval-ms", "200", "--ros-args", "-p", "flush_interval_ms:=50"]))
                .unwrap()
                .unwrap();
        assert_eq!(a.to_config(ros).unwrap().flush_interval, Duration::from_millis(50));
        let (a, ros) = parse_record_args(&s(&["-a", "--ros-args", "-p", "flush_interval_ms:=0"])).unwrap().unwrap();
        assert!(a.to_config(ros).unwrap_err().to_string().contains("flush_interval_ms"));
        let (a, ros) = parse_record_args(&s(&["-a", "--ros-args", "-p", "flush_interval_ms:=soon"])).unwrap().unwrap();
        assert!(a.to_config(ros).unwrap_err().to_string().contains("soon"));
    }

    #[test]
    fn bad_flags_are_named() {
        let (a, ros) = parse_record_args(&s(&["-a", "--max-duration", "-1"])).unwrap().unwrap();
        assert!(a.to_config(ros).unwrap_err().to_string().contains("--max-duration"));
        let (a, ros) = parse_record_args(&s(&[])).unwrap().unwrap();
        assert!(a.to_config(ros).unwrap_err().to_string().contains("--all"));
        let (a, ros) = parse_record_args(&s(&["-a", "--ros-args", "-p", "use_sim_time:=maybe"])).unwrap().unwrap();
        assert!(a.to_config(ros).unwrap_err().to_string().contains("maybe"));
        assert!(parse_record_args(&s(&["-a", "--compression", "lz4"])).unwrap_err().to_string().contains("lz4"));
    }

    #[test]
    fn default_names_carry_the_utc_date() {
        assert_eq!(bag_name_at(0), "rosbag2_1970_01_01-00_00_00");
        assert_eq!(bag_name_at(1_709_210_096), "rosbag2_2024_02_29-12_34_56");
    }
}
