//! The process's `tracing` set-up, with a log filter that can change while it runs: every
//! node's `log_level` parameter (see `param_services`).

use std::sync::{Mutex, OnceLock};

use tracing_subscriber::prelude::*;
use tracing_subscriber::{EnvFilter, Registry, reload};

/// The reload handle of the filter this module installed, and its directives.
static FILTER: OnceLock<(reload::Handle<EnvFilter, Registry>, Mutex<String>)> = OnceLock::new();

/// Why the filter cannot change when this module did not set up the process's logging.
pub const NOT_RELOADABLE: &str = "this process's logging was set up elsewhere, so its filter cannot change";

/// Sets up `tracing` to stderr with the filter `directives` (`RUST_LOG` syntax; invalid
/// directives are skipped), once per process: later calls, or a subscriber set up elsewhere
/// first, leave the existing one.
pub fn init(directives: &str) {
    let (layer, handle) = reload::Layer::new(EnvFilter::new(directives));
    let installed =
        tracing_subscriber::registry().with(layer).with(tracing_subscriber::fmt::layer().with_writer(std::io::stderr));
    if installed.try_init().is_ok() {
        let _ = FILTER.set((handle, Mutex::new(directives.to_owned())));
    }
}

/// The filter's directives, when this module set up the logging.
pub fn current() -> Option<String> {
    FILTER.get().map(|(_, d)| d.lock().unwrap_or_else(|e| e.into_inner()).clone())
}

/// The filter `directives` would make, or why it can't be used.
fn parse(directives: &str) -> Result<EnvFilter, String> {
    if FILTER.get().is_none() {
        return Err(NOT_RELOADABLE.to_owned());
    }
    EnvFilter::builder()
        .parse(directives)
        .map_err(|e| format!("`{directives}` is not a log filter ({e}); e.g. `debug` or `info,socialdrive_ros=debug`"))
}

/// Whether `directives` would be accepted by [`set`].
pub fn check(directives: &str) -> Result<(), String> {
    parse(directives).map(drop)
}

/// Replaces the filter with `directives`, at once for every thread.
pub fn set(directives: &str) -> Result<(), String> {
    let filter = parse(directives)?;
    let (handle, current) = FILTER.get().ok_or_else(|| NOT_RELOADABLE.to_owned())?;
    handle.reload(filter).map_err(|e| format!("changing the log filter: {e}"))?;
    *current.lock().unwrap_or_else(|e| e.into_inner()) = directives.to_owned();
    Ok(())
}
