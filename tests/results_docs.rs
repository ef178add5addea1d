//! The README's figures on the learned planner's yardsticks come from the JSON files under
//! `docs/results/` (written by the commands the README names): a figure that disagrees with its
//! file fails here.

use std::path::Path;

fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn json(name: &str) -> serde_json::Value {
    let path = repo().join("docs/results").join(name);
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn pct(v: &serde_json::Value) -> String {
    format!("{:.1} %", 100.0 * v.as_f64().unwrap())
}

#[test]
fn the_readme_quotes_the_rule_based_evaluation_as_measured() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let s = &json("eval_rule.json")["summary"];
    let want = [
        format!("{} unseen seeds", s["episodes"]),
        format!(
            "success {} [{:.1}, {:.1}]",
            pct(&s["success"]["rate"]),
            100.0 * s["success"]["low"].as_f64().unwrap(),
            100.0 * s["success"]["high"].as_f64().unwrap()
        ),
        format!("collisions {}", pct(&s["collision"]["rate"])),
        format!("time-outs {}", pct(&s["timeout"]["rate"])),
        format!(
            "travel {:.2} ± {:.2} s",
            s["travel_time"]["mean"].as_f64().unwrap(),
            s["travel_time"]["ci95"].as_f64().unwrap()
        ),
        format!(
            "R_E {:.2} ± {:.2}",
            s["return_ego"]["mean"].as_f64().unwrap(),
            s["return_ego"]["ci95"].as_f64().unwrap()
        ),
        format!(
            "R_C {:.2} ± {:.2}",
            s["return_coord"]["mean"].as_f64().unwrap(),
            s["return_coord"]["ci95"].as_f64().unwrap()
        ),
    ];
    for w in &want {
        assert!(readme.contains(w.as_str()), "README.md should quote `{w}` (docs/results/eval_rule.json)");
    }
}

#[test]
fn the_readme_quotes_the_planner_benchmark_as_measured() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let b = json("bench_planner.json");
    assert_eq!(b["rayon_threads"], "1", "the benchmark is pinned to one thread");
    for t in b["timings"].as_array().unwrap() {
        let w = format!("p50 {:.3} ms", t["p50_ms"].as_f64().unwrap());
        assert!(
            readme.contains(&w),
            "README.md should quote `{w}` for {} (docs/results/bench_planner.json)",
            t["what"]
        );
    }
}

#[test]
fn the_readme_quotes_the_training_benchmark_as_measured() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let b = json("bench_train.json");
    let decisions = b["decisions"].as_u64().unwrap();
    let grouped = decisions
        .to_string()
        .as_bytes()
        .rchunks(3)
        .rev()
        .map(|c| std::str::from_utf8(c).unwrap())
        .collect::<Vec<_>>()
        .join(",");
    let w = format!("{grouped} decisions in {:.1} s wall", b["wall_s"].as_f64().unwrap());
    assert!(readme.contains(&w), "README.md should quote `{w}` (docs/results/bench_train.json)");
    assert_eq!(b["met"], b["wall_s"].as_f64().unwrap() <= b["goal_wall_s"].as_f64().unwrap());
}
