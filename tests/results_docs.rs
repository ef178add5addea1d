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

/// The figures an evaluation summary gives the README, as the README writes them.
fn evaluation_phrases(s: &serde_json::Value) -> Vec<String> {
    let mean_ci = |k: &str| (s[k]["mean"].as_f64().unwrap(), s[k]["ci95"].as_f64().unwrap());
    let (travel, travel_ci) = mean_ci("travel_time");
    let (re, re_ci) = mean_ci("return_ego");
    let (rc, rc_ci) = mean_ci("return_coord");
    vec![
        format!("{} unseen seeds", s["episodes"]),
        format!(
            "success {} [{:.1}, {:.1}]",
            pct(&s["success"]["rate"]),
            100.0 * s["success"]["low"].as_f64().unwrap(),
            100.0 * s["success"]["high"].as_f64().unwrap()
        ),
        format!("collisions {}", pct(&s["collision"]["rate"])),
        format!("time-outs {}", pct(&s["timeout"]["rate"])),
        format!("travel {travel:.2} ± {travel_ci:.2} s"),
        format!("R_E {re:.2} ± {re_ci:.2}"),
        format!("R_C {rc:.2} ± {rc_ci:.2}"),
    ]
}

/// The README's table row that names `docs/results/<file>` quotes its figures.
fn check_evaluation_row(file: &str) {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let name = format!("docs/results/{file}");
    let row = readme
        .lines()
        .find(|l| l.starts_with('|') && l.contains(&name))
        .unwrap_or_else(|| panic!("README.md has no table row naming {name}"));
    for w in evaluation_phrases(&json(file)["summary"]) {
        assert!(row.contains(w.as_str()), "README.md's row for {name} should quote `{w}`: {row}");
    }
}

#[test]
fn the_readme_quotes_the_rule_based_evaluation_as_measured() {
    check_evaluation_row("eval_rule.json");
}

#[test]
fn the_readme_quotes_the_shipped_policys_evaluation_as_measured() {
    check_evaluation_row("eval_pa_ppo.json");
    check_evaluation_row("eval_advisor.json");
    check_evaluation_row("eval_pa_ppo_no_advisor.json");
}

#[test]
fn the_shipped_policy_meets_the_learning_goal_its_evaluation_claims() {
    // Issue goal: success ≥ 90 %, collisions ≤ 2 %, mean travel time below the rule-based AV's.
    let learned = &json("eval_pa_ppo.json")["summary"];
    let rule = &json("eval_rule.json")["summary"];
    assert_eq!(learned["episodes"], 500);
    assert!(learned["success"]["rate"].as_f64().unwrap() >= 0.90, "{}", learned["success"]);
    assert!(learned["collision"]["rate"].as_f64().unwrap() <= 0.02, "{}", learned["collision"]);
    assert!(
        learned["travel_time"]["mean"].as_f64().unwrap() < rule["travel_time"]["mean"].as_f64().unwrap(),
        "travel {} vs rule {}",
        learned["travel_time"],
        rule["travel_time"]
    );
    assert_eq!(learned["first_seed"], rule["first_seed"], "the same unseen seeds");
    // And it is the shipped file, version for version.
    let policy = learned["policy"].as_str().unwrap();
    assert!(policy.starts_with("models/policy/pa-ppo/policy.safetensors"), "{policy}");
    let shipped = socialdrive_planner::policy::PolicyFile::load(
        &repo().join("models/policy/pa-ppo/policy.safetensors"),
        &candle_core::Device::Cpu,
    )
    .unwrap();
    assert!(policy.ends_with(&format!("(v{})", shipped.version)), "{policy} vs shipped v{}", shipped.version);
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

/// The paper experiment's cost, as `socialdrive report` wrote it beside the committed report.
#[test]
fn the_readme_quotes_the_paper_experiments_cost_as_measured() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let s = json("paper/summary.json");
    let hours = |k: &str| format!("{:.2} h", s[k].as_f64().unwrap() / 3600.0);
    let (done, total) = (s["runs_done"].as_u64().unwrap(), s["runs_total"].as_u64().unwrap());
    assert_eq!(done, total, "the committed report covers the whole experiment");
    assert_eq!(s["options"]["seeds"], 5, "at the paper's five seeds");
    for w in [format!("{done} runs"), hours("run_wall_s"), hours("projected_s")] {
        assert!(readme.contains(&w), "README.md should quote `{w}` (docs/results/paper/summary.json)");
    }
    let dqn = s["median_run_s"]["dqn"]["median_s"].as_f64().unwrap();
    let share = 5.0 * dqn / s["projected_s"].as_f64().unwrap();
    for w in [format!("DQN's median run {:.1} min", dqn / 60.0), format!("{:.0} % of the projection", 100.0 * share)] {
        assert!(readme.contains(&w), "README.md should quote `{w}` (docs/results/paper/summary.json)");
    }
    let report = std::fs::read_to_string(repo().join("docs/results/paper/report.md")).unwrap();
    assert!(report.contains(&format!("Runs done: {done} of {total}")), "report.md and summary.json are one run");
    // The README's summary of the verdicts, as the report gives them.
    let verdict = |starts: &str| -> &str {
        let line = report.lines().find(|l| l.contains(starts)).unwrap_or_else(|| panic!("report.md: no `{starts}`"));
        line.rsplit(": ").next().unwrap()
    };
    assert!(verdict("The paper's cases 2–3").starts_with("**reproduced**"));
    for claim in ["Driving priors help", "PA-PPO beats PPO", "PA-PPO beats A2C", "Best φ near π/12", "A dip at π/6"]
    {
        assert!(!verdict(claim).starts_with("**reproduced**"), "README.md says `{claim}` does not reproduce");
    }
    let safety = report.lines().skip_while(|l| !l.contains("PA-PPO beats A2C")).nth(1).unwrap();
    assert!(safety.ends_with("pa-ppo arrives more often"), "README.md says A2C crashes more: {safety}");
}

/// The DPL ablation run again on the shipped DPL model (`docs/results/priors-gcf/`): the
/// README quotes its verdict as the report gives it, and the report is of that block only.
#[test]
fn the_readme_quotes_the_ablation_on_the_shipped_dpl_model_as_measured() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let s = json("priors-gcf/summary.json");
    assert_eq!(s["runs_done"], s["runs_total"], "the committed report covers the whole block");
    assert_eq!(s["options"]["seeds"], 5);
    assert_eq!(s["options"]["dpl_weights"], "models/dpl/dpl.safetensors");
    let report = std::fs::read_to_string(repo().join("docs/results/priors-gcf/report.md")).unwrap();
    let claim = report.lines().find(|l| l.starts_with("- Driving priors help:")).expect("report.md: the priors claim");
    let difference = claim.split(" = ").nth(1).and_then(|r| r.split(" (").next()).unwrap();
    assert!(
        readme.contains(&format!("pa-ppo-no-priors = {difference} in training return")),
        "README should quote {difference}"
    );
    assert!(!claim.contains("**reproduced**"), "README.md says the claim does not reproduce: {claim}");
    let success = report.lines().skip_while(|l| !l.starts_with("- Driving priors help:")).nth(1).unwrap();
    let rates: Vec<&str> =
        success.split("success ").nth(1).unwrap().split(" vs ").map(|r| r.split(' ').next().unwrap()).collect();
    assert!(
        readme.contains(&format!("{} % against {} % success", rates[0], rates[1])),
        "README should quote {rates:?}"
    );
}

/// The README's soak row quotes the documented 30-minute run (`docs/results/soak/soak.json`,
/// written by the ignored memory test in `tests/soak.rs`), which met the memory goal.
#[test]
fn the_readme_quotes_the_documented_soak_as_measured() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let s = json("soak/soak.json");
    let growth = s["rss_growth_after_warm_up"].as_f64().unwrap();
    assert!(growth < 0.05, "the documented soak met the < 5 % goal: {growth}");
    assert_eq!(s["sync_timeouts"], 0);
    let row = readme
        .lines()
        .find(|l| l.starts_with('|') && l.contains("docs/results/soak/soak.json"))
        .expect("README.md has a row naming docs/results/soak/soak.json");
    for w in [
        format!("{} episodes", s["episodes"]),
        format!("{:.0} min", s["wall_s"].as_f64().unwrap() / 60.0),
        format!("{:+.1} %", 100.0 * growth),
        format!("{:.1} MiB", s["rss_after_warm_up_mib"].as_f64().unwrap()),
        format!("{:.1} MiB", s["rss_late_peak_mib"].as_f64().unwrap()),
        format!("{} messages", s["bag_messages"]),
    ] {
        assert!(row.contains(w.as_str()), "README.md's soak row should quote `{w}`: {row}");
    }
}

#[test]
fn the_learning_tries_table_quotes_each_tries_evaluation() {
    let dir = repo().join("docs/results/learning");
    let table = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let mut rows = 0;
    for line in table.lines().filter(|l| l.starts_with("| l") || l.starts_with("| L")) {
        let name = line.split('|').nth(1).unwrap().trim();
        let e: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(name).join("eval.json")).unwrap()).unwrap();
        let (g, s) = (&e["summary"], &e["sampled_summary"]);
        for w in [
            format!("greedy: success {}", pct(&g["success"]["rate"])),
            format!("collisions {}, time-outs {}", pct(&g["collision"]["rate"]), pct(&g["timeout"]["rate"])),
            format!("sampled: success {}, collisions {}", pct(&s["success"]["rate"]), pct(&s["collision"]["rate"])),
        ] {
            assert!(line.contains(&w), "docs/results/learning/README.md, try {name}: should quote `{w}`: {line}");
        }
        assert_eq!(g["first_seed"], 1u64 << 41, "{name}: the validation block");
        rows += 1;
    }
    assert!(rows >= 8, "the tries' rows");
    // The shield alone, in front of always-SPEED_UP, on the same seeds.
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("shield-eval.json")).unwrap()).unwrap();
    let s = &e["summary"];
    assert_eq!(s["first_seed"], 1u64 << 41);
    let quoted = format!(
        "success {}, collisions {}, time-outs {}, travel {:.2} s",
        pct(&s["success"]["rate"]),
        pct(&s["collision"]["rate"]),
        pct(&s["timeout"]["rate"]),
        s["travel_time"]["mean"].as_f64().unwrap()
    );
    assert!(table.contains(&quoted), "docs/results/learning/README.md should quote the shield alone: `{quoted}`");
}

/// The learning tries' test-block paragraph quotes the two evaluations of the same 1,000 seeds.
#[test]
fn the_learning_test_block_paragraph_quotes_its_evaluations() {
    let dir = repo().join("docs/results/learning");
    let text = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let flat = text.split_whitespace().collect::<Vec<_>>().join(" ");
    let summary = |n: &str| -> serde_json::Value {
        let path = dir.join("test-block").join(format!("{n}.json"));
        serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(path).unwrap()).unwrap()["summary"].clone()
    };
    let (lkd, rule) = (summary("lKd"), summary("rule"));
    for s in [&lkd, &rule] {
        assert_eq!(s["first_seed"], 1u64 << 42, "the test block");
        assert_eq!(s["episodes"], 1000);
        let phrase = format!(
            "{} (95 % interval {:.1}–{:.1} %), collisions {} ({:.1}–{:.1} %), time-outs {}, travel {:.2} s, PET p5 {:.1} s",
            pct(&s["success"]["rate"]),
            100.0 * s["success"]["low"].as_f64().unwrap(),
            100.0 * s["success"]["high"].as_f64().unwrap(),
            pct(&s["collision"]["rate"]),
            100.0 * s["collision"]["low"].as_f64().unwrap(),
            100.0 * s["collision"]["high"].as_f64().unwrap(),
            pct(&s["timeout"]["rate"]),
            s["travel_time"]["mean"].as_f64().unwrap(),
            s["pet"]["p5"].as_f64().unwrap(),
        );
        assert!(flat.contains(&phrase), "docs/results/learning/README.md should quote `{phrase}`");
    }
    // Every training seed of the recipe on the same test seeds, and their mean.
    let seeds: Vec<(u32, serde_json::Value)> =
        [11, 12, 13, 14, 15].map(|k| (k, summary(&if k == 11 { "lKd".into() } else { format!("lKd{k}") }))).into();
    for (k, s) in &seeds {
        assert_eq!(s["first_seed"], 1u64 << 42, "seed {k}: the test block");
        let row = format!(
            "| {k} | {} | {} | {} | {:.2} s | {:.1} s |",
            pct(&s["success"]["rate"]),
            pct(&s["collision"]["rate"]),
            pct(&s["timeout"]["rate"]),
            s["travel_time"]["mean"].as_f64().unwrap(),
            s["pet"]["p5"].as_f64().unwrap()
        );
        assert!(text.lines().any(|l| l == row), "the five-seed table should have `{row}`");
    }
    let mean = |k: &str| seeds.iter().map(|(_, s)| s[k]["rate"].as_f64().unwrap()).sum::<f64>() / 5.0;
    let (success, collisions) = (mean("success"), mean("collision"));
    let means = format!("mean success {:.1} %, mean collisions {:.1} %", 100.0 * success, 100.0 * collisions);
    assert!(flat.contains(&means), "`{means}`");
    let readme =
        std::fs::read_to_string(repo().join("README.md")).unwrap().split_whitespace().collect::<Vec<_>>().join(" ");
    let quoted = format!("arrives in {:.1} % with {:.1} % collisions on average", 100.0 * success, 100.0 * collisions);
    assert!(readme.contains(&quoted), "README.md should quote `{quoted}`");
    let ratio = lkd["travel_time"]["mean"].as_f64().unwrap() / rule["travel_time"]["mean"].as_f64().unwrap();
    assert!(flat.contains(&format!("{ratio:.2} × the rule-based AV's")), "the travel ratio {ratio:.2}");
    let e: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("lZc-no-shield-eval.json")).unwrap()).unwrap();
    let s = &e["summary"];
    let quoted = format!("success {}, collisions {}", pct(&s["success"]["rate"]), pct(&s["collision"]["rate"]));
    assert!(flat.contains(&format!("is always-SPEED_UP again ({quoted})")), "lZc without its shield: `{quoted}`");
}

/// "Where learning stands" in the README quotes the tries' and the controls' evaluations.
#[test]
fn the_readme_quotes_where_learning_stands_from_the_evaluations() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let dir = repo().join("docs/results/learning");
    let summary = |file: &str| -> serde_json::Value {
        let e: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join(file)).unwrap()).unwrap();
        e["summary"].clone()
    };
    let travel = |s: &serde_json::Value| format!("{:.2} s", s["travel_time"]["mean"].as_f64().unwrap());
    let (lzc, shield, rule, ls) =
        (summary("lZc/eval.json"), summary("shield-eval.json"), summary("rule-eval.json"), summary("lS/eval.json"));
    let outcome = |s: &serde_json::Value| {
        format!(
            "{} success, {} collisions, travel {}",
            pct(&s["success"]["rate"]),
            pct(&s["collision"]["rate"]),
            travel(s)
        )
    };
    let (lkd, lkd_test, rule_test) =
        (summary("lKd/eval.json"), summary("test-block/lKd.json"), summary("test-block/rule.json"));
    for want in [
        format!("no shield running: {} on the same validation seeds", outcome(&lkd)),
        format!("from 2^42 {} against the rule-based AV's {}", outcome(&lkd_test), outcome(&rule_test)),
        format!("{} success, {} collisions, try lS", pct(&ls["success"]["rate"]), pct(&ls["collision"]["rate"])),
        format!(
            "try lZc: {} success, {} collisions, travel {}",
            pct(&lzc["success"]["rate"]),
            pct(&lzc["collision"]["rate"]),
            travel(&lzc)
        ),
        format!("always-SPEED_UP {}, {}", pct(&shield["success"]["rate"]), pct(&shield["collision"]["rate"])),
        format!(
            "rule-based AV {}, {}, {}",
            pct(&rule["success"]["rate"]),
            pct(&rule["collision"]["rate"]),
            travel(&rule)
        ),
    ] {
        let flat = readme.split_whitespace().collect::<Vec<_>>().join(" ");
        assert!(flat.contains(&want), "README.md, Where learning stands: should quote `{want}`");
    }
}

/// The probe's table quotes each policy's probe JSON.
#[test]
fn the_probe_table_quotes_each_probe() {
    let dir = repo().join("docs/results/probe");
    let table = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let mut rows = 0;
    for line in table.lines().filter(|l| l.starts_with("| ") && !l.starts_with("| policy") && !l.starts_with("| ---")) {
        let name = line.split('|').nth(1).unwrap().trim();
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap()).unwrap();
        assert_eq!(r["first_seed"], 1u64 << 41, "{name}: the validation block");
        assert!(r["episodes"].as_u64().unwrap() >= 300);
        for f in r["first_through"].as_array().unwrap() {
            let want = format!(
                "{} of {} vs {} of {} ({:+.1} ± {:.1} points)",
                pct(&f["policy"]["rate"]),
                f["policy"]["n"],
                pct(&f["rule"]["rate"]),
                f["rule"]["n"],
                100.0 * f["difference"].as_f64().unwrap(),
                100.0 * f["difference_ci95"].as_f64().unwrap()
            );
            assert!(line.contains(&want), "probe {name}: should quote `{want}`: {line}");
        }
        let c = &r["counterfactual"];
        let d = &c["aggressive_minus_conservative"];
        let want = format!("{:+.5} ± {:.5}", d["mean"].as_f64().unwrap(), d["ci95"].as_f64().unwrap());
        assert!(line.contains(&want), "probe {name}: should quote `{want}`: {line}");
        assert!(line.contains(&format!("{} in {} episodes", c["decisions"], c["episodes"])));
        rows += 1;
    }
    assert_eq!(rows, 9, "the shipped policy and eight tries");
}

/// The README's scoring example, as `socialdrive score` wrote it.
#[test]
fn the_readme_quotes_the_golden_bags_score_as_measured() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let doc = json("score/golden-pa-ppo-vs-rule.json");
    let policy = doc["summary"]["score"]["mean"].as_f64().unwrap();
    let baseline = doc["comparison"]["baseline"]["score"]["mean"].as_f64().unwrap();
    let w = format!("score {:.3} each", policy);
    assert!(readme.contains(&w), "README.md should quote `{w}` (docs/results/score/golden-pa-ppo-vs-rule.json)");
    assert_eq!(format!("{baseline:.3}"), format!("{policy:.3}"), "`each`: the rule-based AV scores the same");
}

/// docs/results/latent_refresh/README.md: its tables and the paired comparison, recomputed
/// from the evaluations beside it.
#[test]
fn the_latent_refresh_figures_are_those_of_their_files() {
    let doc = std::fs::read_to_string(repo().join("docs/results/latent_refresh/README.md")).unwrap();
    let eval = |name: &str| json(&format!("latent_refresh/{name}"));
    let summary_row = |k: u32, e: &serde_json::Value| {
        let s = &e["summary"];
        format!("| {k} | {} of 300 | {} | {} |", s["success"]["count"], s["collision"]["count"], s["timeout"]["count"])
    };
    for k in [1, 3, 5] {
        let e = eval(&format!("eval_k{k}.json"));
        let row = summary_row(k, &e);
        let travel = format!("{row} {:.2} s |", e["summary"]["travel_time"]["mean"].as_f64().unwrap());
        assert!(doc.contains(&travel), "the README should have `{travel}`");
    }
    // Paired by seed: K = 5 against K = 1.
    let (a, b) = (eval("eval_k1.json"), eval("eval_k5.json"));
    let outcomes = |e: &serde_json::Value| -> Vec<String> {
        e["episodes"].as_array().unwrap().iter().map(|x| x["outcome"].as_str().unwrap().to_owned()).collect()
    };
    let (oa, ob) = (outcomes(&a), outcomes(&b));
    let same = oa.iter().zip(&ob).filter(|(x, y)| x == y).count();
    assert!(doc.contains(&format!("{same} of 300 episodes end the same way")), "{same} alike");
    let won = |o: &str| f64::from(u8::from(o == "arrived"));
    let d: Vec<f64> = oa.iter().zip(&ob).map(|(x, y)| won(y) - won(x)).collect();
    let n = d.len() as f64;
    let mean = d.iter().sum::<f64>() / n;
    let sd = (d.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let half = 1.645 * sd / n.sqrt();
    let pct = |v: f64| format!("{:+.2}", 100.0 * v).replace('-', "−");
    let quoted = format!(
        "+{:.2} points, 90 % interval [{}, {}] points, inside ±2 points",
        100.0 * mean,
        pct(mean - half),
        pct(mean + half)
    );
    assert!(doc.contains(&quoted), "the README should say `{quoted}`");
    assert!(mean - half > -0.02 && mean + half < 0.02, "equivalent within ±2 points");
    // The policies trained at 1 and at 5 decide alike on every seed.
    let (t1, t5) = (eval("lzc_k1_eval.json"), eval("lzc_k5_eval.json"));
    assert_eq!(t1["episodes"], t5["episodes"]);
    for (k, t) in [(1, &t1), (5, &t5)] {
        let report = eval(&format!("lzc_k{k}_train_report.json"));
        let row = format!(
            "{} {:.1} s | {:.1} | {} |",
            summary_row(k, t),
            report["wall_s"].as_f64().unwrap(),
            report["time"]["dpl"].as_f64().unwrap(),
            group(report["work"]["windows_encoded"].as_u64().unwrap())
        );
        assert!(doc.contains(&row), "the README should have `{row}`");
    }
}

/// `1234567` as `1,234,567`.
fn group(n: u64) -> String {
    let s = n.to_string();
    s.as_bytes().rchunks(3).rev().map(|c| std::str::from_utf8(c).unwrap()).collect::<Vec<_>>().join(",")
}

/// The throughput table of docs/results/latent_refresh/README.md and the README's comparison,
/// from the three `bench train` JSONs of that sitting.
#[test]
fn the_training_throughput_comparison_is_that_of_its_files() {
    let doc = std::fs::read_to_string(repo().join("docs/results/latent_refresh/README.md")).unwrap();
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    for (name, file) in
        [("before", "bench_train_base.json"), ("K = 1", "bench_train_k1.json"), ("K = 5", "bench_train_k5.json")]
    {
        let b = json(&format!("latent_refresh/{file}"));
        let t = &b["time_split"];
        let f = |k: &str| format!("{:.1}", t[k].as_f64().unwrap());
        let row = format!(
            "| {name} ({file}) | {:.1} s | {:.0} | {} | {} | {} | {} |",
            b["wall_s"].as_f64().unwrap(),
            b["decisions_per_s"].as_f64().unwrap(),
            f("dpl"),
            f("rollout"),
            f("bag_write"),
            f("update")
        );
        assert!(doc.contains(&row), "docs/results/latent_refresh/README.md should have `{row}`");
    }
    let (base, k1) = (json("latent_refresh/bench_train_base.json"), json("latent_refresh/bench_train_k1.json"));
    let w = format!(
        "took {:.1} s and this one with latents at every decision {:.1} s",
        base["wall_s"].as_f64().unwrap(),
        k1["wall_s"].as_f64().unwrap()
    );
    assert!(readme.contains(&w), "README.md should say `{w}`");
    assert_eq!(json("bench_train.json"), json("latent_refresh/bench_train_k5.json"), "the README's row is K = 5's");
}

/// docs/results/ppo_minibatch/README.md: each row from its train report and evaluation, and
/// the claim that the three policies decide alike.
#[test]
fn the_minibatch_table_is_that_of_its_files() {
    let doc = std::fs::read_to_string(repo().join("docs/results/ppo_minibatch/README.md")).unwrap();
    let mut episodes = Vec::new();
    for m in [64, 128, 256] {
        let r = json(&format!("ppo_minibatch/mb{m}_train_report.json"));
        let e = json(&format!("ppo_minibatch/mb{m}_eval.json"));
        let s = &e["summary"];
        let row = format!(
            "| {m} | {:.1} s | {:.1} s | {} of 300 | {} | {} |",
            r["time"]["update"].as_f64().unwrap(),
            r["wall_s"].as_f64().unwrap(),
            s["success"]["count"],
            s["collision"]["count"],
            s["timeout"]["count"]
        );
        assert!(doc.contains(&row), "the README should have `{row}`");
        episodes.push(e["episodes"].clone());
    }
    assert!(episodes.windows(2).all(|w| w[0] == w[1]), "the same decisions on every seed");
}

/// The README's bag-cost row quotes `docs/results/bench_bags.json`, whose marked setting is
/// the one the rollouts write with.
#[test]
fn the_readme_quotes_the_bag_costs_as_measured() {
    let readme = std::fs::read_to_string(repo().join("README.md")).unwrap();
    let b = json("bench_bags.json");
    let row = readme
        .lines()
        .find(|l| l.starts_with('|') && l.contains("docs/results/bench_bags.json"))
        .expect("README.md has a row naming docs/results/bench_bags.json");
    let costs = b["costs"].as_array().unwrap();
    let find = |compression: &str, level: u64, span: bool| {
        costs
            .iter()
            .find(|c| {
                c["compression"] == compression
                    && c["level"] == level
                    && c["max_chunk_duration_ns"].is_null() != span
                    && c["chunk_size"] == 1048576
            })
            .unwrap()
    };
    let rollouts = find("zstd", 0, false);
    assert_eq!(rollouts["default"], true, "the rollouts' setting is the marked one");
    let ms = |c: &serde_json::Value, k: &str| format!("{:.1} ms", 1e3 * c[k].as_f64().unwrap());
    let mb = |c: &serde_json::Value| format!("{:.2} MB", c["bytes"].as_f64().unwrap() / 1e6);
    for w in [
        format!("{} episodes ({} decisions, {} messages)", b["episodes"], b["decisions"], b["messages"]),
        format!("writes in {}, {}, read back in {}", ms(rollouts, "write_s"), mb(rollouts), ms(rollouts, "read_s")),
        {
            let c = find("zstd", 0, true);
            format!("{}, {}, {}", ms(c, "write_s"), mb(c), ms(c, "read_s"))
        },
        format!("uncompressed {}, {}", ms(find("none", 0, true), "write_s"), mb(find("none", 0, true))),
        format!("level 19 {}, {}", ms(find("zstd", 19, true), "write_s"), mb(find("zstd", 19, true))),
    ] {
        assert!(row.contains(&w), "README.md's bag-cost row should quote `{w}`: {row}");
    }
}
