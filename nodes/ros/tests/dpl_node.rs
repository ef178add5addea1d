//! The DPL node over DDS: latents for every HV of a trajectories message, equal to the
//! encoder's in-process output, stamped with the message's stamp; and a clear error for bad
//! weights. DDS tests run in their own loopback-only network namespaces.

use socialdrive_dpl::encoder::DplEncoder;
use socialdrive_msgs::msg::{DrivingPriorArray, HvTrajectoryArray};
use socialdrive_ros::dpl_node::{DplNode, NODE_NAME};
use socialdrive_ros::testing::in_loopback_netns;
use socialdrive_ros::{ContextConfig, RosArgs, RosNode, Shutdown};
use socialdrive_sim::{NoAv, SimConfig, Simulator};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn weights() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/dpl/dpl.safetensors")
}

fn args_with_weights(path: &Path) -> RosArgs {
    let mut args = RosArgs::default();
    args.param_overrides.push(("node.weights".into(), path.display().to_string()));
    args
}

/// Trajectories of a real episode after a few seconds of traffic.
fn trajectories() -> HvTrajectoryArray {
    let mut config = SimConfig { seed: 5, ..Default::default() };
    config.av.enabled = false;
    let mut sim = Simulator::new(config).unwrap();
    for _ in 0..6 {
        sim.step(&mut NoAv);
    }
    socialdrive_sim::convert::hv_trajectories(&sim, socialdrive_sim::convert::time_from_secs(6.0))
}

#[test]
fn the_dpl_node_publishes_the_encoders_latents_for_every_hv() {
    if in_loopback_netns("the_dpl_node_publishes_the_encoders_latents_for_every_hv") {
        return;
    }
    let msg = trajectories();
    assert!(msg.trajectories.len() >= 3, "a few HVs to encode");
    let want = DplEncoder::from_checkpoint(&weights()).unwrap().latents(&msg).unwrap();

    let shutdown = Shutdown::new();
    let node_thread = {
        let stop = shutdown.clone();
        std::thread::spawn(move || {
            let context = ContextConfig::from_env().unwrap().create().unwrap();
            let node = RosNode::new(&context, NODE_NAME, &args_with_weights(&weights())).unwrap();
            DplNode::new(node).unwrap().run(&stop).unwrap()
        })
    };
    let context = ContextConfig::from_env().unwrap().create().unwrap();
    let mut peer = RosNode::new(&context, "dpl_test", &RosArgs::default()).unwrap();
    let publisher =
        peer.publisher::<HvTrajectoryArray>("/simulator/hv_trajectories", &socialdrive_ros::qos::state()).unwrap();
    let latents = peer.subscription::<DrivingPriorArray>("/dpl/latents", &socialdrive_ros::qos::state()).unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let got = loop {
        assert!(Instant::now() < deadline, "no latents from the DPL node");
        if peer.subscription_count(&publisher) > 0 {
            publisher.publish(msg.clone()).unwrap();
        }
        if let Some(m) = latents.recv_timeout(Duration::from_millis(200)) {
            break m;
        }
    };
    shutdown.request();
    let report = node_thread.join().unwrap();
    assert!(report.messages >= 1 && report.failures == 0, "{report:?}");
    assert_eq!(got.header.stamp, msg.header.stamp);
    assert_eq!(got.priors.len(), msg.trajectories.len());
    assert_eq!(got, want);
    assert!(got.priors.iter().all(|p| p.mu.len() == 16 && p.sigma.iter().all(|s| *s > 0.0)));
}

#[test]
fn the_dpl_node_refuses_missing_or_mismatched_weights() {
    if in_loopback_netns("the_dpl_node_refuses_missing_or_mismatched_weights") {
        return;
    }
    let context = ContextConfig::from_env().unwrap().create().unwrap();
    let missing = Path::new("/nonexistent/dpl.safetensors");
    let node = RosNode::new(&context, NODE_NAME, &args_with_weights(missing)).unwrap();
    let err = format!("{:#}", DplNode::new(node).err().expect("missing weights are refused"));
    assert!(err.contains("/nonexistent/dpl.safetensors"), "{err}");
    // The shipped weights with a sidecar that describes another model.
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("dpl.safetensors");
    std::fs::copy(weights(), &copy).unwrap();
    let sidecar = std::fs::read_to_string(weights().with_extension("safetensors.json")).unwrap();
    let mut json: serde_json::Value = serde_json::from_str(&sidecar).unwrap();
    json["model"]["hidden_size"] = serde_json::json!(32);
    std::fs::write(copy.with_extension("safetensors.json"), json.to_string()).unwrap();
    let node = RosNode::new(&context, "dpl2", &args_with_weights(&copy)).unwrap();
    let err = format!("{:#}", DplNode::new(node).err().expect("mismatched weights are refused"));
    assert!(err.contains("shape") && err.contains("[32"), "{err}");
}
