//! `socialdrive experiment paper --quick` end to end, then `socialdrive report` on its folder:
//! every run trains and is evaluated, a second invocation finds them done, and the report holds
//! the tables, the claims and the figures.

use std::process::Command;

fn socialdrive(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("RUST_LOG", "warn")
        .output()
        .unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

#[test]
fn the_quick_experiment_runs_resumes_and_reports() {
    let dir = tempfile::tempdir().unwrap();
    let exp = dir.path().join("exp");
    let exp_s = exp.to_str().unwrap();
    let first = String::from_utf8(socialdrive(&["experiment", "paper", "--quick", "-o", exp_s]).stdout).unwrap();
    assert_eq!(first.matches(": Trained in").count(), 24, "12 variants × 2 seeds: {first}");
    for v in ["pa-ppo", "pa-ppo-no-priors", "pa-ppo-features", "ppo", "a2c", "dqn", "phi-0", "phi-pi2"] {
        for seed in 0..2 {
            let run = exp.join("runs").join(v).join(format!("seed{seed}"));
            for f in ["policy.safetensors", "metrics.csv", "eval.json"] {
                assert!(run.join(f).exists(), "{}", run.join(f).display());
            }
            assert!(!run.join("bags").exists(), "a finished run's bags are removed");
            let eval: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(run.join("eval.json")).unwrap()).unwrap();
            assert_eq!(eval["summary"]["episodes"], 20);
            assert_eq!(eval["summary"]["first_seed"], 1u64 << 40, "unseen seeds");
        }
    }
    // φ of the sweep reaches the trainer: the run's R_global is cos φ·R_E + sin φ·R_C.
    let rows = std::fs::read_to_string(exp.join("runs/phi-pi2/seed0/metrics.csv")).unwrap();
    let header: Vec<&str> = rows.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|c| *c == name).unwrap();
    let last: Vec<&str> = rows.lines().last().unwrap().split(',').collect();
    let (rg, rc): (f64, f64) =
        (last[col("charts/return_global")].parse().unwrap(), last[col("charts/return_coord")].parse().unwrap());
    assert!((rg - rc).abs() < 1e-6 * rc.abs().max(1.0), "at φ = π/2 R_global is R_C: {rg} vs {rc}");

    let again = String::from_utf8(socialdrive(&["experiment", "paper", "--quick", "-o", exp_s]).stdout).unwrap();
    assert_eq!(again.matches(": AlreadyDone").count(), 24, "{again}");

    let report = dir.path().join("report");
    socialdrive(&["report", exp_s, "--out", report.to_str().unwrap()]);
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();
    for part in [
        "## Driving priors (Fig. 7a)",
        "## Algorithms (Fig. 7b)",
        "## Coordination tendency φ (Figs. 8, 9)",
        "## The paper's claims",
        "Driving priors help: pa-ppo − pa-ppo-no-priors",
        "  - on unseen seeds, success ",
        "| φ = 5π/12 | 2 |",
        "the **--quick** preset",
        "Runs done: 24 of 24",
        "## Cases (Figs. 10–11)",
        "| φ = π/12, a conservative HV | pa-ppo seed 0 | 2^40 + ",
        "| φ = 5π/12 | phi-5pi12 seed 0 | 2^40 + ",
        "### Who goes first, by the HV's style",
        "for each of its 2 trained seeds",
    ] {
        assert!(md.contains(part), "report.md lacks `{part}`:\n{md}");
    }
    for png in
        ["fig7a_priors.png", "fig7b_algorithms.png", "fig8_phi_curves.png", "fig9_phi.png", "fig_phi_outcomes.png"]
    {
        let bytes = std::fs::read(report.join(png)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{png}");
        assert!(md.contains(&format!("![]({png})")), "report.md shows {png}");
    }
    for n in 1..=5 {
        for png in [format!("case{n}_speed.png"), format!("case{n}_frames.png")] {
            let bytes = std::fs::read(report.join(&png)).unwrap();
            assert_eq!(&bytes[1..4], b"PNG", "{png}");
            assert!(md.contains(&format!("![]({png})")), "report.md shows {png}");
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["runs_done"], 24);
    assert_eq!(summary["variants"].as_array().unwrap().len(), 12);
    let run_wall = summary["run_wall_s"].as_f64().unwrap();
    let span = summary["span_s"].as_f64().unwrap();
    assert!(run_wall > 0.0 && span >= 0.9 * run_wall, "runs follow each other: span {span} s, runs {run_wall} s");
}

#[test]
fn a_folder_without_an_experiment_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(["report", dir.path().to_str().unwrap(), "--out", dir.path().join("r").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not an experiment folder (no experiment.json)"), "{err}");
    let bad = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(["experiment", "paper", "--quick", "--only", "nope", "-o", dir.path().join("e").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--only `nope`: no such variant"), "named");
}
