//! The `socialdrive` command line: one binary with a subcommand per job.
pub mod bench;
pub mod bench_planner;
pub mod eval;
pub mod launch;
pub mod params_args;
pub mod policy_spec;
pub mod provenance;
pub mod regress;
pub mod render;
pub mod replay;
pub mod rollout;
pub mod run;
pub mod train;
pub mod train_plot;
