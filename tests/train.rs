//! `socialdrive train` as a user runs it: a short run writes weights, state, metrics and curves;
//! a run stopped and resumed ends bit for bit where an uninterrupted one does; bad flags are
//! refused by name.

use std::path::Path;
use std::process::Command;

fn train(out: &Path, steps: u64, extra: &[&str]) -> std::process::Output {
    train_with_workers(out, steps, 1, extra)
}

fn train_with_workers(out: &Path, steps: u64, workers: u32, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(["train", "--algo", "pa-ppo", "--workers", &workers.to_string(), "--seed", "3"])
        .args(["--steps", &steps.to_string()])
        .args(["-t", "ppo.rollout_decisions:=150", "-t", "ppo.epochs:=2", "-o"])
        .arg(out)
        .args(extra)
        .env("RAYON_NUM_THREADS", "1")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the binary runs")
}

/// metrics.csv without the wall-time columns.
fn metrics(out: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> =
        (0..header.len()).filter(|&i| !header[i].starts_with("time/") && header[i] != "charts/SPS").collect();
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            keep.iter().map(|&i| f[i]).collect::<Vec<_>>().join(",")
        })
        .collect()
}

#[test]
fn a_resumed_run_equals_an_uninterrupted_one() {
    let dir = tempfile::tempdir().unwrap();
    let (whole, parts) = (dir.path().join("whole"), dir.path().join("parts"));
    let out = train(&whole, 300, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let first = train(&parts, 150, &[]);
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    // Without --resume the run directory is not overwritten.
    let again = train(&parts, 300, &[]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"), "{}", String::from_utf8_lossy(&again.stderr));
    let rest = train(&parts, 300, &["--resume"]);
    assert!(rest.status.success(), "{}", String::from_utf8_lossy(&rest.stderr));
    let load = |d: &Path| {
        socialdrive_planner::policy::PolicyFile::load(&d.join("policy.safetensors"), &candle_core::Device::Cpu).unwrap()
    };
    let (pa, pb) = (load(&whole), load(&parts));
    let values = |p: &socialdrive_planner::policy::PolicyFile| -> Vec<(String, Vec<u32>)> {
        p.net
            .vars
            .iter()
            .map(|(k, v)| {
                (
                    k.clone(),
                    v.as_tensor()
                        .flatten_all()
                        .unwrap()
                        .to_vec1::<f32>()
                        .unwrap()
                        .iter()
                        .map(|x| x.to_bits())
                        .collect(),
                )
            })
            .collect()
    };
    let (a, b) = (values(&pa), values(&pb));
    assert_eq!((pa.version, &pa.net.config), (pb.version, &pb.net.config));
    let (ma, mb) = (metrics(&whole), metrics(&parts));
    assert_eq!(ma.len(), 2, "two updates of 150 decisions");
    assert_eq!(ma, mb);
    assert!(a == b, "the weights after the resumed run equal the uninterrupted run's, bit for bit");
    for f in ["trainer_state.bin", "curves.png", "run.json"] {
        assert!(whole.join(f).is_file(), "{f}");
    }
    let policy =
        socialdrive_planner::policy::PolicyFile::load(&whole.join("policy.safetensors"), &candle_core::Device::Cpu)
            .unwrap();
    assert_eq!(policy.version, 2);
    assert_eq!(policy.net.config.priors, socialdrive_planner::policy::PriorsKind::Latent);
    // The training changed the weights: version 0 (the seed's initialisation) differs.
    let init = socialdrive_planner::policy::PolicyNet::init(&policy.net.config, 3, &candle_core::Device::Cpu).unwrap();
    let w = |n: &socialdrive_planner::policy::PolicyNet| {
        n.vars["pi.out.weight"].as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap()
    };
    assert_ne!(w(&init), w(&policy.net));
}

/// SIGKILL at an arbitrary moment of a run: the weights on disk are a complete earlier version
/// a planner can load, and `--resume` ends bit for bit where an uninterrupted run does.
#[test]
fn a_run_killed_mid_way_leaves_loadable_weights_and_resumes_to_the_same_end() {
    use socialdrive_planner::policy::PolicyFile;
    let dir = tempfile::tempdir().unwrap();
    let (whole, killed) = (dir.path().join("whole"), dir.path().join("killed"));
    let steps = 900u64;
    let out = train(&whole, steps, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mut child = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(["train", "--algo", "pa-ppo", "--workers", "1", "--seed", "3", "--steps", &steps.to_string()])
        .args(["-t", "ppo.rollout_decisions:=150", "-t", "ppo.epochs:=2", "-o"])
        .arg(&killed)
        .env("RAYON_NUM_THREADS", "1")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let policy = killed.join("policy.safetensors");
    let started = std::time::Instant::now();
    // Kill once the second version is out, a few milliseconds into whatever comes next.
    loop {
        assert!(started.elapsed() < std::time::Duration::from_secs(300), "no second version");
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be killed");
        if PolicyFile::load(&policy, &candle_core::Device::Cpu).is_ok_and(|p| p.version >= 2) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    std::thread::sleep(std::time::Duration::from_millis(150));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let left = PolicyFile::load(&policy, &candle_core::Device::Cpu).expect("the weights on disk load after SIGKILL");
    assert!((2..6).contains(&left.version), "an earlier complete version: v{}", left.version);
    let rest = train(&killed, steps, &["--resume"]);
    assert!(rest.status.success(), "{}", String::from_utf8_lossy(&rest.stderr));
    let (a, b) = (
        PolicyFile::load(&whole.join("policy.safetensors"), &candle_core::Device::Cpu).unwrap(),
        PolicyFile::load(&policy, &candle_core::Device::Cpu).unwrap(),
    );
    assert_eq!(a.version, b.version);
    assert_eq!(
        std::fs::read(whole.join("policy.safetensors")).unwrap(),
        std::fs::read(&policy).unwrap(),
        "the resumed run's weights equal the uninterrupted run's, byte for byte"
    );
    assert_eq!(metrics(&whole), metrics(&killed));
}

#[test]
fn bad_train_flags_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for (args, needle) in [
        (&["--phi", "2"][..], "--phi 2"),
        (&["-t", "ppo.epochs:=0"][..], "ppo.epochs"),
        (&["-t", "nonsense"][..], "nonsense"),
        (&["--priors", "magic"][..], "--priors `magic`"),
        (&["-t", "safety.cost_budget:=-0.1"][..], "safety.cost_budget"),
        (&["-t", "safety.multiplier_lr:=0"][..], "safety.multiplier_lr"),
        (&["--advisor", "sometimes"][..], "none, input, imitation"),
        (&["--shield-teacher", "--shield-handover", "1.5"][..], "--shield-handover 1.5"),
        (&["--shield-teacher", "-t", "ppo.shield_coef:=-1"][..], "ppo.shield_coef"),
        (&["--shield-teacher", "--shield-reaction=-1"][..], "--shield-reaction -1: must be ≥ 0"),
        (&["--shield-reaction", "1"][..], "--shield-reaction: with --shield or --shield-teacher"),
    ] {
        let out = train(&dir.path().join("x"), 100, args);
        assert!(!out.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    // More workers than the episode seeds have room for.
    let out = Command::new(env!("CARGO_BIN_EXE_socialdrive"))
        .args(["train", "--workers", "65", "--steps", "100", "-o"])
        .arg(dir.path().join("y"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--workers 65"), "{err}");
}

#[test]
fn a_resumed_run_with_other_safety_settings_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = train(dir.path(), 150, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let again = train(dir.path(), 300, &["--resume", "-t", "safety.cost_budget:=0.1"]);
    assert!(!again.status.success());
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("safety settings differ") && err.contains("cost_budget: 0.1"), "{err}");
    // The trained weights say which reward, φ included, they were trained for.
    let policy = socialdrive_planner::policy::PolicyFile::load(
        &dir.path().join("policy.safetensors"),
        &candle_core::Device::Cpu,
    )
    .unwrap();
    let reward = policy.reward.expect("the reward is stored");
    assert_eq!(reward.phi, std::f64::consts::PI / 12.0);
    assert_eq!(reward.collision_reward, socialdrive_sim::reward::RewardConfig::default().collision_reward);
    // Without the advisor (the default) the policy reads no advice and has its own critic.
    assert!(!policy.net.config.advisor && policy.net.config.separate_critic);
}

#[test]
fn after_the_handover_every_second_worker_drives_with_the_shield_head_alone() {
    use socialdrive_planner::policy::PolicyFile;
    use socialdrive_trainer::{TransitionConfig, read_bag};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args = ["--shield-teacher", "--shield-handover", "0", "--conflict-features", "--keep-bags", "1"];
    let run = train_with_workers(&out, 150, 2, &args);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let policy = PolicyFile::load(&out.join("policy.safetensors"), &candle_core::Device::Cpu).unwrap();
    assert!(policy.net.config.learned_shield && !policy.net.config.shield, "the file drives with its head alone");
    let sim = socialdrive_sim::SimConfig::default();
    let labelled = TransitionConfig {
        shield_labels: Some(socialdrive_planner::LearnedConfig::default().shield),
        ..TransitionConfig::for_scenario(sim.reward.phi, &policy.net.config, 1e-9, &sim)
    };
    // Decisions whose recorded mask is not the shield's choice on the same states.
    let disagreements = |worker: u32| {
        let bag = read_bag(&out.join("bags").join(format!("u00000_w{worker}")), &labelled).unwrap();
        let t: Vec<_> = bag.episodes.iter().flat_map(|e| &e.transitions).collect();
        assert!(!t.is_empty());
        t.iter().filter(|t| t.shield_open != Some(t.input.allowed.unwrap_or([true; 3]))).count()
    };
    assert_eq!(disagreements(0), 0, "worker 0 drives behind the shield");
    assert!(disagreements(1) > 0, "worker 1 drives with the untrained head, which closes otherwise");
}
