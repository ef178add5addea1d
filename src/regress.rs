//! `socialdrive regress`: each golden bag's scenario remade from what the bag says made it (its
//! `custom_data`, see [`crate::provenance`]), run with the given planner in the in-process
//! pipeline (the same messages a launch publishes), and compared with the bag topic by topic
//! (`socialdrive_bags::diff_bags`) and episode by episode. `tests/golden.rs` calls it too.

use anyhow::Context as _;
use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};
use serde::Serialize;
use socialdrive_bags::{BagDiff, BagReader, DiffOptions, Provenance, Tolerances, WriterOptions, diff_bags};
use socialdrive_msgs::msg::StepOutcome;
use socialdrive_planner::learned::LearnedConfig;
use socialdrive_sim::SimConfig;
use std::path::{Path, PathBuf};

use crate::policy_spec::PolicySpec;
use crate::provenance::{parse_action_selection, scenario_provenance, sha256_file};

/// The commands whose bags can be remade (`dpl data` bags have no AV to regress).
pub const REMAKEABLE: &[&str] = &["rollout", "launch"];

/// How to regress.
#[derive(Debug, Clone, Default)]
pub struct RegressOptions {
    /// `rule`, `advisor` or weights to drive the AV (default: the policy the bag names).
    pub policy: Option<String>,
    /// DPL weights for a policy with latents (default: those the bag names).
    pub dpl_weights: Option<PathBuf>,
    /// Tolerances of numeric fields (default: exact).
    pub tolerances: Tolerances,
}

/// One episode's end, from `/simulator/step`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    pub episode: u32,
    /// Policy steps taken.
    pub steps: u32,
    pub arrived: bool,
    pub collided: bool,
    pub timed_out: bool,
    /// Simulated time from the episode's start to its end [s].
    pub duration_s: f64,
}

/// One golden bag against its remake.
#[derive(Debug, Clone, Serialize)]
pub struct GoldenReport {
    /// The golden bag.
    pub bag: PathBuf,
    /// What the golden bag says made it.
    pub command: String,
    pub seed: u64,
    pub episodes: u32,
    /// The policy the remake ran.
    pub policy: String,
    /// Things worth knowing that are not differences (e.g. weights changed since recording).
    pub notes: Vec<String>,
    /// Topic by topic, golden (A) against remade (B).
    pub diff: BagDiff,
    /// Episode ends in the golden bag.
    pub outcomes_golden: Vec<Outcome>,
    /// Episode ends in the remake.
    pub outcomes_remade: Vec<Outcome>,
}

impl GoldenReport {
    /// No topic differs and every episode ends the same.
    pub fn passed(&self) -> bool {
        self.diff.same() && self.outcomes_golden == self.outcomes_remade
    }

    /// The first episode whose end differs, as a sentence.
    pub fn outcome_difference(&self) -> Option<String> {
        if self.outcomes_golden == self.outcomes_remade {
            return None;
        }
        let describe = |o: Option<&Outcome>| match o {
            None => "no such episode".to_owned(),
            Some(o) => format!(
                "{} after {} steps ({:.1} s)",
                if o.collided {
                    "collided"
                } else if o.arrived {
                    "arrived"
                } else if o.timed_out {
                    "timed out"
                } else {
                    "ended"
                },
                o.steps,
                o.duration_s
            ),
        };
        let n = self.outcomes_golden.len().max(self.outcomes_remade.len());
        (0..n).find(|&k| self.outcomes_golden.get(k) != self.outcomes_remade.get(k)).map(|k| {
            format!(
                "episode {k}: golden {}, remade {}",
                describe(self.outcomes_golden.get(k)),
                describe(self.outcomes_remade.get(k))
            )
        })
    }
}

/// Episode ends on `/simulator/step` (none when the bag lacks the topic).
pub fn outcomes(bag: &BagReader, policy_rate_hz: f64) -> anyhow::Result<Vec<Outcome>> {
    if bag.topic("/simulator/step").is_none() {
        return Ok(Vec::new());
    }
    let mut out = Vec::new();
    for m in bag.messages::<StepOutcome>("/simulator/step") {
        let (_, s) = m.with_context(|| format!("reading /simulator/step of {}", bag.path().display()))?;
        if s.done {
            out.push(Outcome {
                episode: s.episode,
                steps: s.step,
                arrived: s.arrived,
                collided: s.collided,
                timed_out: s.timed_out,
                duration_s: f64::from(s.step) / policy_rate_hz,
            });
        }
    }
    Ok(out)
}

/// What `bag` says made it, with an error naming the bag when it does not say.
pub fn provenance_of(bag: &BagReader) -> anyhow::Result<Provenance> {
    let p = Provenance::from_custom_data(bag.custom_data()).with_context(|| format!("{}", bag.path().display()))?;
    anyhow::ensure!(
        REMAKEABLE.contains(&p.command.as_str()),
        "{}: made by `{}`; only bags of {} can be remade (they have an AV)",
        bag.path().display(),
        p.command,
        REMAKEABLE.join(", ")
    );
    Ok(p)
}

/// Remakes the scenario `golden` (whose provenance is `p`) into the new bag directory `out`,
/// returning the policy name and notes.
fn remake(
    golden: &Path,
    p: &Provenance,
    options: &RegressOptions,
    out: &Path,
) -> anyhow::Result<(String, Vec<String>)> {
    let source = format!("{}: custom_data socialdrive.params", golden.display());
    let mut config: SimConfig = socialdrive_params::from_yaml_str(&p.params, &source, "/simulator")?;
    config.seed = p.seed;
    let mut notes = Vec::new();
    let policy_arg = match (&options.policy, &p.policy) {
        (Some(given), _) => given.clone(),
        (None, Some(recorded)) => recorded.clone(),
        (None, None) => anyhow::bail!("{}: custom_data names no policy; pass --policy", golden.display()),
    };
    let spec = PolicySpec::load(&policy_arg, &config)
        .with_context(|| format!("the policy to remake {} with", golden.display()))?;
    if let PolicySpec::Learned { path, .. } = &spec
        && options.policy.is_none()
        && let Some(recorded) = &p.policy_sha256
        && path.is_file()
    {
        let now = sha256_file(path)?;
        if &now != recorded {
            notes
                .push(format!("{} changed since the bag was made (sha256 {recorded} then, {now} now)", path.display()));
        }
    }
    let mut learned = LearnedConfig::default();
    if options.policy.is_none() {
        if let Some(a) = &p.action_selection {
            learned.action_selection = parse_action_selection(a)
                .with_context(|| format!("{}: socialdrive.action_selection", golden.display()))?;
        }
        learned.seed = p.sample_seed.unwrap_or(learned.seed);
    }
    let dpl_path = options.dpl_weights.clone().or_else(|| p.dpl_weights.as_ref().map(PathBuf::from));
    let dpl_path = spec.dpl_weights_path(dpl_path.as_deref());
    let dpl = spec.dpl(dpl_path.as_deref())?;
    if let (Some(w), Some(recorded)) = (&dpl_path, &p.dpl_sha256)
        && w.is_file()
    {
        let now = sha256_file(w)?;
        if &now != recorded {
            notes.push(format!("{} changed since the bag was made (sha256 {recorded} then, {now} now)", w.display()));
        }
    }
    let mut planner = spec.planner(&config, learned.clone())?;
    let mut remade =
        scenario_provenance("rollout", &config, p.episodes, &policy_arg, &spec, &learned, dpl_path.as_deref())?;
    // The recording's DPL encoded every k-th windows message: so does the remake.
    remade.dpl_refresh_decisions = p.dpl_refresh_decisions;
    let refresh = p.dpl_refresh_decisions.unwrap_or(1);
    let writer = WriterOptions { custom_data: remade.to_custom_data(), ..Default::default() };
    crate::rollout::rollout_with(config, p.episodes, &mut planner, dpl.as_ref(), refresh, out, writer)
        .with_context(|| format!("remaking {}", golden.display()))?;
    Ok((spec.name(), notes))
}

fn compare(
    golden: &Path,
    p: &Provenance,
    remade: &Path,
    options: &RegressOptions,
    policy: String,
    notes: Vec<String>,
) -> anyhow::Result<GoldenReport> {
    let a = BagReader::open(golden)?;
    let b = BagReader::open(remade)?;
    let diff_options = DiffOptions {
        tolerances: options.tolerances.clone(),
        // A launch recording (synchronous mode) may hold re-published messages twice.
        drop_repeats: p.command == "launch",
        ..Default::default()
    };
    let diff = diff_bags(&a, &b, &diff_options)?;
    let config: SimConfig =
        socialdrive_params::from_yaml_str(&p.params, "custom_data socialdrive.params", "/simulator")?;
    Ok(GoldenReport {
        bag: golden.to_path_buf(),
        command: p.command.clone(),
        seed: p.seed,
        episodes: p.episodes,
        policy,
        notes,
        diff,
        outcomes_golden: outcomes(&a, config.policy_rate_hz)?,
        outcomes_remade: outcomes(&b, config.policy_rate_hz)?,
    })
}

/// Remakes the golden bag's scenario (in a temporary folder) and compares.
pub fn regress(golden: &Path, options: &RegressOptions) -> anyhow::Result<GoldenReport> {
    let bag = BagReader::open(golden).with_context(|| format!("opening the golden bag {}", golden.display()))?;
    let p = provenance_of(&bag)?;
    let tmp = tempfile::tempdir().context("creating a temporary folder")?;
    let out = tmp.path().join("remade");
    let (policy, notes) = remake(golden, &p, options, &out)?;
    compare(golden, &p, &out, options, policy, notes)
}

/// Re-records the golden bag after an intended change: remakes it beside the old one,
/// compares (the report says what changed), then puts the new bag in the old one's place.
pub fn update(golden: &Path, options: &RegressOptions) -> anyhow::Result<GoldenReport> {
    let bag = BagReader::open(golden).with_context(|| format!("opening the golden bag {}", golden.display()))?;
    let p = provenance_of(&bag)?;
    let parent = golden.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name =
        golden.file_name().with_context(|| format!("{}: a golden bag needs a directory name", golden.display()))?;
    let tmp = tempfile::Builder::new()
        .prefix(".regress-update-")
        .tempdir_in(parent)
        .with_context(|| format!("creating a temporary folder in {}", parent.display()))?;
    let out = tmp.path().join(name);
    let (policy, notes) = remake(golden, &p, options, &out)?;
    let report = compare(golden, &p, &out, options, policy, notes)?;
    let old = tmp.path().join("old");
    std::fs::rename(golden, &old).with_context(|| format!("moving {} aside", golden.display()))?;
    std::fs::rename(&out, golden).with_context(|| format!("moving the new bag to {}", golden.display()))?;
    Ok(report)
}

/// The table `regress` prints: per bag, its topic table, the episodes and the verdict.
pub fn format_report(r: &GoldenReport) -> String {
    let mut s = format!(
        "{}: {} of seed {} × {} episodes, remade with {}: {}\n",
        r.bag.display(),
        r.command,
        r.seed,
        r.episodes,
        r.policy,
        if r.passed() { "PASS" } else { "REGRESSION" }
    );
    for n in &r.notes {
        s.push_str(&format!("  note: {n}\n"));
    }
    for line in r.diff.to_string().lines() {
        s.push_str(&format!("  {line}\n"));
    }
    match r.outcome_difference() {
        None => s.push_str(&format!("  episode outcomes: {} the same\n", r.outcomes_golden.len())),
        Some(d) => s.push_str(&format!("  episode outcomes differ: {d}\n")),
    }
    s
}

/// JUnit XML: one test suite per golden bag, one test case per topic and one for the episode
/// outcomes; a difference is a failure whose message names the field and first message.
pub fn junit(reports: &[GoldenReport]) -> anyhow::Result<String> {
    let mut report = Report::new("socialdrive regress");
    for r in reports {
        let mut suite = TestSuite::new(r.bag.display().to_string());
        for t in &r.diff.topics {
            let status = if t.same() {
                TestCaseStatus::success()
            } else {
                let mut s = TestCaseStatus::non_success(NonSuccessKind::Failure);
                let message = if t.type_a != t.type_b {
                    format!("types differ: {} vs {}", t.type_a, t.type_b)
                } else {
                    t.first_difference.as_ref().map(|d| d.to_string()).unwrap_or_default()
                };
                s.set_message(message);
                s.set_type("regression");
                s
            };
            let mut case = TestCase::new(t.topic.clone(), status);
            case.set_classname(r.bag.display().to_string());
            suite.add_test_case(case);
        }
        let status = match r.outcome_difference() {
            None => TestCaseStatus::success(),
            Some(d) => {
                let mut s = TestCaseStatus::non_success(NonSuccessKind::Failure);
                s.set_message(d);
                s.set_type("regression");
                s
            }
        };
        let mut case = TestCase::new("episode outcomes", status);
        case.set_classname(r.bag.display().to_string());
        suite.add_test_case(case);
        report.add_test_suite(suite);
    }
    report.to_string().context("writing JUnit XML")
}
