//! The `socialdrive` command line: one binary with a subcommand per job.
pub mod animate;
pub mod bench;
pub mod bench_planner;
pub mod eval;
pub mod experiment;
pub mod launch;
pub mod params_args;
pub mod policy_spec;
pub mod render;
pub mod report;
pub mod report_plot;
pub mod rollout;
pub mod run;
pub mod train;
pub mod train_plot;
