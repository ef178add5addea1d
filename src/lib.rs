//! The `socialdrive` command line: one binary with a subcommand per job.
pub mod bench;
pub mod launch;
pub mod params_args;
pub mod render;
pub mod rollout;
pub mod run;
