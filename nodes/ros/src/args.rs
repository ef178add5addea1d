//! `--ros-args` parsing with rcl's semantics.
//!
//! Recognised inside `--ros-args … [--]` (several such sections may appear; each ends at `--`
//! or at the end of the arguments):
//! - `-p name:=value` / `--param name:=value`: a parameter override (dotted keys for nested
//!   sections), the value parsed later as YAML, as rcl does;
//! - `--params-file FILE`: a ROS 2 params file, applied in order before the overrides;
//! - `-r from:=to` / `--remap from:=to`: a topic remap; `__ns:=/ns` and `__node:=name` set the
//!   node's namespace and name; a rule may be limited to one node as `node:from:=to`;
//! - `--log-level LEVEL` or `--log-level name:=LEVEL` (`debug`, `info`, `warn`, `error`,
//!   `fatal`, any case);
//! - `-e /path` / `--enclave /path`: the DDS Security enclave (see [`crate::security`]; the
//!   last one wins).
//!
//! Everything outside the sections is returned to the caller untouched, in order.

use std::path::PathBuf;

/// Why `--ros-args` could not be parsed; each names the offending argument.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArgsError {
    #[error("--ros-args: `{flag}` needs a value")]
    MissingValue { flag: String },
    #[error("--ros-args: `{flag} {value}`: expected NAME:=VALUE")]
    NotAnAssignment { flag: String, value: String },
    #[error("--ros-args: `{flag} {value}`: empty name before `:=`")]
    EmptyName { flag: String, value: String },
    #[error("--ros-args: unknown log level `{0}` (expected debug, info, warn, error or fatal)")]
    BadLogLevel(String),
    #[error("--ros-args: unknown argument `{0}` (expected -p, --params-file, -r, --log-level, --enclave or --)")]
    Unknown(String),
}

/// One remap rule `[node:]from:=to`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RemapRule {
    /// The node the rule applies to (`None`: every node of the process).
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

/// Severity threshold of a `--log-level` argument.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogLevel {
    Debug,
    Info,
    Warn,
    Error,
    Fatal,
}

impl LogLevel {
    fn parse(s: &str) -> Result<Self, ArgsError> {
        match s.to_ascii_lowercase().as_str() {
            "debug" => Ok(Self::Debug),
            "info" => Ok(Self::Info),
            "warn" | "warning" => Ok(Self::Warn),
            "error" => Ok(Self::Error),
            "fatal" => Ok(Self::Fatal),
            _ => Err(ArgsError::BadLogLevel(s.to_owned())),
        }
    }

    /// The `tracing` filter directive for this level (`fatal` maps to `error`).
    pub fn as_filter(self) -> &'static str {
        match self {
            Self::Debug => "debug",
            Self::Info => "info",
            Self::Warn => "warn",
            Self::Error | Self::Fatal => "error",
        }
    }
}

/// Everything given inside `--ros-args` sections.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RosArgs {
    pub params_files: Vec<PathBuf>,
    /// `-p` overrides in order: `(name, value)`.
    pub param_overrides: Vec<(String, String)>,
    /// Remap rules in order, `__ns` and `__node` included.
    pub remaps: Vec<RemapRule>,
    /// `--log-level LEVEL` (`None` as logger name) and `--log-level name:=LEVEL`.
    pub log_levels: Vec<(Option<String>, LogLevel)>,
    /// `--enclave /path` (validated when the participant is created).
    pub enclave: Option<String>,
}

impl RosArgs {
    /// The namespace set by `__ns:=` for node `node` (the last rule wins, as in rcl).
    pub fn namespace_for(&self, node: &str) -> Option<&str> {
        self.special("__ns", node)
    }

    /// The name set by `__node:=` (or `__name:=`) for node `node`.
    pub fn node_name_for(&self, node: &str) -> Option<&str> {
        self.special("__node", node).or_else(|| self.special("__name", node))
    }

    fn special(&self, key: &str, node: &str) -> Option<&str> {
        self.remaps
            .iter()
            .rev()
            .find(|r| r.from == key && r.node.as_deref().is_none_or(|n| n == node))
            .map(|r| r.to.as_str())
    }

    /// The topic remap rules (not `__ns` / `__node`) that apply to node `node`.
    pub fn topic_remaps_for<'a>(&'a self, node: &'a str) -> impl Iterator<Item = &'a RemapRule> + 'a {
        self.remaps.iter().filter(move |r| !r.from.starts_with("__") && r.node.as_deref().is_none_or(|n| n == node))
    }

    /// A `tracing` env-filter string from the `--log-level` arguments (`None` if none given).
    pub fn log_filter(&self) -> Option<String> {
        if self.log_levels.is_empty() {
            return None;
        }
        let parts: Vec<String> = self
            .log_levels
            .iter()
            .map(|(name, level)| match name {
                None => level.as_filter().to_owned(),
                Some(n) => format!("{}={}", n.replace(['.', '/'], "::"), level.as_filter()),
            })
            .collect();
        Some(parts.join(","))
    }
}

fn assignment(flag: &str, value: &str) -> Result<(String, String), ArgsError> {
    let (flag, value) = (flag.to_owned(), value.to_owned());
    match socialdrive_params::split_assignment(&value) {
        Ok((k, v)) => Ok((k.to_owned(), v.to_owned())),
        Err(socialdrive_params::AssignmentError::NotAnAssignment) => Err(ArgsError::NotAnAssignment { flag, value }),
        Err(socialdrive_params::AssignmentError::EmptyName) => Err(ArgsError::EmptyName { flag, value }),
    }
}

fn remap_rule(flag: &str, value: &str) -> Result<RemapRule, ArgsError> {
    let (lhs, to) = assignment(flag, value)?;
    // `node:from` — a colon that is not part of `:=` (split above) limits the rule to a node.
    let (node, from) = match lhs.split_once(':') {
        Some((n, f)) if !n.is_empty() && !f.is_empty() => (Some(n.to_owned()), f.to_owned()),
        _ => (None, lhs),
    };
    Ok(RemapRule { node, from, to })
}

/// Splits `args` into the ROS arguments and the rest (returned in order).
pub fn parse_ros_args(args: &[String]) -> Result<(RosArgs, Vec<String>), ArgsError> {
    let mut ros = RosArgs::default();
    let mut rest = Vec::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a != "--ros-args" {
            rest.push(a.clone());
            continue;
        }
        while let Some(flag) = it.next() {
            let flag = flag.as_str();
            if flag == "--" {
                break;
            }
            if flag == "--ros-args" {
                continue;
            }
            let mut value = || it.next().ok_or_else(|| ArgsError::MissingValue { flag: flag.to_owned() });
            match flag {
                "-p" | "--param" => {
                    let v = value()?;
                    ros.param_overrides.push(assignment(flag, v)?);
                }
                "--params-file" => ros.params_files.push(PathBuf::from(value()?)),
                "-r" | "--remap" => {
                    let v = value()?;
                    ros.remaps.push(remap_rule(flag, v)?);
                }
                "--log-level" => {
                    let v = value()?;
                    match socialdrive_params::split_assignment(v) {
                        Ok((name, level)) => ros.log_levels.push((Some(name.to_owned()), LogLevel::parse(level)?)),
                        Err(socialdrive_params::AssignmentError::EmptyName) => {
                            return Err(ArgsError::EmptyName { flag: flag.to_owned(), value: v.clone() });
                        }
                        Err(socialdrive_params::AssignmentError::NotAnAssignment) => {
                            ros.log_levels.push((None, LogLevel::parse(v)?))
                        }
                    }
                }
                "-e" | "--enclave" => ros.enclave = Some(value()?.clone()),
                other => return Err(ArgsError::Unknown(other.to_owned())),
            }
        }
    }
    Ok((ros, rest))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn everything_rcl_accepts_is_parsed_and_the_rest_returned_in_order() {
        let (ros, rest) = parse_ros_args(&s(&[
            "--episodes",
            "3",
            "--ros-args",
            "-p",
            "seed:=7",
            "--params-file",
            "a.yaml",
            "-r",
            "__ns:=/robot",
            "-r",
            "__node:=sim2",
            "-r",
            "/planner/control:=/ctrl",
            "--log-level",
            "DEBUG",
            "--log-level",
            "socialdrive_ros:=warn",
            "--enclave",
            "/socialdrive/sim",
            "--",
            "tail",
        ]))
        .unwrap();
        assert_eq!(rest, s(&["--episodes", "3", "tail"]));
        assert_eq!(ros.param_overrides, vec![("seed".to_owned(), "7".to_owned())]);
        assert_eq!(ros.params_files, vec![PathBuf::from("a.yaml")]);
        assert_eq!(ros.namespace_for("simulator"), Some("/robot"));
        assert_eq!(ros.node_name_for("simulator"), Some("sim2"));
        let topics: Vec<_> = ros.topic_remaps_for("simulator").collect();
        assert_eq!(topics.len(), 1);
        assert_eq!((topics[0].from.as_str(), topics[0].to.as_str()), ("/planner/control", "/ctrl"));
        assert_eq!(ros.log_filter().unwrap(), "debug,socialdrive_ros=warn");
        assert_eq!(ros.enclave.as_deref(), Some("/socialdrive/sim"));
    }

    #[test]
    fn sections_end_at_the_end_and_node_prefixed_rules_apply_to_that_node_only() {
        let (ros, rest) = parse_ros_args(&s(&["a", "--ros-args", "-r", "planner:__ns:=/x", "-p", "v:="])).unwrap();
        assert_eq!(rest, s(&["a"]));
        assert_eq!(ros.namespace_for("planner"), Some("/x"));
        assert_eq!(ros.namespace_for("simulator"), None);
        assert_eq!(ros.param_overrides, vec![("v".to_owned(), String::new())]);
        assert_eq!(ros.log_filter(), None);
    }

    #[test]
    fn bad_arguments_are_named() {
        let err = |v: &[&str]| parse_ros_args(&s(v)).unwrap_err().to_string();
        assert!(err(&["--ros-args", "-p"]).contains("`-p` needs a value"));
        assert!(err(&["--ros-args", "-p", "seed=3"]).contains("`-p seed=3`: expected NAME:=VALUE"));
        assert!(err(&["--ros-args", "-r", ":=/x"]).contains("empty name"));
        assert!(err(&["--ros-args", "--log-level", "loud"]).contains("unknown log level `loud`"));
        assert!(err(&["--ros-args", "--frobnicate"]).contains("unknown argument `--frobnicate`"));
        assert!(err(&["--ros-args", "--enclave"]).contains("`--enclave` needs a value"));
    }
}
