//! `socialdrive bench planner`: the cost of one decision with 15 observed vehicles, one thread:
//! the policy forward alone, and DPL encoding of the 15 windows plus the policy.

use candle_core::Device;
use serde::Serialize;
use socialdrive_dpl::DplEncoder;
use socialdrive_msgs::msg::DrivingPriorArray;
use socialdrive_planner::policy::{
    AvSelf, PolicyBatch, PolicyConfig, PolicyNet, Priors, build_input, observation_from_states,
};
use socialdrive_sim::{NoAv, SimConfig, Simulator, convert};
use std::time::Instant;

#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    pub what: String,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub goal_p50_ms: f64,
    pub met: bool,
    pub iterations: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct PlannerBench {
    pub observed_vehicles: usize,
    pub rayon_threads: Option<String>,
    pub timings: Vec<Timing>,
}

fn time(what: &str, goal: f64, iterations: usize, mut f: impl FnMut()) -> Timing {
    for _ in 0..iterations.min(50) {
        f();
    }
    let ms: Vec<f64> = (0..iterations)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    let q = |q: f64| socialdrive_sim::stats::quantile(&ms, q).unwrap_or(f64::NAN);
    let p50 = q(0.5);
    Timing { what: what.into(), p50_ms: p50, p99_ms: q(0.99), goal_p50_ms: goal, met: p50 <= goal, iterations }
}

/// Runs the benchmark with the DPL encoder `dpl` and a freshly initialised paper-size policy.
pub fn bench_planner(dpl: &DplEncoder, iterations: usize) -> anyhow::Result<PlannerBench> {
    // A scene with 14 HVs in view: dense traffic, after warm-up, AV present.
    let mut sim_config = SimConfig::default();
    sim_config.traffic = sim_config.traffic.scaled(4.0);
    sim_config.observation.range = 1000.0;
    let mut seed = 0;
    let (states, traj) = loop {
        let mut sim = Simulator::new(SimConfig { seed, ..sim_config.clone() })?;
        for _ in 0..30 {
            sim.advance(&mut NoAv);
        }
        let hvs = sim.vehicles().len().saturating_sub(1);
        if hvs >= 14 && sim.av().is_some() {
            let stamp = convert::time_from_secs(sim.time());
            break (convert::vehicle_states(&sim, stamp.clone()), convert::hv_trajectories(&sim, stamp));
        }
        seed += 1;
        anyhow::ensure!(seed < 200, "no scene with 14 HVs found");
    };
    let mut traj15 = traj.clone();
    traj15.trajectories.truncate(15);
    let config = PolicyConfig { latent_size: dpl.model().config.latent_size, ..Default::default() };
    let net = PolicyNet::init(&config, 0, &Device::Cpu)?;
    let obs = observation_from_states(&sim_config.observation, &states).expect("the scene has an AV");
    let observed = obs.ids.iter().skip(1).flatten().count();
    let latents: DrivingPriorArray = dpl.latents(&traj15)?;
    let priors = Priors::from_messages(Some(&latents), None);
    let forward = time("policy forward (attention, latent priors), batch 1", 0.1, iterations, || {
        let input = build_input(&config, &obs, &priors, &AvSelf { set_speed: 9.0, advice: None });
        let batch = PolicyBatch::new(&config, &[&input], &Device::Cpu).expect("batch");
        let out = net.forward(&batch).expect("forward");
        let _ = out.logits.to_vec2::<f32>().expect("logits");
    });
    // A whole decision as the planner takes it: latents, the advisor's plan, the policy.
    let mut advisor = socialdrive_planner::RuleBasedPlanner::new(&sim_config);
    let full = time("DPL encoding of 15 windows + advisor + policy forward", 2.0, iterations, || {
        let latents = dpl.latents(&traj15).expect("latents");
        let priors = Priors::from_messages(Some(&latents), None);
        let advice = socialdrive_planner::learned::advise(&mut advisor, &states, 0.2);
        let input = build_input(&config, &obs, &priors, &AvSelf { set_speed: 9.0, advice });
        let batch = PolicyBatch::new(&config, &[&input], &Device::Cpu).expect("batch");
        let _ = net.forward(&batch).expect("forward").logits.to_vec2::<f32>().expect("logits");
    });
    Ok(PlannerBench {
        observed_vehicles: observed,
        rayon_threads: std::env::var("RAYON_NUM_THREADS").ok(),
        timings: vec![forward, full],
    })
}

pub fn format_table(b: &PlannerBench) -> String {
    let mut s = format!(
        "one decision, {} observed vehicles, RAYON_NUM_THREADS={}\n",
        b.observed_vehicles,
        b.rayon_threads.as_deref().unwrap_or("unset")
    );
    s += "what                                                  p50 [ms]  p99 [ms]  goal p50  met\n";
    for t in &b.timings {
        s += &format!(
            "{:<52}  {:>8.3}  {:>8.3}  {:>8.2}  {}\n",
            t.what,
            t.p50_ms,
            t.p99_ms,
            t.goal_p50_ms,
            if t.met { "yes" } else { "no" }
        );
    }
    s
}
