//! Loading learned-policy weights (`--policy WEIGHTS`, the planner node's `node.policy`): an
//! arbitrary safetensors file is checked (metadata, config, every tensor's name, shape and
//! finiteness) and refused with an error, never a panic. The header sorting the writer applies
//! keeps the length and does not change whether a file loads.
#![no_main]

use candle_core::Device;
use libfuzzer_sys::fuzz_target;
use socialdrive_planner::policy::PolicyFile;
use socialdrive_planner::policy::file::with_sorted_header;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.safetensors");
    let loaded = PolicyFile::from_bytes(path, data, &Device::Cpu);
    let sorted = with_sorted_header(data.to_vec());
    assert_eq!(sorted.len(), data.len(), "sorting the header changed the file's length");
    let sorted_loads = PolicyFile::from_bytes(path, &sorted, &Device::Cpu).is_ok();
    assert_eq!(loaded.is_ok(), sorted_loads, "sorting the header changed whether the file loads");
    if let Ok(policy) = loaded {
        let c = &policy.net.config;
        let _ = policy.check_inputs(path, c.rows, Some(c.latent_size));
        let _ = policy.check_inputs(path, c.rows + 1, Some(c.latent_size + 1));
    }
});
