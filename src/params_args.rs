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
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE", value_parser = socialdrive_params::parse_assignment)]
    pub overrides: Vec<(String, String)>,
}

impl ParamsArgs {
    /// Loads the config of node `node_fqn` (e.g. `/simulator`).
    pub fn load<T: DeserializeOwned + Default + Validate>(&self, node_fqn: &str) -> Result<T, ParamsErrors> {
        socialdrive_params::load(&self.params_files, &self.overrides, node_fqn)
    }
}
