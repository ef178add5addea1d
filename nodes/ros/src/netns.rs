//! Loopback-only network namespaces: DDS discovers by multicast on every multicast-capable
//! interface, so on a machine with an outward interface every DDS process runs inside a
//! namespace whose only interface is `lo` (up, multicast on, a route for 224.0.0.0/4).

use std::process::{Command, ExitStatus};

/// Set in every process started inside such a namespace by this module.
pub const NETNS_ENV: &str = "SOCIALDRIVE_IN_NETNS";

/// The shell line that prepares the namespace and then runs `"$0" "$@"`.
pub const SETUP: &str =
    "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$0\" \"$@\"";

/// Whether this process already runs inside a loopback-only namespace made here.
pub fn inside() -> bool {
    std::env::var_os(NETNS_ENV).is_some()
}

/// A command that runs `program` in a new loopback-only namespace (add its arguments).
pub fn command(program: impl AsRef<std::ffi::OsStr>) -> Command {
    let mut c = Command::new("unshare");
    c.args(["--net", "sh", "-c", SETUP]).arg(program).env(NETNS_ENV, "1");
    c
}

/// Runs this executable again, with the same arguments, inside a new loopback-only namespace,
/// and waits for it. Signals from the terminal reach the child too (same process group).
pub fn rerun_self() -> anyhow::Result<ExitStatus> {
    let exe = std::env::current_exe()?;
    let status = command(&exe).args(std::env::args_os().skip(1)).status().map_err(|e| {
        anyhow::anyhow!(
            "cannot start `unshare` for a loopback-only network namespace ({e}); it needs util-linux, \
             iproute2 and root (or CAP_SYS_ADMIN). Run inside a namespace of your own and pass --no-netns"
        )
    })?;
    Ok(status)
}
