//! Test support: every DDS test runs in a network namespace of its own with only `lo` (up,
//! multicast on, a route for 224.0.0.0/4), so tests never touch a real network and cannot
//! discover each other.
//!
//! ```ignore
//! #[test]
//! fn my_dds_test() {
//!     if socialdrive_ros::testing::in_loopback_netns("my_dds_test") {
//!         return; // the parent: the test ran (and passed) in its namespace
//!     }
//!     // ... the body, inside the namespace ...
//! }
//! ```

use std::io::Read;
use std::process::Stdio;
use std::time::{Duration, Instant};

pub use crate::netns::NETNS_ENV;
/// Default limit for one test in its namespace.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(120);

/// Whether this process already runs inside a loopback-only namespace.
pub fn inside_netns() -> bool {
    crate::netns::inside()
}

/// [`in_loopback_netns_with_timeout`] with [`DEFAULT_TIMEOUT`].
pub fn in_loopback_netns(test_name: &str) -> bool {
    in_loopback_netns_with_timeout(test_name, DEFAULT_TIMEOUT)
}

/// Outside a namespace: re-runs this test executable with `--exact test_name` under
/// `unshare --net`, forwards its output, panics unless it passed within `timeout` (killing it
/// on expiry), and returns `true`. Inside: returns `false`, and the caller runs the body.
/// `test_name` is the test's path as the harness lists it (`module::name` in unit tests).
pub fn in_loopback_netns_with_timeout(test_name: &str, timeout: Duration) -> bool {
    if inside_netns() {
        return false;
    }
    let exe = std::env::current_exe().expect("cannot locate the test executable");
    let mut child = match crate::netns::command(&exe)
        .args(["--exact", test_name, "--include-ignored", "--nocapture", "--test-threads", "1"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
    {
        Ok(c) => c,
        Err(e) => panic!(
            "cannot run `unshare` (util-linux) for a loopback-only network namespace: {e}; \
             DDS tests need `unshare` and `ip` (iproute2) and the right to create network namespaces (root or CAP_SYS_ADMIN)"
        ),
    };
    let mut out = child.stdout.take().expect("piped stdout");
    let mut err = child.stderr.take().expect("piped stderr");
    let out_reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let err_reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) if start.elapsed() > timeout => {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(e) => panic!("waiting for the namespaced test `{test_name}`: {e}"),
        }
    };
    let stdout = out_reader.join().unwrap_or_default();
    let stderr = err_reader.join().unwrap_or_default();
    print!("{stdout}");
    eprint!("{stderr}");
    match status {
        None => panic!("test `{test_name}` in its network namespace did not finish within {timeout:?}: killed"),
        Some(s) if !s.success() => {
            let hint = if stderr.contains("unshare failed") || stderr.contains("Operation not permitted") {
                " (creating the network namespace was refused: run as root or with CAP_SYS_ADMIN)"
            } else {
                ""
            };
            panic!("test `{test_name}` failed in its network namespace ({s}){hint}")
        }
        Some(_) if !stdout.contains("1 passed") => {
            panic!("test `{test_name}` did not run in its network namespace: is the name exact? (output above)")
        }
        Some(_) => true,
    }
}

/// Logs of a test: info and up, DDS libraries' errors only, through the test harness's
/// capture (a second call keeps the first subscriber).
pub fn init_test_logs() {
    let _ =
        tracing_subscriber::fmt().with_env_filter("info,rustdds=error,ros2_client=error").with_test_writer().try_init();
}

/// `--ros-args` with only these `-p NAME:=VALUE` overrides.
pub fn ros_args_with(overrides: &[(&str, &str)]) -> crate::RosArgs {
    crate::RosArgs {
        param_overrides: overrides.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect(),
        ..Default::default()
    }
}
