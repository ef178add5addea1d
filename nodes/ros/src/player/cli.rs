//! `socialdrive play …`: flags after `ros2 bag play`, plus `--ros-args`.

use std::path::PathBuf;
use std::time::Duration;

use crate::args::{RosArgs, parse_ros_args};
use crate::shutdown::Shutdown;
use anyhow::{Context as _, bail};
use clap::Parser;

use super::{PlayConfig, play};

/// Republishes a rosbag2 MCAP bag's topics (stop with Ctrl-C).
#[derive(Debug, Clone, Parser)]
#[command(name = "socialdrive play")]
pub struct PlayArgs {
    /// The bag directory or .mcap file.
    pub bag: PathBuf,
    /// Playback speed factor (0: as fast as possible).
    #[arg(short = 'r', long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub rate: f64,
    /// Only these topics.
    #[arg(long, num_args = 1..)]
    pub topics: Vec<String>,
    /// Play again and again until stopped.
    #[arg(short = 'l', long = "loop")]
    pub loop_playback: bool,
    /// /clock publication rate [Hz]; /clock is published unless the bag has its own or
    /// --no-clock is given.
    #[arg(long, value_name = "HZ", num_args = 0..=1, default_missing_value = "40")]
    pub clock: Option<f64>,
    /// Do not publish /clock.
    #[arg(long, conflicts_with = "clock")]
    pub no_clock: bool,
    /// Longest wait for subscribers before starting [s].
    #[arg(long, default_value_t = 3.0, value_name = "SECONDS")]
    pub wait_for_subscribers: f64,
    /// Longest wait for a /clock subscriber once every other topic has one [s] (nodes that do
    /// not use simulated time never read /clock).
    #[arg(long, default_value_t = 1.0, value_name = "SECONDS")]
    pub clock_wait: f64,
}

impl PlayArgs {
    /// The player's configuration.
    pub fn to_config(&self, ros_args: RosArgs) -> anyhow::Result<PlayConfig> {
        if !(self.rate.is_finite() && self.rate >= 0.0) {
            bail!("--rate {}: must be ≥ 0 (0: as fast as possible)", self.rate);
        }
        let defaults = PlayConfig::default();
        let clock_rate_hz = self.clock.unwrap_or(defaults.clock_rate_hz);
        if !(clock_rate_hz.is_finite() && clock_rate_hz > 0.0) {
            bail!("--clock {clock_rate_hz}: must be a rate > 0 Hz");
        }
        if !(self.wait_for_subscribers.is_finite() && self.wait_for_subscribers >= 0.0) {
            bail!("--wait-for-subscribers {}: must be ≥ 0 s", self.wait_for_subscribers);
        }
        if !(self.clock_wait.is_finite() && self.clock_wait >= 0.0) {
            bail!("--clock-wait {}: must be ≥ 0 s", self.clock_wait);
        }
        Ok(PlayConfig {
            bag: self.bag.clone(),
            rate: self.rate,
            topics: self.topics.clone(),
            loop_playback: self.loop_playback,
            publish_clock: !self.no_clock,
            clock_rate_hz,
            wait_for_subscribers: Duration::from_secs_f64(self.wait_for_subscribers),
            clock_wait: Duration::from_secs_f64(self.clock_wait),
            ros_args,
            ..defaults
        })
    }
}

/// Parses `args` (what follows `socialdrive play`, `--ros-args …` included); `None` when
/// help was printed.
pub fn parse_play_args(args: &[String]) -> anyhow::Result<Option<(PlayArgs, RosArgs)>> {
    let (ros_args, rest) = parse_ros_args(args)?;
    match PlayArgs::try_parse_from(std::iter::once("socialdrive play".to_string()).chain(rest)) {
        Ok(a) => Ok(Some((a, ros_args))),
        Err(e) if matches!(e.kind(), clap::error::ErrorKind::DisplayHelp | clap::error::ErrorKind::DisplayVersion) => {
            print!("{e}");
            Ok(None)
        }
        Err(e) => Err(anyhow::anyhow!("{e}")),
    }
}

/// `socialdrive play BAG [-r RATE] [--topics T…] [--loop] [--clock [HZ]] [--ros-args …]`:
/// plays until the end (or Ctrl-C / SIGTERM) and prints what was published. `args` are the
/// arguments after the subcommand.
pub fn play_command(args: &[String]) -> anyhow::Result<()> {
    let Some((args, ros_args)) = parse_play_args(args)? else { return Ok(()) };
    let config = args.to_config(ros_args)?;
    let shutdown = Shutdown::on_signals().context("installing the SIGINT / SIGTERM handlers")?;
    let report = play(&config, &shutdown)?;
    println!(
        "published {} messages ({} failed, {} /clock) in {:.3} s over {} pass(es){}",
        report.published,
        report.failed,
        report.clock_published,
        report.wall_ns as f64 * 1e-9,
        report.passes,
        if report.interrupted { ", interrupted" } else { "" }
    );
    for (topic, count) in &report.per_topic {
        println!("  {topic}: {count}");
    }
    if !report.unmatched_at_start.is_empty() {
        println!("started with no subscriber on: {}", report.unmatched_at_start.join(", "));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn flags_like_ros2_bag_play_become_the_config() {
        let (a, ros) = parse_play_args(&s(&[
            "bagdir",
            "-r",
            "2",
            "--topics",
            "/a",
            "/b",
            "--loop",
            "--clock",
            "--ros-args",
            "-r",
            "__ns:=/x",
        ]))
        .unwrap()
        .unwrap();
        let c = a.to_config(ros).unwrap();
        assert_eq!(c.bag, PathBuf::from("bagdir"));
        assert_eq!(c.rate, 2.0);
        assert_eq!(c.topics, vec!["/a", "/b"]);
        assert!(c.loop_playback && c.publish_clock);
        assert_eq!(c.clock_rate_hz, 40.0);
        assert_eq!(c.ros_args.namespace_for("socialdrive_player"), Some("/x"));
        let (a, ros) = parse_play_args(&s(&["b", "--clock", "100"])).unwrap().unwrap();
        assert_eq!(a.to_config(ros).unwrap().clock_rate_hz, 100.0);
        let (a, ros) = parse_play_args(&s(&["b", "--no-clock"])).unwrap().unwrap();
        assert!(!a.to_config(ros).unwrap().publish_clock);
    }

    #[test]
    fn bad_flags_are_named() {
        let (a, ros) = parse_play_args(&s(&["b", "-r", "-1"])).unwrap().unwrap();
        assert!(a.to_config(ros).unwrap_err().to_string().contains("--rate"));
        assert!(parse_play_args(&s(&[])).unwrap_err().to_string().contains("BAG"));
    }
}
