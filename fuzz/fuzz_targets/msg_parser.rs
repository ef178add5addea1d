//! The `.msg` code generator (`msgs/build.rs`) on an arbitrary `.msg` text, as a new type
//! `socialdrive_msgs/Fuzzed` beside the shipped ones: parse, then emit the package and the
//! registry, the rosbag2 schema and the RIHS01 hash. A bad file is an error, never a panic.
#![no_main]

// The generator is a build script, not a library: its modules are compiled in by path.
#[allow(dead_code)]
#[path = "../../msgs/codegen/emit.rs"]
mod emit;
#[path = "../../msgs/codegen/packages.rs"]
mod packages;
#[allow(dead_code)]
#[path = "../../msgs/codegen/parse.rs"]
mod parse;
#[allow(dead_code)]
#[path = "../../msgs/codegen/type_hash.rs"]
mod type_hash;

use libfuzzer_sys::fuzz_target;
use std::path::Path;
use std::sync::OnceLock;

/// Every shipped `.msg` file, parsed as `build.rs` parses them.
fn shipped() -> &'static emit::Specs {
    static SPECS: OnceLock<emit::Specs> = OnceLock::new();
    SPECS.get_or_init(|| {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../msgs");
        let mut specs = emit::Specs::new();
        for &(package, dir) in packages::PACKAGES {
            for entry in std::fs::read_dir(root.join(dir)).expect("msgs/ is readable") {
                let path = entry.expect("msgs/ is readable").path();
                let name = path.file_stem().and_then(|s| s.to_str()).expect("file name").to_owned();
                let text = std::fs::read_to_string(&path).expect(".msg is readable");
                let spec = parse::parse_msg(package, &name, &text, "shipped").expect("shipped .msg parses");
                specs.insert(format!("{package}/{name}"), spec);
            }
        }
        specs
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(spec) = parse::parse_msg("socialdrive_msgs", "Fuzzed", text, "Fuzzed.msg") else { return };
    let mut specs = shipped().clone();
    specs.insert("socialdrive_msgs/Fuzzed".into(), spec.clone());
    let _ = emit::emit_package("socialdrive_msgs", &specs);
    let _ = emit::emit_registry(&specs);
    let _ = emit::schema_text(&spec, &specs);
    let _ = type_hash::type_hash(&spec, &specs);
});
