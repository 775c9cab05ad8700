//! What `deadend-eval`'s modes share: the methods by name, the learned policy, the
//! benchmark instances and the simulator under a robot's conditions.

use super::args::{ConditionArgs, InstanceArgs, PolicyArgs};
use crate::methods::Method;
use crate::methods::ftg::{FollowTheGap, FtgConfig};
use crate::methods::hybrid_astar::{HybridAStarMethod, HybridAStarMethodConfig};
use crate::methods::learned::{LearnedPolicy, checkpoint_folder, load_trained};
use crate::methods::onnx::{OnnxModel, OnnxPolicy};
use crate::methods::seed_replay::SeedReplay;
use crate::methods::teb::{TebMethod, TebMethodConfig};
use anyhow::{Context, bail};
use deadend_common::policy::PolicyWeights;
use deadend_common::sim::conditions::{PROFILES, RobotConditions};
use deadend_common::sim::env::EnvConfig;
use deadend_common::sim::observation::Variant;
use deadend_common::world::generator::BENCHMARK_PER_CELL;
use deadend_common::world::scenario::Scenario;
use deadend_planners::teb::TebGradient;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Every method `--method` takes (the last three for the tight tiers); `method_factory`
/// builds each.
pub const METHODS: [&str; 11] = [
    "sac",
    "onnx",
    "ftg",
    "ftg-goal",
    "hybrid-astar",
    "hybrid-astar-oracle",
    "teb",
    "seed-replay",
    "hybrid-astar-fine",
    "hybrid-astar-oracle-fine",
    "teb-fine",
];

/// Refuses a method name `METHODS` does not hold, naming them all.
pub fn check_methods(methods: &[String]) -> anyhow::Result<()> {
    if let Some(other) = methods.iter().find(|m| !METHODS.contains(&m.as_str())) {
        bail!(
            "unknown method {other:?}: use one of {}",
            METHODS.join(", ")
        );
    }
    Ok(())
}

/// The benchmark instances the flags name.
pub fn load_benchmark(a: &InstanceArgs) -> anyhow::Result<Vec<Scenario>> {
    let per_cell = a.per_cell.unwrap_or(BENCHMARK_PER_CELL);
    let scenarios: Vec<Scenario> = match (&a.benchmark, a.seed) {
        (Some(dir), _) => {
            let mut all = Vec::new();
            for f in deadend_common::world::world_cli::scenario_files(dir)? {
                let set = deadend_common::world::scenario_io::load(&f)
                    .with_context(|| format!("cannot load {}", f.display()))?;
                all.extend(
                    set.scenarios
                        .into_iter()
                        .filter(|s| crate::in_first_of_cell(s.index, per_cell)),
                );
            }
            all
        }
        (None, Some(seed)) => crate::benchmark_instances(seed, per_cell)?,
        (None, None) => bail!("name the instances: --benchmark DIR or --seed S"),
    };
    if scenarios.is_empty() {
        bail!("no benchmark instances to evaluate");
    }
    Ok(scenarios)
}

/// The policy under `--checkpoint` and the observation it was trained on; a pulled one
/// is kept under `out/checkpoint`.
pub fn sac_weights(a: &PolicyArgs, out: &Path) -> anyhow::Result<(PolicyWeights, Variant)> {
    let what = a
        .checkpoint
        .as_deref()
        .context("--method sac needs --checkpoint PATH|latest|best|step/N")?;
    let path = PathBuf::from(what);
    let folder = if path.exists() {
        checkpoint_folder(&path, a.pick)?
    } else {
        let endpoint = a.connect.as_ref().with_context(|| {
            format!("--checkpoint {what}: no such folder; to pull it from a learner give --connect tcp/HOST:PORT")
        })?;
        use deadend_common::net::transport::{
            Backend, Transport, TransportConfig, ZenohConfig, ZenohMode,
        };
        let t = Transport::open(&TransportConfig {
            backend: Backend::Zenoh,
            namespace: a.namespace.clone(),
            zenoh: ZenohConfig {
                mode: ZenohMode::Client,
                connect: vec![endpoint.clone()],
                ..Default::default()
            },
            ..Default::default()
        })?;
        let dest = out.join("checkpoint");
        deadend_common::net::checkpoint_store::pull(&t, what, &dest, Duration::from_secs(30))?
            .with_context(|| format!("the learner at {endpoint} has no checkpoint {what}"))?
    };
    let trained = load_trained(&folder)?;
    let (w, observation) = (trained.weights, trained.observation);
    tracing::info!(folder = %folder.display(), version = w.version, observation = observation.layout(), "policy loaded");
    Ok((w, observation))
}

/// The simulator under the conditions `--conditions` and the condition flags name
/// (today's without them): the profile or file first, each flag over it.
pub fn conditioned_env(a: &ConditionArgs) -> anyhow::Result<EnvConfig> {
    let mut c = match &a.conditions {
        None => RobotConditions::default(),
        Some(name) => conditions_named(name)?,
    };
    if let Some(sigma) = a.lidar_noise {
        c.lidar_noise = Some(sigma);
    }
    let set = |slot: &mut f64, v: Option<f64>| {
        if let Some(v) = v {
            *slot = v;
        }
    };
    set(&mut c.beam_dropout, a.beam_dropout);
    set(&mut c.odometry_drift, a.odometry_drift);
    set(&mut c.steering_slew, a.steering_slew);
    set(&mut c.accel_limit, a.accel_limit);
    set(&mut c.body_mismatch, a.body_mismatch);
    set(&mut c.lidar_mount_yaw_deg, a.lidar_mount_yaw);
    set(&mut c.lidar_mount_offset, a.lidar_mount_offset);
    set(&mut c.dt_jitter, a.dt_jitter);
    c.actuation_delay = a.actuation_delay.unwrap_or(c.actuation_delay);
    c.steering_lag = a.steering_lag.unwrap_or(c.steering_lag);
    c.validate().map_err(|e| {
        // `conditions.beam_dropout = 2: …` reads as the flag `--beam-dropout`.
        let (key, rest) = e
            .trim_start_matches("conditions.")
            .split_once(' ')
            .unwrap_or((&e, ""));
        let flag = key.trim_end_matches("_deg").replace('_', "-");
        anyhow::anyhow!("--{flag} {rest}")
    })?;
    Ok(crate::evaluation_env(Variant::default(), c))
}

/// The conditions `--conditions NAME` names: a profile, else a file of them.
pub fn conditions_named(name: &str) -> anyhow::Result<RobotConditions> {
    let c = match RobotConditions::profile(name) {
        Some(p) => p,
        None => read_conditions(Path::new(name)).with_context(|| {
            format!(
                "--conditions {name}: not a profile ({}) nor a readable conditions file",
                PROFILES.join(", ")
            )
        })?,
    };
    c.validate()
        .map_err(|e| anyhow::anyhow!("--conditions {name}: {e}"))?;
    if c.randomise {
        bail!(
            "--conditions {name}: randomise is for training; an evaluation runs fixed conditions"
        );
    }
    Ok(c)
}

/// Conditions from a TOML file with the keys of [`RobotConditions`].
fn read_conditions(path: &Path) -> anyhow::Result<RobotConditions> {
    Ok(deadend_common::config::file::load(Some(path))?)
}

/// Builds one instance of a method for each worker.
pub type MethodFactory = Box<dyn Fn() -> Box<dyn Method> + Sync>;

/// The model under `--onnx`, for `--method onnx`.
pub fn onnx_model(a: &PolicyArgs) -> anyhow::Result<OnnxModel> {
    let path = a
        .onnx
        .as_deref()
        .context("--method onnx needs --onnx FILE (written by `deadend-eval onnx`)")?;
    let model = OnnxModel::load(path)?;
    tracing::info!(file = %path.display(), version = model.card.policy_version, observation = model.observation.layout(), "ONNX model loaded");
    Ok(model)
}

/// The learned policies a run can hold: the checkpoint's (`sac`) and an ONNX file's.
#[derive(Debug, Clone, Copy, Default)]
pub struct Learned<'a> {
    pub weights: Option<&'a PolicyWeights>,
    pub onnx: Option<&'a OnnxModel>,
}

/// The factory of method `m` (a name `--method` takes) in environment `cfg`; `sac`
/// needs `learned.weights`, `onnx` needs `learned.onnx`.
pub fn method_factory(
    m: &str,
    cfg: &EnvConfig,
    learned: Learned<'_>,
    teb_gradient: TebGradient,
) -> MethodFactory {
    let weights = learned.weights;
    match m {
        "onnx" => {
            let model = learned.onnx.expect("the ONNX model is loaded first");
            let policy = OnnxPolicy::new(model);
            Box::new(move || Box::new(policy.clone()) as Box<dyn Method>)
        }
        "sac" => {
            let w = weights.expect("sac's weights are loaded first").clone();
            Box::new(move || {
                Box::new(LearnedPolicy::new(w.clone()).expect("validated weights"))
                    as Box<dyn Method>
            })
        }
        "ftg" => Box::new(|| Box::new(FollowTheGap::new(FtgConfig::default()))),
        "ftg-goal" => Box::new(|| {
            Box::new(FollowTheGap::new(FtgConfig {
                goal_aware: true,
                ..FtgConfig::default()
            }))
        }),
        "hybrid-astar"
        | "hybrid-astar-oracle"
        | "hybrid-astar-fine"
        | "hybrid-astar-oracle-fine" => {
            let defaults = HybridAStarMethodConfig::default();
            let hcfg = HybridAStarMethodConfig {
                oracle_map: m.starts_with("hybrid-astar-oracle"),
                search: if m.ends_with("-fine") {
                    fine_hybrid_astar(defaults.search, &cfg.robot)
                } else {
                    defaults.search
                },
                ..defaults
            };
            let (robot, lidar) = (cfg.robot, cfg.lidar);
            Box::new(move || Box::new(HybridAStarMethod::new(hcfg, robot, lidar)))
        }
        "teb" | "teb-fine" => {
            let mut tcfg = TebMethodConfig::default();
            tcfg.teb.gradient = teb_gradient;
            if m == "teb-fine" {
                // The tight tiers leave 2–4 cm a side: no extra clearance kept.
                tcfg.teb.min_obstacle_dist = 0.0;
                tcfg.teb.penalty_epsilon = 0.005;
            }
            let (robot, lidar) = (cfg.robot, cfg.lidar);
            Box::new(move || Box::new(TebMethod::new(tcfg, robot, lidar)))
        }
        "seed-replay" => Box::new(|| Box::new(SeedReplay::default())),
        other => unreachable!("--method {other:?} is checked against METHODS first"),
    }
}

/// Hybrid A* for the tight tiers (`-fine`): its default 0.05 m cells and 0.02 m
/// footprint margin take up to 0.045 m of a side, more than tight's 0.04 and extreme's
/// 0.02 leave; half the cell, no margin, and the 2-D heuristic's clearance and the
/// expansion budget scaled to match.
fn fine_hybrid_astar(
    search: deadend_planners::hybrid_astar::HybridAStarConfig,
    robot: &deadend_common::sim::kinematics::RobotSpec,
) -> deadend_planners::hybrid_astar::HybridAStarConfig {
    let resolution = 0.025;
    deadend_planners::hybrid_astar::HybridAStarConfig {
        resolution,
        footprint_margin: 0.0,
        // The robot's half width less half a cell diagonal (0.122 m for the JetAcker).
        heuristic_clearance: robot.width / 2.0 - resolution * std::f64::consts::FRAC_1_SQRT_2,
        max_expansions: 4 * search.max_expansions,
        ..search
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_robot_profile_file_is_the_built_in_profile() {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/conditions/robot.toml");
        assert_eq!(
            conditions_named(file.to_str().unwrap()).unwrap(),
            RobotConditions::robot()
        );
        assert!(conditions_named("ideal").unwrap().is_ideal());
    }

    #[test]
    fn bad_conditions_are_refused_by_name() {
        let dir = tempfile::tempdir().unwrap();
        let bad = |text: &str| {
            let f = dir.path().join("c.toml");
            std::fs::write(&f, text).unwrap();
            format!("{:#}", conditions_named(f.to_str().unwrap()).unwrap_err())
        };
        assert!(bad("steering_slew = -2.0\n").contains("steering_slew"));
        assert!(bad("servo_speed = 2.0\n").contains("servo_speed"));
        assert!(bad("randomise = true\n").contains("randomise is for training"));
        let e = format!("{:#}", conditions_named("no-such-profile").unwrap_err());
        assert!(e.contains("ideal, robot"), "{e}");
        // A flag over a profile: the flag wins, the rest stay the profile's.
        let args = ConditionArgs {
            conditions: Some("robot".into()),
            lidar_noise: None,
            beam_dropout: None,
            odometry_drift: None,
            actuation_delay: Some(0),
            steering_slew: None,
            steering_lag: None,
            accel_limit: None,
            body_mismatch: None,
            lidar_mount_yaw: None,
            lidar_mount_offset: None,
            dt_jitter: None,
        };
        let cfg = conditioned_env(&args).unwrap();
        assert_eq!(cfg.conditions.actuation_delay, 0);
        assert_eq!(cfg.conditions.steering_lag, 1);
        assert_eq!(cfg.lidar.noise_std, 0.02, "the profile's σ is the LiDAR's");
        assert_eq!(cfg.conditions.lidar_noise, None);
    }
}
