//! ROS 2 params-file (YAML) loading into typed, validated config structs.
//!
//! Every socialdrive node has a config struct (`Deserialize` with
//! `#[serde(default, deny_unknown_fields)]`, `Default`, [`Validate`]) loaded with [`load`] from
//! params files such as
//!
//! ```yaml
//! /**:
//!   ros__parameters:
//!     sim_rate_hz: 15.0
//!     idm:
//!       aggressive: { time_headway: 1.0 }
//! ```
//!
//! plus `-p key:=value` overrides. Errors ([`ParamsError`], batched in [`ParamsErrors`]) name the
//! source file and the full dotted key, e.g.
//! `config/sim.yaml: parameter `idm.aggressive.time_headway` = -1: must be > 0 [s]`.

#![warn(missing_docs)]

mod assignment;
mod describe;
mod error;
mod load;
mod validate;

pub use assignment::{AssignmentError, parse_assignment, split_assignment};
pub use describe::{Constraint, ParamValue, constraints, flatten, key_docs};
pub use error::{ParamsError, ParamsErrors};
pub use load::{
    DEFAULTS_SOURCE, NO_FILES, OVERRIDE_SOURCE, STRING_SOURCE, from_yaml_str, load, node_matches, to_params_yaml,
};
pub use validate::{Validate, Validator};
