//! Loading DPL weights with their sidecar (`DplEncoder::from_checkpoint`, the DPL node's
//! door): the input is the sidecar JSON, a `\0`, then the safetensors bytes, written as
//! `w.safetensors.json` and `w.safetensors`. A bad sidecar (unparsable, a config out of range)
//! or bad weights (a tensor missing, extra, of another shape, non-finite) is an error, never a
//! panic; weights that load must encode a message.
#![no_main]

use libfuzzer_sys::fuzz_target;
use socialdrive_dpl::DplEncoder;
use socialdrive_fuzz::scratch;
use socialdrive_msgs::msg::{HvTrajectory, HvTrajectoryArray, Position2D};

/// Three HVs: a full window, a short one and an empty one.
fn message() -> HvTrajectoryArray {
    let mut msg = HvTrajectoryArray { sample_period: 0.2, ..Default::default() };
    for (id, valid) in [(1u32, 20u8), (2, 3), (3, 0)] {
        let mut t = HvTrajectory { id, valid, ..Default::default() };
        for (i, p) in t.positions.iter_mut().take(valid.into()).enumerate() {
            *p = Position2D { x: -40.0 + 1.5 * i as f64, y: -2.0 };
        }
        msg.trajectories.push(t);
    }
    msg
}

fuzz_target!(|data: &[u8]| {
    let (sidecar, weights) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[][..]),
    };
    let path = scratch::write(Some("dpl"), "w.safetensors", weights);
    std::fs::write(path.with_extension("safetensors.json"), sidecar).expect("scratch write");
    let Ok(encoder) = DplEncoder::from_checkpoint(&path) else { return };
    let msg = message();
    let priors = encoder.latents(&msg).expect("loaded weights encode a message");
    assert_eq!(priors.priors.len(), msg.trajectories.len());
});
