//! Generates the Rust message types from the `.msg` files, the single source of truth:
//! `msg/*.msg` (package `socialdrive_msgs`) and `std_interfaces/<pkg>/msg/*.msg` (verbatim
//! upstream Jazzy copies of the standard types it needs). Output: one file per ROS package in
//! `OUT_DIR`, `include!`d by `src/lib.rs`, plus `registry.rs`
//! and `idl.rs` (the OMG IDL of every type, for the C and C++ DDS peers of the interop tests;
//! it also covers `rcl_interfaces`' parameter messages and services, IDL only).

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

use packages::{IDL_ONLY_PACKAGES, PACKAGES, SERVICE_PACKAGES};
use std::path::{Path, PathBuf};

fn interface_files(dir: &Path, extension: &str) -> Result<Vec<PathBuf>, String> {
    let entries = std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut files = Vec::new();
    for entry in entries {
        let path = entry.map_err(|e| e.to_string())?.path();
        if path.extension().is_some_and(|e| e == extension) {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

/// A file's stem and text.
fn read(path: &Path) -> Result<(String, String), String> {
    let name = path.file_stem().and_then(|s| s.to_str()).ok_or_else(|| format!("bad file name {}", path.display()))?;
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok((name.to_owned(), text))
}

/// Every `.msg` file of `packages`, parsed, keyed by `pkg/Type`.
fn read_msgs(root: &Path, packages: &[(&str, &str)]) -> Result<emit::Specs, String> {
    let mut specs = emit::Specs::new();
    for (package, dir) in packages {
        let dir = root.join(dir);
        println!("cargo:rerun-if-changed={}", dir.display());
        for path in interface_files(&dir, "msg")? {
            println!("cargo:rerun-if-changed={}", path.display());
            let (name, text) = read(&path)?;
            let spec =
                parse::parse_msg(package, &name, &text, &path.display().to_string()).map_err(|e| e.to_string())?;
            specs.insert(format!("{package}/{name}"), spec);
        }
    }
    Ok(specs)
}

fn run() -> Result<(), String> {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").map_err(|e| e.to_string())?);
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").map_err(|e| e.to_string())?);
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=codegen");

    let specs = read_msgs(&root, PACKAGES)?;
    // The IDL also covers the IDL-only packages and the services.
    let mut idl_specs = specs.clone();
    idl_specs.extend(read_msgs(&root, IDL_ONLY_PACKAGES)?);
    let mut services = Vec::new();
    for (package, dir) in SERVICE_PACKAGES {
        let dir = root.join(dir);
        println!("cargo:rerun-if-changed={}", dir.display());
        for path in interface_files(&dir, "srv")? {
            println!("cargo:rerun-if-changed={}", path.display());
            let (name, text) = read(&path)?;
            let (request, response) =
                parse::parse_srv(package, &name, &text, &path.display().to_string()).map_err(|e| e.to_string())?;
            services.push((package.to_string(), name, request, response));
        }
    }

    for (package, _) in PACKAGES {
        let code = emit::emit_package(package, &specs)?;
        std::fs::write(out_dir.join(format!("{package}.rs")), code).map_err(|e| e.to_string())?;
    }
    let registry = emit::emit_registry(&specs)?;
    std::fs::write(out_dir.join("registry.rs"), registry).map_err(|e| e.to_string())?;
    let idl = idl::emit_idl_table(&idl_specs, &services)?;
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
