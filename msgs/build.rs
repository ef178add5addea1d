//! Generates the Rust message types from the `.msg` files, the single source of truth:
//! `msg/*.msg` (package `socialdrive_msgs`) and `std_interfaces/<pkg>/msg/*.msg` (verbatim
//! upstream Jazzy copies of the standard types it needs). Output: one file per ROS package in
//! `OUT_DIR`, `include!`d by `src/lib.rs`, plus `registry.rs`
//! and `idl.rs` (the OMG IDL of every type, for the C and C++ DDS peers of the interop tests).

#[path = "codegen/emit.rs"]
mod emit;
#[path = "codegen/idl.rs"]
mod idl;
#[path = "codegen/packages.rs"]
mod packages;
#[path = "codegen/parse.rs"]
mod parse;
#[path = "codegen/type_hash.rs"]
mod type_hash;

use packages::PACKAGES;
use std::path::{Path, PathBuf};

fn msg_files(dir: &Path) -> Result<Vec<PathBuf>, String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut files = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| e.to_string())?.path();
        if path.extension().is_some_and(|e| e == "msg") {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

fn run() -> Result<(), String> {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").map_err(|e| e.to_string())?);
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").map_err(|e| e.to_string())?);
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=codegen");

    let mut specs = emit::Specs::new();
    for (package, dir) in PACKAGES {
        let dir = root.join(dir);
        println!("cargo:rerun-if-changed={}", dir.display());
        for path in msg_files(&dir)? {
            println!("cargo:rerun-if-changed={}", path.display());
            let name =
                path.file_stem().and_then(|s| s.to_str()).ok_or_else(|| format!("bad file name {}", path.display()))?;
            let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let spec =
                parse::parse_msg(package, name, &text, &path.display().to_string()).map_err(|e| e.to_string())?;
            specs.insert(format!("{package}/{name}"), spec);
        }
    }

    for (package, _) in PACKAGES {
        let code = emit::emit_package(package, &specs)?;
        std::fs::write(out_dir.join(format!("{package}.rs")), code).map_err(|e| e.to_string())?;
    }
    let registry = emit::emit_registry(&specs)?;
    std::fs::write(out_dir.join("registry.rs"), registry).map_err(|e| e.to_string())?;
    let idl = idl::emit_idl_table(&specs)?;
    std::fs::write(out_dir.join("idl.rs"), idl).map_err(|e| e.to_string())?;
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        // A build script reports failure by exiting non-zero; the message shows in cargo's output.
        eprintln!("socialdrive_msgs code generation failed: {e}");
        std::process::exit(1);
    }
}
