//! The evaluator: every method on every benchmark instance, in parallel across cores,
//! under the same simulator, sensing and limits (LiDAR, odometry, goal; actions in
//! [−1, 1]² at 10 Hz; at most 500 steps), with the planning time of every step
//! measured. One trial per (method, instance); the tables are in [`report`].
//!
//! The methods it runs are in [`methods`] (the learned policy, with no libtorch:
//! `deadend_common::policy`; the classical planners, built on `deadend_planners`); the
//! `deadend-eval` command line is [`cli`]. The fleet's evaluator role is `deadend-eval
//! watch` ([`watch`]).
//!
//! Features (both default): `net` (checkpoint pulls over zenoh, the watcher, the final
//! selection, the command line) and `onnx` (ONNX models run by tract; without it,
//! `--method onnx` and `deadend-eval onnx` refuse with the build named, as in the main
//! job's build). Without both the crate is the trial loop, the methods, the reports and
//! the sweeps: what the Python package's `deadend.benchmark` links.

#![forbid(unsafe_code)]

#[cfg(feature = "net")]
pub mod cli;

pub mod failures;
pub mod methods;
pub mod report;
#[cfg(feature = "net")]
pub mod select;
pub mod stats;
pub mod sweep;
pub mod sweep_condition;
pub mod sweep_merge;
pub mod sweep_report;
#[cfg(feature = "net")]
pub mod watch;

use crate::methods::{Method, Sensing, relative_point, relative_pose};
use deadend_common::sim::conditions::RobotConditions;
use deadend_common::sim::env::{DeadEndEnv, EnvConfig};
use deadend_common::sim::observation::Variant;
use deadend_common::world::generator::{
    BENCHMARK_GENERATIONS, BENCHMARK_PER_CELL, GeneratorConfig, GeneratorError, benchmark_specs,
    generate_all,
};
use deadend_common::world::scenario::Scenario;
use rayon::prelude::*;
use serde::{Deserialize, Deserializer, Serialize};
use std::time::Instant;

/// How one method did on one instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    pub method: String,
    pub scenario: String,
    pub generation: u32,
    pub tier: String,
    pub realization: String,
    pub style: String,
    pub exit: String,
    pub success: bool,
    pub crashed: bool,
    pub truncated: bool,
    pub steps: u32,
    pub collisions: u32,
    pub episode_return: f64,
    /// Mean and largest time the method took to choose an action, ms.
    #[serde(deserialize_with = "null_as_nan")]
    pub planning_ms_mean: f64,
    #[serde(deserialize_with = "null_as_nan")]
    pub planning_ms_max: f64,
}

/// serde_json writes a NaN as null; read it back as one.
fn null_as_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Whether an instance is among the first `per_cell` of its tier × realization cell of
/// [`BENCHMARK_PER_CELL`] in its generation (from its index within the generation).
pub fn in_first_of_cell(index: u64, per_cell: usize) -> bool {
    ((index & 0xFFFF_FFFF) as usize) % BENCHMARK_PER_CELL < per_cell
}

/// The benchmark's instances for master seed `seed`, as `deadend-world benchmark --seed`
/// generates them: every generation, the first `per_cell` of each cell (30: all 900).
pub fn benchmark_instances(seed: u64, per_cell: usize) -> Result<Vec<Scenario>, GeneratorError> {
    let specs: Vec<_> = (0..BENCHMARK_GENERATIONS)
        .flat_map(|g| benchmark_specs(seed, g))
        .filter(|s| in_first_of_cell(s.index, per_cell))
        .collect();
    generate_all(&specs, &GeneratorConfig::default())
}

/// The simulator every method is evaluated in under `conditions`, fed `observation`:
/// the default settings, with the conditions' LiDAR σ made the LiDAR's own, so that
/// every method and the sweep see one value.
pub fn evaluation_env(observation: Variant, mut conditions: RobotConditions) -> EnvConfig {
    let mut cfg = EnvConfig {
        observation,
        ..EnvConfig::default()
    };
    if let Some(sigma) = conditions.lidar_noise.take() {
        cfg.lidar.noise_std = sigma;
    }
    cfg.conditions = conditions;
    cfg
}

/// The benchmark generation of an instance (the high 32 bits of its index).
pub fn generation_of(s: &Scenario) -> u32 {
    (s.index >> 32) as u32
}

/// Runs one episode of `method` on `scenario`. The LiDAR noise is seeded from the
/// instance index, so every method sees the same noise on the same instance.
pub fn run_trial(
    name: &str,
    method: &mut dyn Method,
    scenario: &Scenario,
    cfg: &EnvConfig,
) -> Trial {
    run_trial_traced(name, method, scenario, cfg, &mut |_| {})
}

/// One step of an episode as a trace sees it.
pub struct TracedStep<'a> {
    /// Steps done, from 1.
    pub step: u32,
    /// The scan the action was chosen on, and the pose it was taken at.
    pub ranges_before: &'a [f32],
    pub pose_before: deadend_common::Pose,
    pub action: [f32; 2],
    pub reward: f64,
    /// The pose after the step, and whether its move was blocked.
    pub pose: deadend_common::Pose,
    pub collided: bool,
}

/// [`run_trial`], calling `trace` after every step (what a drawing or a recording of
/// the episode needs).
pub fn run_trial_traced(
    name: &str,
    method: &mut dyn Method,
    scenario: &Scenario,
    cfg: &EnvConfig,
    trace: &mut dyn FnMut(&TracedStep),
) -> Trial {
    let mut env = DeadEndEnv::from_scenario(scenario, *cfg);
    let mut obs = env.reset(scenario.index ^ 0x5EED);
    method.reset(scenario);
    let start = scenario.start;
    let goal = relative_point(&start, scenario.goal);
    let (mut planning, mut planning_max) = (0.0f64, 0.0f64);
    let mut ret = 0.0;
    let mut step = 0u32;
    loop {
        // What odometry measures: the true pose unless the conditions make it drift.
        let odom = relative_pose(&start, &env.odometry());
        let t0 = Instant::now();
        let action = method.act(&Sensing {
            ranges: env.ranges(),
            odom,
            goal,
            obs: &obs,
            step,
        });
        let dt = t0.elapsed().as_secs_f64() * 1e3;
        planning += dt;
        planning_max = planning_max.max(dt);
        let (pose_before, ranges_before) = (env.pose(), env.ranges().to_vec());
        let r = env.step(action);
        trace(&TracedStep {
            step: step + 1,
            ranges_before: &ranges_before,
            pose_before,
            action,
            reward: r.reward,
            pose: r.info.pose,
            collided: r.info.collided,
        });
        ret += r.reward;
        step += 1;
        obs = r.obs;
        if r.terminated || r.truncated {
            return Trial {
                method: name.into(),
                scenario: scenario.id.clone(),
                generation: generation_of(scenario),
                tier: scenario.tier.name().into(),
                realization: scenario.realization.name().into(),
                style: scenario.style.name().into(),
                exit: scenario.exit_direction.name().into(),
                success: r.info.reached_goal,
                crashed: r.info.crashed,
                truncated: r.truncated,
                steps: r.info.steps,
                collisions: r.info.collisions,
                episode_return: ret,
                planning_ms_mean: planning / step as f64,
                planning_ms_max: planning_max,
            };
        }
    }
}

/// Runs `make()`'s method on every scenario, in parallel (one method instance per
/// worker task); `progress` is called after each trial. Order follows `scenarios`.
pub fn run_all(
    name: &str,
    make: &(dyn Fn() -> Box<dyn Method> + Sync),
    scenarios: &[Scenario],
    cfg: &EnvConfig,
    progress: &(dyn Fn() + Sync),
) -> Vec<Trial> {
    scenarios
        .par_iter()
        .map_init(make, |m, s| {
            let t = run_trial(name, m.as_mut(), s, cfg);
            progress();
            t
        })
        .collect()
}

/// [`run_all`] that gives up once `stop` is set: a trial under way finishes (at most
/// 500 steps), no new one starts, and the result is `None`. A process told to stop in
/// the middle of scoring exits within a trial's time, not the whole slice's.
pub fn run_all_until(
    name: &str,
    make: &(dyn Fn() -> Box<dyn Method> + Sync),
    scenarios: &[Scenario],
    cfg: &EnvConfig,
    stop: &std::sync::atomic::AtomicBool,
) -> Option<Vec<Trial>> {
    use std::sync::atomic::Ordering;
    scenarios
        .par_iter()
        .map_init(make, |m, s| {
            (!stop.load(Ordering::Relaxed)).then(|| run_trial(name, m.as_mut(), s, cfg))
        })
        .collect()
}
