//! The C and C++ DDS peers of the interop tests, built on first use from the sources beside
//! this file and from the OMG IDL that our code generator emits from the `.msg` files
//! (`socialdrive_msgs::idl`, `msgs/codegen/idl.rs`): no type is written by hand.
//!
//! - Fast DDS 2.9 C++ (`fastdds/peer.cpp`): Debian's `libfastrtps-dev`, types by `fastddsgen`
//!   2.3 — the family of ROS 2 Jazzy's default RMW (rmw_fastrtps).
//! - Cyclone DDS 0.10 C (`cyclone/peer.c`): Debian's `cyclonedds-dev`, types by its `idlc` —
//!   the family of rmw_cyclonedds.
//!
//! Each is built once into `target/tmp/peers/<kind>-<hash of sources and IDL>/` (a file lock
//! keeps parallel tests from building it twice). Call the builder *before*
//! `in_loopback_netns`, so that the build does not count against the namespaced test's time
//! limit; the namespaced re-run then finds it built. Both peers take the same modes (see the
//! sources) and print one JSON line.

#![allow(dead_code)]

use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A built peer program.
#[derive(Debug, Clone)]
pub struct Peer {
    pub exe: PathBuf,
    /// What it is, for messages: "Fast DDS 2.9 C++", "Cyclone DDS 0.10 C".
    pub name: &'static str,
}

/// The message types the Cyclone peer uses (their IDL closure is compiled).
const CYCLONE_TYPES: &[&str] = &["socialdrive_msgs/msg/VehicleStateArray", "socialdrive_msgs/msg/ControlCommand"];
/// The Fast DDS peer's: also every topic the simulator waits for with `node.min_subscribers`.
const FASTDDS_TYPES: &[&str] = &[
    "socialdrive_msgs/msg/VehicleStateArray",
    "socialdrive_msgs/msg/ControlCommand",
    "rosgraph_msgs/msg/Clock",
    "socialdrive_msgs/msg/StepOutcome",
    "socialdrive_msgs/msg/HvTrajectoryArray",
    "socialdrive_msgs/msg/GroundTruthArray",
];

fn here() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/peers")
}

fn have(program: &str) -> bool {
    Command::new("sh").args(["-c", &format!("command -v {program}")]).output().is_ok_and(|o| o.status.success())
}

fn run(cmd: &mut Command, what: &str) {
    let out = cmd.output().unwrap_or_else(|e| panic!("{what}: cannot run {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{what} failed ({}): {cmd:?}\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// An exclusive lock on `path` for this process, released when the returned file closes.
fn lock(path: &Path) -> std::fs::File {
    let f = std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(path).unwrap();
    f.lock().unwrap();
    f
}

/// Builds (once) into `target/tmp/peers/<kind>-<hash>/peer` with `build(dir, idl_root)`.
fn cached(kind: &str, types: &[&str], source: &str, build: impl FnOnce(&Path, &Path)) -> PathBuf {
    let idl = socialdrive_msgs::idl::closure(types);
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (kind, source, &idl).hash(&mut h);
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("peers");
    std::fs::create_dir_all(&root).unwrap();
    let dir = root.join(format!("{kind}-{:016x}", h.finish()));
    let exe = dir.join("peer");
    let _guard = lock(&root.join(format!("{kind}.lock")));
    if exe.exists() {
        return exe;
    }
    let _ = std::fs::remove_dir_all(&dir);
    let idl_root = dir.join("idl");
    for (path, text) in &idl {
        let p = idl_root.join(path);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    let started = std::time::Instant::now();
    build(&dir, &idl_root);
    assert!(exe.exists(), "the {kind} peer build made no {}", exe.display());
    eprintln!("built the {kind} DDS peer in {:.1} s: {}", started.elapsed().as_secs_f64(), exe.display());
    exe
}

/// The Cyclone DDS 0.10 C peer (`cyclone/peer.c`).
pub fn cyclone() -> Peer {
    let have_headers = Path::new("/usr/include/dds/dds.h").exists();
    assert!(
        have("idlc") && have("cc") && have_headers,
        "the Cyclone DDS C peer needs Debian's Cyclone DDS 0.10 and a C compiler: \
         apt-get install -y cyclonedds-dev cyclonedds-tools gcc (`.ci/run` installs them in CI)"
    );
    let source = here().join("cyclone/peer.c");
    let text = std::fs::read_to_string(&source).unwrap();
    let exe = cached("cyclone", CYCLONE_TYPES, &text, |dir, idl_root| {
        let gen_root = dir.join("gen");
        let mut sources = vec![source.clone()];
        for (path, _) in socialdrive_msgs::idl::closure(CYCLONE_TYPES) {
            let rel = Path::new(path);
            let out = gen_root.join(rel.parent().unwrap());
            std::fs::create_dir_all(&out).unwrap();
            run(
                Command::new("idlc")
                    .args(["-x", "final", "-I"])
                    .arg(idl_root)
                    .arg("-o")
                    .arg(&out)
                    .arg(idl_root.join(rel)),
                "idlc",
            );
            sources.push(out.join(rel.with_extension("c").file_name().unwrap()));
        }
        run(
            Command::new("cc")
                .args(["-O1", "-std=gnu11", "-o"])
                .arg(dir.join("peer.tmp"))
                .arg("-I")
                .arg(&gen_root)
                .args(&sources)
                .arg("-lddsc"),
            "compiling the Cyclone DDS C peer",
        );
        std::fs::rename(dir.join("peer.tmp"), dir.join("peer")).unwrap();
    });
    Peer { exe, name: "Cyclone DDS 0.10 C" }
}

/// The Fast DDS 2.9 C++ peer (`fastdds/peer.cpp`).
pub fn fastdds() -> Peer {
    Peer { exe: fastdds_program("fastdds", "peer.cpp", FASTDDS_TYPES), name: "Fast DDS 2.9 C++" }
}

/// The Fast DDS 2.9 C++ parameter client (`fastdds/param_client.cpp`), a `ros2 param` of its
/// own: `param_client NODE TIMEOUT_S`.
pub fn fastdds_param_client() -> Peer {
    Peer { exe: fastdds_program("fastdds-params", "param_client.cpp", PARAM_CLIENT_TYPES), name: "Fast DDS 2.9 C++" }
}

/// The parameter client's types: rcl_interfaces' six parameter services and its events.
const PARAM_CLIENT_TYPES: &[&str] = &[
    "rcl_interfaces/srv/ListParameters",
    "rcl_interfaces/srv/GetParameters",
    "rcl_interfaces/srv/GetParameterTypes",
    "rcl_interfaces/srv/DescribeParameters",
    "rcl_interfaces/srv/SetParameters",
    "rcl_interfaces/srv/SetParametersAtomically",
    "rcl_interfaces/msg/ParameterEvent",
];

/// Builds (once) `fastdds/<source>` against the Fast DDS types of `types`' IDL closure.
fn fastdds_program(kind: &str, source: &str, types: &[&str]) -> PathBuf {
    let have_headers = Path::new("/usr/include/fastdds/dds/domain/DomainParticipant.hpp").exists();
    assert!(
        have("fastddsgen") && have("java") && have("g++") && have_headers,
        "the Fast DDS C++ peers need Debian's Fast DDS 2.9, Fast DDS-Gen 2.3 (Java) and a C++ compiler: \
         apt-get install -y libfastrtps-dev fastddsgen g++ (`.ci/run` installs them in CI)"
    );
    let source = here().join("fastdds").join(source);
    let text = std::fs::read_to_string(&source).unwrap();
    cached(kind, types, &text, |dir, idl_root| {
        let gen_root = dir.join("gen");
        let idl = socialdrive_msgs::idl::closure(types);
        // One fastddsgen (one JVM) per IDL directory (`pkg/msg`, `pkg/srv`), into the same
        // directory under gen/, where the generated includes look for each other.
        let mut dirs: Vec<&str> = idl.iter().map(|(p, _)| p.rsplit_once('/').unwrap().0).collect();
        dirs.sort();
        dirs.dedup();
        let mut units: Vec<PathBuf> = vec![source.clone()];
        for idl_dir in dirs {
            let out = gen_root.join(idl_dir);
            std::fs::create_dir_all(&out).unwrap();
            let files: Vec<&str> =
                idl.iter().map(|(p, _)| *p).filter(|p| p.rsplit_once('/').unwrap().0 == idl_dir).collect();
            let mut cmd = Command::new("fastddsgen");
            cmd.args(["-replace", "-I"]).arg(idl_root).arg("-d").arg(&out);
            for f in &files {
                cmd.arg(idl_root.join(f));
                let stem = Path::new(f).file_stem().unwrap().to_str().unwrap();
                units.push(out.join(format!("{stem}.cxx")));
                units.push(out.join(format!("{stem}PubSubTypes.cxx")));
            }
            run(&mut cmd, "fastddsgen");
        }
        // Each unit on its own, two at a time, then one link.
        let objects: Vec<PathBuf> = units.iter().enumerate().map(|(i, _)| dir.join(format!("u{i}.o"))).collect();
        let jobs = std::thread::available_parallelism().map_or(2, |n| n.get()).min(4);
        for chunk in units.iter().zip(&objects).collect::<Vec<_>>().chunks(jobs) {
            std::thread::scope(|s| {
                for (unit, object) in chunk {
                    let gen_root = &gen_root;
                    s.spawn(move || {
                        run(
                            Command::new("g++")
                                .args(["-O1", "-std=c++17", "-w", "-c", "-o"])
                                .arg(object)
                                .arg("-I")
                                .arg(gen_root)
                                .arg(unit),
                            "compiling a Fast DDS C++ peer",
                        )
                    });
                }
            });
        }
        run(
            Command::new("g++").arg("-o").arg(dir.join("peer.tmp")).args(&objects).args(["-lfastrtps", "-lfastcdr"]),
            "linking a Fast DDS C++ peer",
        );
        std::fs::rename(dir.join("peer.tmp"), dir.join("peer")).unwrap();
    })
}

/// Both peers, the Fast DDS one first.
pub fn all() -> Vec<Peer> {
    vec![fastdds(), cyclone()]
}

impl Peer {
    /// Starts the peer with `args`, its stdout piped (one JSON line at the end).
    pub fn spawn(&self, args: &[&str]) -> std::process::Child {
        Command::new(&self.exe)
            .args(args)
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("{}: cannot start {}: {e}", self.name, self.exe.display()))
    }

    /// Waits for `child` and parses its JSON line; panics with the output otherwise.
    pub fn result(&self, child: std::process::Child) -> serde_json::Value {
        let out = child.wait_with_output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "the {} peer failed ({}): {text}", self.name, out.status);
        let line = text.lines().last().unwrap_or_else(|| panic!("the {} peer printed nothing", self.name));
        serde_json::from_str(line).unwrap_or_else(|e| panic!("the {} peer's line {line:?}: {e}", self.name))
    }
}
