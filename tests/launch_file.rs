//! The ROS 2 launch file (`config/launch/socialdrive.launch.xml`) names commands that exist,
//! with parameter files that load for the node each is given to.

use std::path::Path;
use std::process::Command;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn every_executable_of_the_launch_file_is_a_working_socialdrive_command() {
    let text = std::fs::read_to_string(repo().join("config/launch/socialdrive.launch.xml")).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("well-formed XML");
    assert_eq!(doc.root_element().tag_name().name(), "launch");
    let args: std::collections::HashMap<&str, &str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("arg"))
        .map(|n| (n.attribute("name").unwrap(), n.attribute("default").unwrap()))
        .collect();
    let mut seen = Vec::new();
    for exe in doc.descendants().filter(|n| n.has_tag_name("executable")) {
        let name = exe.attribute("name").unwrap();
        let mut cmd = exe.attribute("cmd").unwrap().to_string();
        for (k, v) in &args {
            cmd = cmd.replace(&format!("$(var {k})"), v);
        }
        assert!(!cmd.contains("$("), "{name}: unresolved substitution in `{cmd}`");
        let words: Vec<&str> = cmd.split_whitespace().collect();
        assert_eq!(words[0], "socialdrive", "{name}");
        // The subcommand exists.
        let help = Command::new(env!("CARGO_BIN_EXE_socialdrive")).args([words[1], "--help"]).output().unwrap();
        assert!(help.status.success(), "{name}: `socialdrive {} --help` failed", words[1]);
        // Its params files exist and load for the node it runs.
        let files: Vec<std::path::PathBuf> =
            words.windows(2).filter(|w| w[0] == "--params-file").map(|w| repo().join(w[1])).collect();
        let overrides: Vec<(String, String)> = words
            .windows(2)
            .filter(|w| w[0] == "-p")
            .map(|w| {
                let (k, v) = w[1].split_once(":=").unwrap();
                (k.to_string(), v.to_string())
            })
            .collect();
        match words[1] {
            "simulator" => {
                socialdrive_ros::params::load_node_params::<socialdrive_ros::SimNodeConfig>(
                    &files,
                    &overrides,
                    "/simulator",
                )
                .unwrap();
            }
            "planner" => {
                socialdrive_ros::params::load_node_params::<socialdrive_ros::PlannerNodeConfig>(
                    &files, &overrides, "/planner",
                )
                .unwrap();
            }
            "record" => {
                // Every topic `socialdrive launch` records with a learned policy, the DPL node
                // and the scene markers on.
                let launch = socialdrive::launch::RECORDED_TOPICS
                    .iter()
                    .chain(socialdrive::launch::SCENE_TOPICS)
                    .chain(&["/dpl/latents", "/planner/attention_markers"]);
                for t in launch {
                    assert!(words.contains(t), "{name}: the recorder leaves out {t}");
                }
            }
            "dpl" => {
                assert_eq!(words[2], "node", "{name}");
                let params: socialdrive_ros::params::NodeParams<socialdrive_ros::DplNodeConfig> =
                    socialdrive_params::load(&files, &overrides, "/dpl").unwrap();
                assert!(repo().join(&params.node.weights).is_file(), "{name}: {}", params.node.weights.display());
            }
            other => panic!("{name}: unexpected subcommand {other}"),
        }
        seen.push(words[1].to_string());
    }
    seen.sort();
    assert_eq!(seen, ["dpl", "planner", "record", "simulator"]);
    // The example in the file's comment names weights that exist.
    let example = text.split_whitespace().find_map(|w| w.strip_prefix("policy:=")).expect("an example policy:=");
    assert!(repo().join(example).is_file(), "the comment's policy:={example} does not exist");
}
