//! `deadend-eval`'s modes, one function each, from their parsed arguments.

use super::args::{
    MergeArgs, OnnxArgs, RankArgs, RunArgs, SelectArgs, SliceArgs, SweepArgs, TablesArgs,
    TrialArgs, WatchArgs,
};
use super::methods::{
    Learned, MethodFactory, check_methods, conditioned_env, load_benchmark, method_factory,
    onnx_model, sac_weights,
};
use crate as eval;
use crate::methods::onnx::OnnxModel;
use crate::sweep::Condition;
use crate::{Trial, report};
use anyhow::Context;
use deadend_common::config::evaluator::WatchSettings;
use deadend_common::net::lifecycle::{self, EvaluatorEvent, EvaluatorReady, EvaluatorStopped};
use deadend_common::policy::PolicyWeights;
use deadend_common::sim::conditions::RobotConditions;
use deadend_common::sim::env::EnvConfig;
use deadend_common::sim::observation::Variant;
use deadend_common::world::scenario::Scenario;
use std::path::Path;
use std::time::{Duration, Instant};

fn thread_pool(threads: Option<usize>) -> anyhow::Result<()> {
    if let Some(n) = threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("thread pool")?;
    }
    Ok(())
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

/// What `run` and `sweep` share before they start: the thread pool, the methods
/// checked, the policy loaded, the instances, the output folder and the environment
/// (every method under the flags' conditions; the learned policy's observation is the
/// one its checkpoint was trained on).
struct Prepared {
    weights: Option<(PolicyWeights, Variant)>,
    onnx: Option<OnnxModel>,
    scenarios: Vec<Scenario>,
    cfg: EnvConfig,
}

impl Prepared {
    fn learned(&self) -> Learned<'_> {
        Learned {
            weights: self.weights.as_ref().map(|w| &w.0),
            onnx: self.onnx.as_ref(),
        }
    }
}

fn prepare(a: &TrialArgs) -> anyhow::Result<Prepared> {
    thread_pool(a.output.threads)?;
    let methods = &a.methods.method;
    check_methods(methods)?;
    let out = &a.output.out;
    let weights = if methods.iter().any(|m| m == "sac") {
        Some(sac_weights(&a.policy, out)?)
    } else {
        None
    };
    let onnx = if methods.iter().any(|m| m == "onnx") {
        Some(onnx_model(&a.policy)?)
    } else {
        None
    };
    // One simulator for every method: the learned ones must share their observation.
    let observation = match (&weights, &onnx) {
        (Some((_, a)), Some(b)) if *a != b.observation => anyhow::bail!(
            "--checkpoint is fed {} but --onnx {} is fed {}: evaluate them apart",
            a.layout(),
            b.path.display(),
            b.observation.layout()
        ),
        (Some((_, v)), _) => *v,
        (None, Some(m)) => m.observation,
        (None, None) => Variant::Paper,
    };
    let scenarios = load_benchmark(&a.instances)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let cfg = EnvConfig {
        observation,
        ..conditioned_env(&a.conditions)?
    };
    Ok(Prepared {
        weights,
        onnx,
        scenarios,
        cfg,
    })
}

/// `run`: every method on the instances; trials.json, trials.csv, report.md.
pub fn run(a: &RunArgs) -> anyhow::Result<()> {
    let t = &a.trials;
    let methods = &t.methods.method;
    let p = prepare(t)?;
    let out = &t.output.out;
    let mut trials: Vec<Trial> = Vec::new();
    let mut timing = Vec::new();
    for m in methods {
        let make = method_factory(m, &p.cfg, p.learned(), t.methods.teb_gradient);
        let bar = progress_bar(t.output.no_progress, p.scenarios.len() as u64);
        bar.set_prefix(m.clone());
        let t0 = Instant::now();
        let got = eval::run_all(m, make.as_ref(), &p.scenarios, &p.cfg, &|| bar.inc(1));
        bar.finish_and_clear();
        let secs = t0.elapsed().as_secs_f64();
        tracing::info!(method = %m, trials = got.len(), secs, "evaluated");
        if a.draw_failures > 0 {
            let dir = out.join("failures");
            let drawn = eval::failures::draw(
                &got,
                &p.scenarios,
                make().as_mut(),
                &p.cfg,
                a.draw_failures,
                &dir,
            )
            .with_context(|| format!("cannot draw failures into {}", dir.display()))?;
            tracing::info!(method = %m, drawn = drawn.len(), dir = %dir.display(), "failures drawn");
        }
        if let Some(which) = a.record {
            let dir = out.join("episodes");
            let files =
                eval::failures::record(&got, &p.scenarios, make().as_mut(), &p.cfg, which, &dir)
                    .with_context(|| format!("cannot record trials into {}", dir.display()))?;
            tracing::info!(method = %m, recorded = files.len(), dir = %dir.display(), "trials recorded");
        }
        timing.push((m.clone(), got.len(), secs));
        trials.extend(got);
    }
    let mut md = report::markdown(&trials, a.compare_paper);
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

/// `sweep`: the conditions one at a time, every method on the same instances.
pub fn sweep(a: &SweepArgs) -> anyhow::Result<()> {
    let t = &a.trials;
    let methods = &t.methods.method;
    let p = prepare(t)?;
    let conditions = if a.sweep.is_empty() {
        Condition::ROBOT.to_vec()
    } else {
        a.sweep.clone()
    };
    let makers: Vec<(String, MethodFactory)> = methods
        .iter()
        .map(|m| {
            (
                m.clone(),
                method_factory(m, &p.cfg, p.learned(), t.methods.teb_gradient),
            )
        })
        .collect();
    let refs: Vec<eval::sweep::MethodMaker<'_>> = makers
        .iter()
        .map(|(m, f)| (m.as_str(), f.as_ref()))
        .collect();
    let runs: usize = conditions
        .iter()
        .flat_map(|c| {
            c.values()
                .iter()
                .map(|v| c.instances(*v, &p.scenarios).len())
        })
        .sum();
    let bar = progress_bar(t.output.no_progress, (runs * refs.len()) as u64);
    bar.set_prefix("sweep");
    let t0 = Instant::now();
    let run = eval::sweep::run(&refs, &p.scenarios, &p.cfg, &conditions, &|| bar.inc(1));
    bar.finish_and_clear();
    let trials = run.trials;
    let out = &t.output.out;
    let mut md = eval::sweep_report::write(&trials, out)?;
    md.push_str(&eval::sweep::uncertified_markdown(&run.uncertified));
    if !run.uncertified.is_empty() {
        std::fs::write(
            out.join("uncertified.json"),
            serde_json::to_string_pretty(&run.uncertified)?,
        )?;
    }
    md.push_str(&format!(
        "\nWall time: {:.1} s for {} trials.\n",
        t0.elapsed().as_secs_f64(),
        trials.len()
    ));
    std::fs::write(out.join("sweep.md"), &md)?;
    println!("{md}");
    Ok(())
}

/// `merge`: sweeps run apart, in order.
pub fn merge(a: &MergeArgs) -> anyhow::Result<()> {
    eval::sweep_merge::run(&a.sweeps, &a.out)
}

/// `tables`: a sweep's tables from its CSV, on stdout.
pub fn tables(a: &TablesArgs) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(&a.csv)
        .with_context(|| format!("cannot read {}", a.csv.display()))?;
    let md = eval::sweep_report::markdown_from_csv(&text)
        .with_context(|| a.csv.display().to_string())?;
    print!("{md}");
    Ok(())
}

/// `watch`: the fleet's long-lived evaluator.
pub fn watch(a: &WatchArgs) -> anyhow::Result<()> {
    let settings: WatchSettings = deadend_common::config::file::load_layered(
        &WatchSettings::default(),
        a.config.as_deref(),
        a,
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
            robot: settings.robot,
            slice: settings.slice(),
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

/// The select and rank modes' slice of the training stream: `instances` (given by
/// `flag`) under master seed `seed`.
fn training_slice(
    slice: &SliceArgs,
    flag: &str,
    instances: usize,
    seed: u64,
) -> anyhow::Result<Vec<Scenario>> {
    anyhow::ensure!(
        instances >= 6,
        "{flag} {instances} is too few: at least 6 (one per tier × realization cell)"
    );
    thread_pool(slice.threads)?;
    eval::watch::validation_scenarios(seed, instances, slice.last_tier)
}

/// `select`: a run's top checkpoints scored again; the choice recorded in them.
pub fn select(a: &SelectArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.seed != WatchSettings::default().validation_seed,
        "--seed {} is the watch mode's validation seed: the selection slice must be another",
        a.seed
    );
    let t0 = Instant::now();
    // Before the slice is generated: a run folder whose robot cannot be read fails at once.
    let robot = match &a.conditions {
        Some(name) => Some(super::methods::conditions_named(name)?).filter(|c| !c.is_ideal()),
        None => recorded_robot(&a.dir)?,
    };
    let scenarios = training_slice(&a.slice, "--instances", a.instances, a.seed)?;
    if let Some(c) = &robot {
        tracing::info!(conditions = ?c, "selecting for a robot: the worse of ideal and these");
    }
    let candidates = eval::select::select(&a.dir, a.top, &scenarios, robot.as_ref())?;
    println!("{}", eval::select::table(&candidates, scenarios.len()));
    tracing::info!(secs = t0.elapsed().as_secs_f64(), "selection done");
    Ok(())
}

/// The robot a run's evaluator selected for (`[evaluator.robot]` of the fleet file its
/// newest checkpoint records), if any.
fn recorded_robot(dir: &std::path::Path) -> anyhow::Result<Option<RobotConditions>> {
    let Ok(newest) = deadend_common::net::checkpoint_store::latest(dir) else {
        return Ok(None);
    };
    let meta = deadend_common::net::checkpoint_store::read_meta(&newest)?;
    robot_of_meta(&meta)
        .with_context(|| format!("{}: trained_with.fleet.evaluator.robot", newest.display()))
}

/// `[evaluator] robot` as a checkpoint's meta.json records it: absent (a run before
/// selection for a robot), its keys, or a profile's name (`"ideal"`: none), read as the
/// fleet file reads it.
fn robot_of_meta(meta: &serde_json::Value) -> anyhow::Result<Option<RobotConditions>> {
    let robot = &meta["trained_with"]["fleet"]["evaluator"]["robot"];
    if robot.is_null() {
        return Ok(None);
    }
    Ok(deadend_common::sim::conditions::robot_or_profile(
        robot.clone(),
    )?)
}

/// `rank`: checkpoints of several runs on one more slice, best first.
pub fn rank(a: &RankArgs) -> anyhow::Result<()> {
    for (used, by) in [
        (
            WatchSettings::default().validation_seed,
            "the watch mode's validation seed",
        ),
        (eval::select::DEFAULT_SEED, "the selection's seed"),
    ] {
        anyhow::ensure!(
            a.seed != used,
            "--seed {} is {by}: the candidates were chosen on that slice",
            a.seed
        );
    }
    let t0 = Instant::now();
    let scenarios = training_slice(&a.slice, "--instances", a.instances, a.seed)?;
    let robot = a
        .conditions
        .as_deref()
        .map(super::methods::conditions_named)
        .transpose()?;
    let ranked = eval::select::rank(&a.checkpoints, &scenarios, robot.as_ref())?;
    let table = eval::select::rank_table(&ranked, scenarios.len());
    println!("{table}");
    if let Some(out) = &a.out {
        write_ranking(out, &serde_json::to_vec_pretty(&ranked)?, table.as_bytes())?;
    }
    tracing::info!(secs = t0.elapsed().as_secs_f64(), "ranking done");
    Ok(())
}

fn write_ranking(out: &Path, json: &[u8], md: &[u8]) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    for (name, bytes) in [("ranking.json", json), ("ranking.md", md)] {
        let path = out.join(name);
        std::fs::write(&path, bytes).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// `onnx`: the checkpoint's deterministic actor written as an ONNX model, then read back
/// by tract and compared with the Rust policy on `--check` observations.
pub fn onnx(a: &OnnxArgs) -> anyhow::Result<()> {
    use crate::methods::learned::{checkpoint_folder, load_trained};
    use deadend_common::policy::onnx::export_trained;
    // Refused before anything is written: the export is checked by reading it back.
    if !crate::methods::onnx::BUILT {
        return Err(OnnxModel::load(&a.out).unwrap_err().into());
    }
    let folder = checkpoint_folder(&a.checkpoint, a.pick)?;
    let trained = load_trained(&folder)?;
    let bytes = export_trained(&trained);
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    deadend_common::atomic_file::write_atomic(&a.out, &bytes)
        .with_context(|| format!("cannot write {}", a.out.display()))?;
    let model = OnnxModel::load(&a.out)?;
    println!(
        "{}: {} bytes, observation {} ({} inputs), policy version {}, from {}",
        a.out.display(),
        bytes.len(),
        model.card.layout,
        model.card.obs_dim,
        model.card.policy_version,
        folder.display()
    );
    if a.check > 0 {
        let worst =
            crate::methods::onnx::max_difference(&model, &trained.weights, a.check, a.seed)?;
        println!(
            "tract against the Rust policy on {} observations: largest action difference {worst:.3e} (tolerance {:.0e})",
            a.check, a.tolerance
        );
        if worst > a.tolerance {
            std::fs::remove_file(&a.out).ok();
            anyhow::bail!(
                "the exported model's actions differ from the Rust policy's by {worst:.3e}, more than --tolerance {:.0e}; {} removed",
                a.tolerance,
                a.out.display()
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(robot: serde_json::Value) -> serde_json::Value {
        serde_json::json!({"trained_with": {"fleet": {"evaluator": {"robot": robot}}}})
    }

    #[test]
    fn a_recorded_robot_reads_as_keys_a_profile_name_or_nothing() {
        // deploy/tight.toml records `robot = "ideal"`: the ideal robot alone, no error.
        assert_eq!(robot_of_meta(&meta("ideal".into())).unwrap(), None);
        assert_eq!(
            robot_of_meta(&meta("robot".into())).unwrap(),
            Some(RobotConditions::robot())
        );
        let keys = serde_json::to_value(RobotConditions::robot()).unwrap();
        assert_eq!(
            robot_of_meta(&meta(keys)).unwrap(),
            Some(RobotConditions::robot())
        );
        assert_eq!(robot_of_meta(&serde_json::json!({})).unwrap(), None);
        let err = robot_of_meta(&meta("servo".into()))
            .unwrap_err()
            .to_string();
        assert!(err.contains("\"servo\" is not a profile"), "{err}");
    }
}
