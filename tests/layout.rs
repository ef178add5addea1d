//! The layout ARCHITECTURE.md promises: the pure libraries build without the DDS stack. Every
//! ROS 2 node adapter lives in `socialdrive_ros`, the only crate with ros2-client or RustDDS
//! in its normal dependency tree. The check reads `cargo metadata`'s resolved graph.

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::process::Command;

/// Crates that must not depend (normally, transitively) on the DDS stack. Names not in the
/// workspace are skipped (the trainer is still to come).
const PURE_CRATES: &[&str] = &[
    "socialdrive_msgs",
    "socialdrive_params",
    "socialdrive_sim",
    "socialdrive_planner",
    "socialdrive_dpl",
    "socialdrive_bags",
    "socialdrive_trainer",
];

/// The DDS stack.
const DDS_CRATES: &[&str] = &["ros2-client", "rustdds"];

/// The resolved dependency graph: package name by id, and each package's normal dependencies.
struct Graph {
    names: BTreeMap<String, String>,
    normal_deps: BTreeMap<String, Vec<String>>,
    workspace: BTreeMap<String, String>,
}

impl Graph {
    fn load() -> Self {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let out = Command::new(cargo)
            .args(["metadata", "--format-version", "1"])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .expect("running cargo metadata");
        assert!(out.status.success(), "cargo metadata failed: {}", String::from_utf8_lossy(&out.stderr));
        let meta: Value = serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON");
        let names = meta["packages"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p["id"].as_str().unwrap().to_owned(), p["name"].as_str().unwrap().to_owned()))
            .collect::<BTreeMap<_, _>>();
        let workspace = meta["workspace_members"]
            .as_array()
            .unwrap()
            .iter()
            .map(|id| {
                let id = id.as_str().unwrap().to_owned();
                (names[&id].clone(), id)
            })
            .collect();
        let normal_deps = meta["resolve"]["nodes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|node| {
                let deps = node["deps"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .filter(|d| d["dep_kinds"].as_array().unwrap().iter().any(|k| k["kind"].is_null()))
                    .map(|d| d["pkg"].as_str().unwrap().to_owned())
                    .collect();
                (node["id"].as_str().unwrap().to_owned(), deps)
            })
            .collect();
        Graph { names, normal_deps, workspace }
    }

    /// Every package in `crate_name`'s normal dependency tree, each with the chain of crates
    /// that leads to it from `crate_name`.
    fn normal_tree(&self, crate_name: &str) -> BTreeMap<String, Vec<String>> {
        let root = &self.workspace[crate_name];
        let mut paths: BTreeMap<String, Vec<String>> = BTreeMap::new();
        let mut seen = BTreeSet::from([root.clone()]);
        let mut queue = VecDeque::from([(root.clone(), vec![crate_name.to_owned()])]);
        while let Some((id, path)) = queue.pop_front() {
            for dep in self.normal_deps.get(&id).into_iter().flatten() {
                if seen.insert(dep.clone()) {
                    let mut p = path.clone();
                    p.push(self.names[dep].clone());
                    paths.entry(self.names[dep].clone()).or_insert_with(|| p.clone());
                    queue.push_back((dep.clone(), p));
                }
            }
        }
        paths
    }

    /// The DDS crates in `crate_name`'s normal tree, as "a → b → rustdds" chains.
    fn dds_chains(&self, crate_name: &str) -> Vec<String> {
        let tree = self.normal_tree(crate_name);
        DDS_CRATES.iter().filter_map(|d| tree.get(*d)).map(|p| p.join(" → ")).collect()
    }
}

#[test]
fn the_pure_crates_have_no_dds_in_their_normal_dependency_trees() {
    let graph = Graph::load();
    let present: Vec<&str> = PURE_CRATES.iter().copied().filter(|c| graph.workspace.contains_key(*c)).collect();
    for required in ["socialdrive_sim", "socialdrive_planner", "socialdrive_dpl", "socialdrive_bags"] {
        assert!(present.contains(&required), "{required} is not a workspace member: update PURE_CRATES");
    }
    let offenders: Vec<String> = present.iter().flat_map(|c| graph.dds_chains(c)).collect();
    assert!(offenders.is_empty(), "the DDS stack below a pure crate:\n  {}", offenders.join("\n  "));
}

#[test]
fn the_check_finds_the_dds_stack_where_it_is() {
    // The adapter crate and the CLI do depend on it: a check that saw nothing there would be
    // checking nothing.
    let graph = Graph::load();
    for adapter in ["socialdrive_ros", "socialdrive"] {
        let chains = graph.dds_chains(adapter);
        assert_eq!(chains.len(), DDS_CRATES.len(), "{adapter}: {chains:?}");
        assert!(chains.iter().any(|c| c.ends_with("ros2-client")), "{chains:?}");
    }
}
