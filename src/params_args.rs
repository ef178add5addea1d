//! Command-line parameters in ROS 2's spirit: `--params-file FILE` (repeatable, applied in
//! order) and `-p name:=value` overrides, loaded into a node's typed config.

use clap::Args;
use serde::de::DeserializeOwned;
use socialdrive_params::{ParamsErrors, Validate};
use std::path::PathBuf;

#[derive(Debug, Clone, Default, Args)]
pub struct ParamsArgs {
    /// ROS 2 params file (`/**: ros__parameters: ...`); repeat to layer several.
    #[arg(long = "params-file", value_name = "FILE")]
    pub params_files: Vec<PathBuf>,
    /// Override one parameter, e.g. `-p traffic.arrival_rate:=1.2` (dotted keys for nested sections).
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE", value_parser = parse_override)]
    pub overrides: Vec<(String, String)>,
}

fn parse_override(s: &str) -> Result<(String, String), String> {
    let (k, v) = s.split_once(":=").ok_or_else(|| format!("`{s}`: expected NAME:=VALUE"))?;
    if k.is_empty() {
        return Err(format!("`{s}`: empty parameter name"));
    }
    Ok((k.to_string(), v.to_string()))
}

impl ParamsArgs {
    /// Loads the config of node `node_fqn` (e.g. `/simulator`).
    pub fn load<T: DeserializeOwned + Default + Validate>(&self, node_fqn: &str) -> Result<T, ParamsErrors> {
        socialdrive_params::load(&self.params_files, &self.overrides, node_fqn)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn override_syntax() {
        assert_eq!(parse_override("a.b:=1.5"), Ok(("a.b".into(), "1.5".into())));
        assert_eq!(parse_override("x:="), Ok(("x".into(), String::new())));
        assert!(parse_override("a=1").unwrap_err().contains("NAME:=VALUE"));
        assert!(parse_override(":=1").is_err());
    }
}
