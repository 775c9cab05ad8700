//! The `deadend-eval` command line.

use crate::eval::sweep::Condition;
use crate::eval::{self, Trial, report};
use crate::methods::Method;
use crate::methods::ftg::{FollowTheGap, FtgConfig};
use crate::methods::hybrid_astar::{HybridAStarMethod, HybridAStarMethodConfig};
use crate::methods::learned::{
    LearnedPolicy, Pick, checkpoint_folder, load_policy, trained_observation,
};
use crate::methods::seed_replay::SeedReplay;
use crate::methods::teb::{TebMethod, TebMethodConfig};
use crate::planning::teb::TebGradient;
use anyhow::{Context, bail};
use clap::Parser;
use deadend_common::config::evaluator::WatchSettings;
use deadend_common::net::lifecycle::{self, EvaluatorEvent, EvaluatorReady, EvaluatorStopped};
use deadend_common::policy::PolicyWeights;
use deadend_common::sim::conditions::RobotConditions;
use deadend_common::sim::env::EnvConfig;
use deadend_common::sim::observation::Variant;
use deadend_common::world::generator::{
    BENCHMARK_GENERATIONS, BENCHMARK_PER_CELL, GeneratorConfig, benchmark_specs, generate_all,
};
use deadend_common::world::scenario::{Scenario, Tier};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Evaluates methods on the held-out dead-end benchmark (5 generations × 180
/// instances) and writes every trial (JSON, CSV) and the paper's table with breakdowns
/// (Markdown). Every method acts in the same simulator with the same sensing (LiDAR,
/// odometry, goal) and limits (actions in [−1, 1]² at 10 Hz, at most 500 steps).
///
/// Watch mode (`--watch DIR` or `--config FILE`) is the fleet's long-lived evaluator;
/// its settings are a `WatchSettings` file with the flags marked "watch mode" over it.
#[derive(Debug, Parser, serde::Serialize)]
#[command(name = "deadend-eval", version)]
pub struct Cli {
    /// Watch mode: TOML file with a `WatchSettings` (docs/eval.md); the watch-mode flags
    /// override it.
    #[arg(long)]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    /// Methods, comma-separated or repeated: sac, ftg (the paper's), ftg-goal (ours:
    /// steers at the goal when it is visible), hybrid-astar (grid from the scans),
    /// hybrid-astar-oracle (given the true obstacles), teb (timed elastic band on a
    /// grid-search global path), seed-replay; for the tight tiers of the sweep
    /// benchmark, hybrid-astar-fine and hybrid-astar-oracle-fine (0.025 m cells, no
    /// footprint margin) and teb-fine (no extra obstacle distance).
    #[arg(long, value_delimiter = ',', required_unless_present_any = ["watch", "config", "select", "rank", "sweep_merge"])]
    #[serde(skip)]
    pub method: Vec<String>,
    /// For `sac`: a checkpoint folder (or a folder of step-N checkpoints: see
    /// `--pick`), or `latest`, `best`, `step/N` pulled from the learner's zenoh
    /// queryable at `--connect`.
    #[arg(long)]
    #[serde(skip)]
    pub checkpoint: Option<String>,
    /// For a folder of step-N checkpoints: `auto` (the best by the evaluator's
    /// validation score when any is scored, else the newest), `best` or `latest`.
    #[arg(long, value_enum, default_value_t = Pick::Auto)]
    #[serde(skip)]
    pub pick: Pick,
    /// zenoh endpoint of the learner's checkpoint queryable, e.g. tcp/127.0.0.1:7448.
    #[arg(long)]
    #[serde(skip)]
    pub connect: Option<String>,
    /// Topic prefix of the learner's run (for zenoh pulls).
    #[arg(long, default_value = "deadend")]
    #[serde(skip)]
    pub namespace: String,
    /// A benchmark folder written by `deadend-world benchmark`.
    #[arg(long, conflicts_with = "seed")]
    #[serde(skip)]
    pub benchmark: Option<PathBuf>,
    /// Generate the benchmark from this seed instead (same instances as
    /// `deadend-world benchmark --seed S`).
    #[arg(long)]
    #[serde(skip)]
    pub seed: Option<u64>,
    /// Output folder: trials.json, trials.csv, report.md (required but in watch,
    /// select and rank mode; rank mode writes ranking.json and ranking.md there when
    /// given).
    #[arg(long, required_unless_present_any = ["watch", "config", "select", "rank"])]
    pub out: Option<PathBuf>,
    /// Print the paper's Table 1 beside ours.
    #[arg(long)]
    #[serde(skip)]
    pub compare_paper: bool,
    /// Worker threads (default: one per core; watch mode: 1).
    #[arg(long)]
    pub threads: Option<usize>,
    /// TEB's gradient: analytic-edges (the default: the edge terms written out, the
    /// obstacle terms by central differences), central-differences (every term; the
    /// default before 2026-12-21, 5.0× slower) or analytic (every term written out;
    /// fastest, stuck more often): README "TEB's speed".
    #[arg(long, value_enum, default_value = "analytic-edges")]
    #[serde(skip)]
    pub teb_gradient: TebGradient,
    /// No progress bar.
    #[arg(long)]
    #[serde(skip)]
    pub no_progress: bool,
    /// Long-lived mode: watch this learner checkpoint folder, evaluate each new
    /// checkpoint on the validation slice, write its success rate into its meta.json
    /// as eval_score (the learner keeps the best) and export it on /metrics.
    #[arg(long)]
    #[serde(rename = "dir")]
    pub watch: Option<PathBuf>,
    /// Watch mode: master seed of the validation slice (training stream, never the
    /// benchmark's; default 7777).
    #[arg(long)]
    pub validation_seed: Option<u64>,
    /// Evaluate only N instances of each tier × realization cell of each generation
    /// (of 30; styles and exits stay balanced): a quick slice.
    #[arg(long)]
    #[serde(skip)]
    pub per_cell: Option<usize>,
    /// Draw the first N failed trials of each method as SVG into OUT/failures/ (the
    /// instance, the path driven, the collisions), for the report (0: none).
    #[arg(long, default_value_t = 0)]
    #[serde(skip)]
    pub draw_failures: usize,
    /// Record the trials (`all` or `failures`) as MCAP into OUT/episodes/, in the
    /// actors' layout (Foxglove opens them; `deadend-world render` draws them).
    #[arg(long, value_enum)]
    #[serde(skip)]
    pub record: Option<eval::failures::RecordWhich>,
    /// A real robot's conditions (never the default benchmark's): LiDAR range noise σ,
    /// m, instead of the simulator's 0.01.
    #[arg(long)]
    #[serde(skip)]
    pub lidar_noise: Option<f64>,
    /// Probability that a LiDAR beam returns nothing in a scan (default 0).
    #[arg(long, default_value_t = 0.0)]
    #[serde(skip)]
    pub beam_dropout: f64,
    /// Odometry error per metre travelled, as a fraction, on the pose every method is
    /// given, the oracle map's planner included (default 0; 0.01 = 1 %).
    #[arg(long, default_value_t = 0.0)]
    #[serde(skip)]
    pub odometry_drift: f64,
    /// Control periods between a command and its effect (default 0).
    #[arg(long, default_value_t = 0)]
    #[serde(skip)]
    pub actuation_delay: u32,
    /// Sweep a real robot's conditions one at a time (all four when none is named:
    /// lidar-noise 0.01/0.02/0.03/0.05 m, beam-dropout 0/5/20 %, odometry-drift
    /// 0/1/3 %, actuation-delay 0/1/2/3 steps), every `--method` on the same instances
    /// (`--per-cell 10`: 300), the other conditions as their flags set them; or
    /// `clearance`: each tier of the sweep benchmark (`deadend-world benchmark
    /// --sweep`) on its own, easy 0.13 m per side to extreme 0.02 m. Writes sweep.md,
    /// sweep.csv, sweep-trials.json and a PNG per condition into `--out`.
    #[arg(long, value_enum, value_delimiter = ',', num_args = 0..)]
    #[serde(skip)]
    pub sweep_conditions: Option<Vec<Condition>>,
    /// Merge sweeps instead of running one: each `sweep-trials.json` (or the folder
    /// holding it), in order, a later sweep's points (condition, value, method)
    /// replacing an earlier one's, so that one method can be run again alone.
    /// `PATH@sac=sac-tight` renames a sweep's methods first (comma-separated
    /// `FROM=TO`). Writes sweep.md, sweep.csv, sweep-trials.json and the plots into
    /// `--out`.
    #[arg(long, num_args = 1.., conflicts_with_all = ["watch", "config", "select", "method", "sweep_conditions"])]
    #[serde(skip)]
    pub sweep_merge: Vec<String>,
    /// Select mode, after a run: score the `--select-top` checkpoints of this folder
    /// with the best validation scores again on a larger slice of the training stream,
    /// record that as each one's `final_score` (which `--pick best` then follows) and
    /// print the table (docs/eval.md).
    #[arg(long, conflicts_with_all = ["watch", "config", "method", "checkpoint"])]
    #[serde(skip)]
    pub select: Option<PathBuf>,
    /// Select mode: how many checkpoints to score again.
    #[arg(long, default_value_t = eval::select::DEFAULT_TOP)]
    #[serde(skip)]
    pub select_top: usize,
    /// Select mode: instances in the selection slice (laid out like benchmark
    /// generations of 180).
    #[arg(long, default_value_t = eval::select::DEFAULT_INSTANCES)]
    #[serde(skip)]
    pub select_instances: usize,
    /// Select mode: master seed of the selection slice (training stream; not the
    /// watch mode's validation seed, so the slices differ).
    #[arg(long, default_value_t = eval::select::DEFAULT_SEED)]
    #[serde(skip)]
    pub select_seed: u64,
    /// Rank mode, across runs: score these checkpoints (each a checkpoint folder, such
    /// as each run's selection choice or an exported policy) on one more slice of the
    /// training stream, `--rank-instances` under `--rank-seed`, and print them best
    /// first (success, then fewer collisions, then fewer steps). Writes nothing into
    /// them (docs/eval.md).
    #[arg(long, num_args = 1.., conflicts_with_all = ["watch", "config", "method", "checkpoint", "select", "sweep_merge"])]
    #[serde(skip)]
    pub rank: Vec<PathBuf>,
    /// Rank mode: instances in the slice (laid out like benchmark generations of 180).
    #[arg(long, default_value_t = eval::select::RANK_INSTANCES)]
    #[serde(skip)]
    pub rank_instances: usize,
    /// Rank mode: master seed of the slice (training stream; neither the validation
    /// seed nor the selection's, on which the candidates were chosen).
    #[arg(long, default_value_t = eval::select::RANK_SEED)]
    #[serde(skip)]
    pub rank_seed: u64,
    /// Watch mode: instances in the validation slice, laid out like benchmark
    /// generations of 180 (default 900: large enough to tell checkpoints apart above
    /// 99 %).
    #[arg(long)]
    pub validation_instances: Option<usize>,
    /// Watch, select and rank modes: the slice covers every tier from easy through this one
    /// (default hard: the paper's three; extreme: all five, for a fleet whose
    /// curriculum goes on to it).
    #[arg(long, value_enum)]
    pub validation_last_tier: Option<Tier>,
    /// Watch mode: seconds between looks at the folder (default 5).
    #[arg(long)]
    #[serde(rename = "interval_s")]
    pub watch_interval: Option<f64>,
    /// Watch mode: address of /metrics (default 127.0.0.1, free port).
    #[arg(long)]
    pub metrics_addr: Option<String>,
}

fn select(cli: &Cli, dir: &std::path::Path) -> anyhow::Result<()> {
    anyhow::ensure!(
        cli.select_seed != WatchSettings::default().validation_seed,
        "--select-seed {} is the watch mode's validation seed: the selection slice must be another",
        cli.select_seed
    );
    let t0 = Instant::now();
    let scenarios = training_slice(
        cli,
        "--select-instances",
        cli.select_instances,
        cli.select_seed,
    )?;
    let candidates = eval::select::select(dir, cli.select_top, &scenarios)?;
    println!("{}", eval::select::table(&candidates, scenarios.len()));
    tracing::info!(secs = t0.elapsed().as_secs_f64(), "selection done");
    Ok(())
}

/// The select and rank modes' slice of the training stream: `instances` (given by
/// `flag`) under master seed `seed`, generated on `--threads` workers.
fn training_slice(
    cli: &Cli,
    flag: &str,
    instances: usize,
    seed: u64,
) -> anyhow::Result<Vec<Scenario>> {
    anyhow::ensure!(
        instances >= 6,
        "{flag} {instances} is too few: at least 6 (one per tier × realization cell)"
    );
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("thread pool")?;
    }
    let last = cli.validation_last_tier.unwrap_or(Tier::Hard);
    eval::watch::validation_scenarios(seed, instances, last)
}

fn rank(cli: &Cli) -> anyhow::Result<()> {
    for (used, by) in [
        (
            WatchSettings::default().validation_seed,
            "the watch mode's validation seed",
        ),
        (eval::select::DEFAULT_SEED, "the selection's seed"),
    ] {
        anyhow::ensure!(
            cli.rank_seed != used,
            "--rank-seed {} is {by}: the candidates were chosen on that slice",
            cli.rank_seed
        );
    }
    let t0 = Instant::now();
    let scenarios = training_slice(cli, "--rank-instances", cli.rank_instances, cli.rank_seed)?;
    let ranked = eval::select::rank(&cli.rank, &scenarios)?;
    let table = eval::select::rank_table(&ranked, scenarios.len());
    println!("{table}");
    if let Some(out) = &cli.out {
        std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
        for (name, bytes) in [
            ("ranking.json", serde_json::to_vec_pretty(&ranked)?),
            ("ranking.md", table.into_bytes()),
        ] {
            let path = out.join(name);
            std::fs::write(&path, bytes)
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    tracing::info!(secs = t0.elapsed().as_secs_f64(), "ranking done");
    Ok(())
}

fn watch(cli: &Cli) -> anyhow::Result<()> {
    let settings: WatchSettings = deadend_common::config::file::load_layered(
        &WatchSettings::default(),
        cli.config.as_deref(),
        cli,
    )?;
    settings.validate()?;
    let stop = lifecycle::stop_on_signals().context("cannot install signal handler")?;
    // One thread by default: the watcher shares the machine with the learner and the
    // actors.
    rayon::ThreadPoolBuilder::new()
        .num_threads(settings.threads)
        .build_global()
        .context("cannot set up the evaluation thread")?;
    let scenarios = eval::watch::validation_scenarios(
        settings.validation_seed,
        settings.validation_instances,
        settings.validation_last_tier,
    )?;
    let n = scenarios.len();
    let summary = eval::watch::run(
        eval::watch::WatchConfig {
            dir: settings.dir.clone().expect("validated"),
            scenarios,
            interval: Duration::from_secs_f64(settings.interval_s.max(0.05)),
            out: settings.out.clone(),
            metrics_addr: settings.metrics_addr.clone(),
            pull: settings.pull.clone(),
        },
        stop,
        Some(Box::new(move |metrics| {
            lifecycle::announce(&EvaluatorEvent::Ready(EvaluatorReady {
                metrics,
                instances: n,
            }));
        })),
    )?;
    lifecycle::announce(&EvaluatorEvent::Stopped(EvaluatorStopped {
        evaluated: summary.evaluated.len(),
        best: summary.evaluated.iter().map(|e| e.1).fold(0.0, f64::max),
    }));
    Ok(())
}

/// The benchmark instances the flags name.
pub fn load_benchmark(cli: &Cli) -> anyhow::Result<Vec<Scenario>> {
    let per_cell = cli.per_cell.unwrap_or(BENCHMARK_PER_CELL);
    // Position within its tier × realization cell, from the index within the generation.
    let keep = |index: u64| ((index & 0xFFFF_FFFF) as usize) % BENCHMARK_PER_CELL < per_cell;
    let scenarios: Vec<Scenario> = match (&cli.benchmark, cli.seed) {
        (Some(dir), _) => {
            let mut all = Vec::new();
            for f in deadend_common::world::world_cli::scenario_files(dir)? {
                let set = deadend_common::world::scenario_io::load(&f)
                    .with_context(|| format!("cannot load {}", f.display()))?;
                all.extend(set.scenarios.into_iter().filter(|s| keep(s.index)));
            }
            all
        }
        (None, Some(seed)) => {
            let specs: Vec<_> = (0..BENCHMARK_GENERATIONS)
                .flat_map(|g| benchmark_specs(seed, g))
                .filter(|s| keep(s.index))
                .collect();
            generate_all(&specs, &GeneratorConfig::default())?
        }
        (None, None) => bail!("name the instances: --benchmark DIR or --seed S"),
    };
    if scenarios.is_empty() {
        bail!("no benchmark instances to evaluate");
    }
    Ok(scenarios)
}

/// The policy under `--checkpoint` and the observation it was trained on.
fn sac_weights(cli: &Cli, out: &std::path::Path) -> anyhow::Result<(PolicyWeights, Variant)> {
    let what = cli
        .checkpoint
        .as_deref()
        .context("--method sac needs --checkpoint PATH|latest|best|step/N")?;
    let path = PathBuf::from(what);
    let folder = if path.exists() {
        checkpoint_folder(&path, cli.pick)?
    } else {
        let endpoint = cli.connect.as_ref().with_context(|| {
            format!("--checkpoint {what}: no such folder; to pull it from a learner give --connect tcp/HOST:PORT")
        })?;
        let t = deadend_common::net::transport::Transport::open(
            &deadend_common::net::transport::TransportConfig {
                backend: deadend_common::net::transport::Backend::Zenoh,
                namespace: cli.namespace.clone(),
                zenoh: deadend_common::net::transport::ZenohConfig {
                    mode: deadend_common::net::transport::ZenohMode::Client,
                    connect: vec![endpoint.clone()],
                    ..Default::default()
                },
                ..Default::default()
            },
        )?;
        let dest = out.join("checkpoint");
        deadend_common::net::checkpoint_store::pull(&t, what, &dest, Duration::from_secs(30))?
            .with_context(|| format!("the learner at {endpoint} has no checkpoint {what}"))?
    };
    let w = load_policy(&folder)?;
    let observation = trained_observation(&folder)?;
    tracing::info!(folder = %folder.display(), version = w.version, observation = observation.layout(), "policy loaded");
    Ok((w, observation))
}

/// The simulator under the conditions `--lidar-noise`, `--beam-dropout`,
/// `--odometry-drift` and `--actuation-delay` name (today's without them).
pub fn conditioned_env(cli: &Cli) -> anyhow::Result<EnvConfig> {
    let mut cfg = EnvConfig::default();
    if let Some(sigma) = cli.lidar_noise {
        if !(0.0..=1.0).contains(&sigma) {
            bail!("--lidar-noise {sigma}: must be a standard deviation in [0, 1] m");
        }
        cfg.lidar.noise_std = sigma;
    }
    cfg.conditions = RobotConditions {
        beam_dropout: cli.beam_dropout,
        odometry_drift: cli.odometry_drift,
        actuation_delay: cli.actuation_delay,
        actuation_delay_max: 0,
    };
    cfg.conditions.validate().map_err(|e| {
        anyhow::anyhow!(
            "--{}",
            e.trim_start_matches("conditions.").replacen('_', "-", 1)
        )
    })?;
    Ok(cfg)
}

/// Builds one instance of a method for each worker.
type MethodFactory = Box<dyn Fn() -> Box<dyn Method> + Sync>;

/// The factory of method `m` (a name `--method` takes) in environment `cfg`; `sac`
/// needs `weights`.
fn method_factory(
    m: &str,
    cfg: &EnvConfig,
    weights: Option<&PolicyWeights>,
    teb_gradient: TebGradient,
) -> MethodFactory {
    match m {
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
    search: crate::planning::hybrid_astar::HybridAStarConfig,
    robot: &deadend_common::sim::kinematics::RobotSpec,
) -> crate::planning::hybrid_astar::HybridAStarConfig {
    let resolution = 0.025;
    crate::planning::hybrid_astar::HybridAStarConfig {
        resolution,
        footprint_margin: 0.0,
        // The robot's half width less half a cell diagonal (0.122 m for the JetAcker).
        heuristic_clearance: robot.width / 2.0 - resolution * std::f64::consts::FRAC_1_SQRT_2,
        max_expansions: 4 * search.max_expansions,
        ..search
    }
}

fn progress_bar(hidden: bool, len: u64) -> indicatif::ProgressBar {
    let bar = if hidden {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(len)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} {elapsed}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

/// Every method `--method` takes (the last three for the tight tiers); `method_factory`
/// builds each.
const METHODS: [&str; 10] = [
    "sac",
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

/// Runs the command line.
pub fn main_with(cli: Cli) -> anyhow::Result<()> {
    if cli.watch.is_some() || cli.config.is_some() {
        return watch(&cli);
    }
    if let Some(dir) = &cli.select {
        return select(&cli, dir);
    }
    if !cli.rank.is_empty() {
        return rank(&cli);
    }
    let out = cli.out.clone().context("--out FOLDER is required")?;
    if !cli.sweep_merge.is_empty() {
        return eval::sweep_merge::run(&cli.sweep_merge, &out);
    }
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("thread pool")?;
    }
    if let Some(other) = cli.method.iter().find(|m| !METHODS.contains(&m.as_str())) {
        bail!(
            "unknown method {other:?}: use one of {}",
            METHODS.join(", ")
        );
    }
    let weights = if cli.method.iter().any(|m| m == "sac") {
        Some(sac_weights(&cli, &out)?)
    } else {
        None
    };
    let scenarios = load_benchmark(&cli)?;
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    // Every method runs today's environment, under the conditions the flags name; the
    // observation (what the learned policy is fed, no dynamics) is the one its
    // checkpoint was trained on.
    let cfg = EnvConfig {
        observation: weights.as_ref().map_or(Variant::Paper, |w| w.1),
        ..conditioned_env(&cli)?
    };
    if let Some(which) = &cli.sweep_conditions {
        let conditions = if which.is_empty() {
            Condition::ROBOT.to_vec()
        } else {
            which.clone()
        };
        let makers: Vec<(String, MethodFactory)> = cli
            .method
            .iter()
            .map(|m| {
                (
                    m.clone(),
                    method_factory(m, &cfg, weights.as_ref().map(|w| &w.0), cli.teb_gradient),
                )
            })
            .collect();
        let refs: Vec<eval::sweep::MethodMaker<'_>> = makers
            .iter()
            .map(|(m, f)| (m.as_str(), f.as_ref()))
            .collect();
        let runs: usize = conditions
            .iter()
            .flat_map(|c| c.values().iter().map(|v| c.instances(*v, &scenarios).len()))
            .sum();
        let bar = progress_bar(cli.no_progress, (runs * refs.len()) as u64);
        bar.set_prefix("sweep");
        let t0 = Instant::now();
        let trials = eval::sweep::run(&refs, &scenarios, &cfg, &conditions, &|| bar.inc(1));
        bar.finish_and_clear();
        let mut md = eval::sweep::write(&trials, &out)?;
        md.push_str(&format!(
            "\nWall time: {:.1} s for {} trials.\n",
            t0.elapsed().as_secs_f64(),
            trials.len()
        ));
        std::fs::write(out.join("sweep.md"), &md)?;
        println!("{md}");
        return Ok(());
    }
    let mut trials: Vec<Trial> = Vec::new();
    let mut timing = Vec::new();
    for m in &cli.method {
        let make = method_factory(m, &cfg, weights.as_ref().map(|w| &w.0), cli.teb_gradient);
        let bar = progress_bar(cli.no_progress, scenarios.len() as u64);
        bar.set_prefix(m.clone());
        let t0 = Instant::now();
        let got = eval::run_all(m, make.as_ref(), &scenarios, &cfg, &|| bar.inc(1));
        bar.finish_and_clear();
        let secs = t0.elapsed().as_secs_f64();
        tracing::info!(method = %m, trials = got.len(), secs, "evaluated");
        if cli.draw_failures > 0 {
            let dir = out.join("failures");
            let drawn = eval::failures::draw(
                &got,
                &scenarios,
                make().as_mut(),
                &cfg,
                cli.draw_failures,
                &dir,
            )
            .with_context(|| format!("cannot draw failures into {}", dir.display()))?;
            tracing::info!(method = %m, drawn = drawn.len(), dir = %dir.display(), "failures drawn");
        }
        if let Some(which) = cli.record {
            let dir = out.join("episodes");
            let files =
                eval::failures::record(&got, &scenarios, make().as_mut(), &cfg, which, &dir)
                    .with_context(|| format!("cannot record trials into {}", dir.display()))?;
            tracing::info!(method = %m, recorded = files.len(), dir = %dir.display(), "trials recorded");
        }
        timing.push((m.clone(), got.len(), secs));
        trials.extend(got);
    }
    let mut md = report::markdown(&trials, cli.compare_paper);
    md.push_str("\nWall time per method: ");
    md.push_str(
        &timing
            .iter()
            .map(|(m, n, s)| format!("{m} {n} trials in {s:.1} s"))
            .collect::<Vec<_>>()
            .join(", "),
    );
    md.push('\n');
    std::fs::write(out.join("trials.json"), serde_json::to_vec_pretty(&trials)?)?;
    std::fs::write(out.join("trials.csv"), report::csv(&trials))?;
    std::fs::write(out.join("report.md"), &md)?;
    println!("{md}");
    Ok(())
}
