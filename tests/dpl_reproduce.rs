//! A DPL sidecar's `command` makes its weights again, bit for bit: a small run and its command
//! give byte-identical weights, and the shipped model's command reproduces the first epoch of
//! the shipped history.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn sidecar(weights: &Path) -> serde_json::Value {
    let path = PathBuf::from(format!("{}.json", weights.display()));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

/// Runs a sidecar's command with the output folder `out` and `-p` values replaced by
/// `overrides` (`key:=value`), on the thread count the command names.
fn run_command(command: &str, out: &Path, overrides: &[(&str, String)]) {
    let mut words = shlex::split(command).expect("the command is valid shell words");
    let mut env = Vec::new();
    while words[0].contains('=') {
        let (k, v) = words.remove(0).split_once('=').map(|(k, v)| (k.to_owned(), v.to_owned())).unwrap();
        env.push((k, v));
    }
    assert_eq!(words[0], "socialdrive", "{command}");
    let out_at = words.iter().position(|w| w == "--out").expect("the command names its output") + 1;
    words[out_at] = out.display().to_string();
    for (key, value) in overrides {
        let at = words.iter().position(|w| w.starts_with(&format!("{key}:="))).unwrap_or_else(|| panic!("no {key}"));
        words[at] = format!("{key}:={value}");
    }
    let status = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(&words[1..])
        .envs(env)
        .current_dir(repo())
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success(), "{command}");
}

fn history(side: &serde_json::Value, field: &str) -> Vec<f64> {
    side["history"].as_array().unwrap().iter().map(|h| h[field].as_f64().unwrap()).collect()
}

#[test]
fn a_sidecars_command_makes_the_same_weights_again() {
    let dir = tempfile::tempdir().unwrap();
    let (first, again) = (dir.path().join("first"), dir.path().join("again"));
    let status = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(["dpl", "train", "--episodes", "40", "--out", first.to_str().unwrap()])
        .args(["-p", "train.max_epochs:=2", "-p", "train.max_train_windows:=1024", "-p", "train.batch_size:=256"])
        .env("RAYON_NUM_THREADS", "1")
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let side = sidecar(&first.join("dpl.safetensors"));
    let command = side["command"].as_str().expect("the sidecar records its command");
    assert!(command.starts_with("RAYON_NUM_THREADS=1 socialdrive dpl train --episodes 40 "), "{command}");
    assert!(command.contains("train.max_epochs:=2") && command.contains("train.batch_size:=256"), "{command}");

    run_command(command, &again, &[]);
    let remade = sidecar(&again.join("dpl.safetensors"));
    assert_eq!(history(&side, "train_loss"), history(&remade, "train_loss"));
    assert_eq!(history(&side, "validation_loss"), history(&remade, "validation_loss"));
    for file in ["dpl.safetensors", "last.safetensors", "last.optim.safetensors"] {
        assert!(
            std::fs::read(first.join(file)).unwrap() == std::fs::read(again.join(file)).unwrap(),
            "{file} differs between the run and its command"
        );
    }
}

/// The shipped model's first epoch, made again from what its sidecar records. Its sidecar
/// predates `command` (and was trained with the op-by-op GRU, which the fused one matches to
/// ~10⁻⁶), so the command comes from the same `reproduce_command` the trainer now writes, and
/// the losses are compared to a relative 10⁻⁵.
#[test]
fn the_shipped_models_command_reproduces_its_first_epoch() {
    let shipped = repo().join(socialdrive::policy_spec::DEFAULT_DPL_WEIGHTS);
    let side = socialdrive_dpl::checkpoint::Sidecar::load(&shipped).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let command = match &side.command {
        Some(c) => c.clone(),
        None => format!("RAYON_NUM_THREADS=1 {}", side.reproduce_command(dir.path()).unwrap()),
    };
    run_command(&command, dir.path(), &[("train.max_epochs", "1".into()), ("train.patience", "1".into())]);
    let remade = sidecar(&dir.path().join("dpl.safetensors"));
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * b.abs();
    let (was, now) = (&side.history[0], &remade["history"][0]);
    for (name, a, b) in [
        ("train_loss", now["train_loss"].as_f64().unwrap(), was.train_loss),
        ("validation_loss", now["validation_loss"].as_f64().unwrap(), was.validation_loss),
        ("validation_kl", now["validation_kl"].as_f64().unwrap(), was.validation_kl),
    ] {
        assert!(close(a, b), "epoch 1 {name}: {a} now, {b} in the shipped sidecar ({command})");
    }
    assert_eq!(remade["train_windows"].as_u64().unwrap() as usize, side.train_windows, "the same data");
}
