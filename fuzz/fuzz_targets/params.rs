//! The params-file loader and the `-p` override parser on the real config types. The input is
//! a params file, then `\0`-separated `-p` arguments (`NAME:=VALUE`). Loading may fail with
//! errors naming file and key, never panic; a loaded config printed as a params file
//! (`--print-params`) must load back to the same config.
#![no_main]

use libfuzzer_sys::fuzz_target;
use serde::Serialize;
use serde::de::DeserializeOwned;
use socialdrive_fuzz::{scratch, split};
use socialdrive_params::{STRING_SOURCE, Validate, from_yaml_str, load, parse_assignment, to_params_yaml};

/// Loads `T` from the file and overrides; a loaded config must print and load back the same.
fn check<T: DeserializeOwned + Serialize + Default + Validate>(
    file: &std::path::Path,
    overrides: &[(String, String)],
    fqn: &str,
) {
    let Ok(config) = load::<T>(&[file], overrides, fqn) else { return };
    let printed = to_params_yaml(&config).expect("a loaded config prints");
    let again: T = from_yaml_str(&printed, STRING_SOURCE, fqn)
        .unwrap_or_else(|e| panic!("a printed config does not load back: {e}\n{printed}"));
    assert_eq!(to_params_yaml(&again).expect("prints"), printed, "print → load → print changed the config");
}

fuzz_target!(|data: &[u8]| {
    let mut parts = split(data, 0);
    let file = scratch::write(None, "params.yaml", parts.next().unwrap_or_default());
    let mut overrides = Vec::new();
    for arg in parts {
        let Ok(arg) = std::str::from_utf8(arg) else { return };
        match parse_assignment(arg) {
            Ok(kv) => overrides.push(kv),
            Err(_) => return,
        }
    }
    check::<socialdrive_sim::config::SimConfig>(&file, &overrides, "/simulator");
    check::<socialdrive_dpl::DplConfig>(&file, &overrides, "/dpl");
    check::<socialdrive_trainer::config::TrainerConfig>(&file, &overrides, socialdrive_trainer::config::NODE_NAME);
    check::<socialdrive_planner::LearnedConfig>(&file, &overrides, "/planner");
});
