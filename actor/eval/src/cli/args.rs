//! `deadend-eval`'s command line: one subcommand per mode, the flags each takes, and the
//! flat spellings of before the subcommands, still read for a release (docs/eval.md
//! "Migration").

use crate::failures::RecordWhich;
use crate::methods::learned::Pick;
use crate::sweep::Condition;
use clap::{Args, Parser, Subcommand};
use deadend_common::world::scenario::Tier;
use deadend_planners::teb::TebGradient;
use std::ffi::OsString;
use std::path::PathBuf;

/// Evaluates the learned policy and the classical planners on the held-out dead-end
/// benchmark (5 generations × 180 instances), in one simulator with the same sensing and
/// limits for every method (docs/eval.md).
#[derive(Debug, Parser)]
#[command(name = "deadend-eval", version)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run methods on the benchmark: trials.json, trials.csv and report.md in --out.
    Run(RunArgs),
    /// Sweep a real robot's conditions (or the clearance tiers) one at a time, every
    /// method on the same instances: sweep.md, sweep.csv and plots in --out.
    Sweep(SweepArgs),
    /// Score each new checkpoint of a learner folder on the validation slice (the
    /// fleet's evaluator).
    Watch(WatchArgs),
    /// Score a run's best checkpoints again on a larger slice and record the choice.
    Select(SelectArgs),
    /// Rank checkpoints of several runs on one more slice, best first.
    Rank(RankArgs),
    /// Merge sweeps run apart into one.
    Merge(MergeArgs),
    /// Print a sweep's tables (its sweep.md) from its sweep.csv alone.
    Tables(TablesArgs),
    /// Export a checkpoint's deterministic actor as an ONNX model and check it against
    /// the Rust policy with tract.
    Onnx(OnnxArgs),
}

/// Which methods, and how the planners that have options plan.
#[derive(Debug, Args)]
pub struct MethodArgs {
    /// Methods, comma-separated: sac, onnx, ftg, ftg-goal, hybrid-astar,
    /// hybrid-astar-oracle, teb, seed-replay, hybrid-astar-fine, hybrid-astar-oracle-fine,
    /// teb-fine (docs/eval.md).
    #[arg(long, value_delimiter = ',', required = true)]
    pub method: Vec<String>,
    /// TEB's gradient: analytic-edges, central-differences or analytic (docs/eval.md).
    #[arg(long, value_enum, default_value = "analytic-edges")]
    pub teb_gradient: TebGradient,
}

/// Where the learned policy comes from.
#[derive(Debug, Args)]
pub struct PolicyArgs {
    /// For sac: a checkpoint folder, a folder of step-N checkpoints, or latest, best,
    /// step/N pulled from --connect.
    #[arg(long)]
    pub checkpoint: Option<String>,
    /// In a folder of step-N checkpoints: auto (best if scored, else latest), best or latest.
    #[arg(long, value_enum, default_value_t = Pick::Auto)]
    pub pick: Pick,
    /// zenoh endpoint of the learner's checkpoint queryable, e.g. tcp/127.0.0.1:7448.
    #[arg(long)]
    pub connect: Option<String>,
    /// Topic prefix of the learner's run, for pulls.
    #[arg(long, default_value = "deadend")]
    pub namespace: String,
    /// For onnx: a model written by `deadend-eval onnx`, run by tract and fed the
    /// observation layout its metadata names.
    #[arg(long, value_name = "FILE")]
    pub onnx: Option<PathBuf>,
}

/// Which benchmark instances.
#[derive(Debug, Args)]
pub struct InstanceArgs {
    /// A benchmark folder written by `deadend-world benchmark`.
    #[arg(long, conflicts_with = "seed")]
    pub benchmark: Option<PathBuf>,
    /// Generate the benchmark from this seed instead (as `deadend-world benchmark --seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Only the first N of each tier × realization cell of 30 per generation (10: 300 instances).
    #[arg(long)]
    pub per_cell: Option<usize>,
}

/// A real robot's conditions, applied to every method alike (docs/simulator.md): a
/// profile or file first, then each flag over it.
#[derive(Debug, Args)]
pub struct ConditionArgs {
    /// The conditions of a named profile (`robot`: every condition at a JetAcker-class
    /// robot's values; `ideal`: none) or of a TOML file with the same keys as a fleet
    /// file's `[actors.env.conditions]` (deploy/conditions/robot.toml is one).
    #[arg(long, value_name = "PROFILE|FILE")]
    pub conditions: Option<String>,
    /// LiDAR range noise σ in metres (default: the simulator's 0.01).
    #[arg(long)]
    pub lidar_noise: Option<f64>,
    /// Probability that a LiDAR beam returns nothing.
    #[arg(long)]
    pub beam_dropout: Option<f64>,
    /// Odometry error per metre travelled, as a fraction (0.01 = 1 %).
    #[arg(long)]
    pub odometry_drift: Option<f64>,
    /// Control periods between a command and its effect.
    #[arg(long)]
    pub actuation_delay: Option<u32>,
    /// Fastest the steering angle turns, rad/s (0: at once; a hobby servo 2.15).
    #[arg(long)]
    pub steering_slew: Option<f64>,
    /// Control periods the steering command acts after the speed command.
    #[arg(long)]
    pub steering_lag: Option<u32>,
    /// Largest change of speed, m/s² (0: none).
    #[arg(long)]
    pub accel_limit: Option<f64>,
    /// True wheelbase and width larger, and steering smaller, than assumed, as a fraction.
    #[arg(long)]
    pub body_mismatch: Option<f64>,
    /// The LiDAR turned from where it is assumed, degrees counter-clockwise.
    #[arg(long)]
    pub lidar_mount_yaw: Option<f64>,
    /// The LiDAR shifted left of where it is assumed, metres.
    #[arg(long)]
    pub lidar_mount_offset: Option<f64>,
    /// σ of each control period's length, seconds.
    #[arg(long)]
    pub dt_jitter: Option<f64>,
}

/// What every run over instances shares: output, threads, progress.
#[derive(Debug, Args)]
pub struct OutputArgs {
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// What `run` and `sweep` share: which methods, which policy, which instances, under
/// which conditions, and where the trials go.
#[derive(Debug, Args)]
pub struct TrialArgs {
    #[command(flatten)]
    pub methods: MethodArgs,
    #[command(flatten)]
    pub policy: PolicyArgs,
    #[command(flatten)]
    pub instances: InstanceArgs,
    #[command(flatten)]
    pub conditions: ConditionArgs,
    #[command(flatten)]
    pub output: OutputArgs,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub trials: TrialArgs,
    /// Print the paper's Table 1 beside ours.
    #[arg(long)]
    pub compare_paper: bool,
    /// Draw the first N failed trials of each method as SVG into OUT/failures/.
    #[arg(long, default_value_t = 0)]
    pub draw_failures: usize,
    /// Record trials (all or failures) as MCAP into OUT/episodes/.
    #[arg(long, value_enum)]
    pub record: Option<RecordWhich>,
}

#[derive(Debug, Args)]
pub struct SweepArgs {
    /// Conditions to sweep, comma-separated (none: lidar-noise, beam-dropout,
    /// odometry-drift, actuation-delay); clearance sweeps the tiers of `deadend-world
    /// benchmark --sweep`.
    #[arg(value_enum, value_delimiter = ',')]
    pub sweep: Vec<Condition>,
    #[command(flatten)]
    pub trials: TrialArgs,
}

/// Serialised as a `WatchSettings` table, so the flags lay over `--config` key by key.
#[derive(Debug, Args, serde::Serialize)]
pub struct WatchArgs {
    /// The learner checkpoint folder to watch.
    #[serde(rename = "dir")]
    pub dir: Option<PathBuf>,
    /// A `WatchSettings` TOML file (docs/eval.md); the flags override it.
    #[arg(long)]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    /// Master seed of the validation slice (training stream; default 7777).
    #[arg(long, alias = "validation-seed")]
    #[serde(rename = "validation_seed")]
    pub seed: Option<u64>,
    /// Instances in the validation slice, in generations of 180 (default 900).
    #[arg(long, alias = "validation-instances")]
    #[serde(rename = "validation_instances")]
    pub instances: Option<usize>,
    /// The slice covers every tier from easy through this one (default hard).
    #[arg(long, value_enum, alias = "validation-last-tier")]
    #[serde(rename = "validation_last_tier")]
    pub last_tier: Option<Tier>,
    /// Seconds between looks at the folder (default 5).
    #[arg(long, alias = "watch-interval")]
    #[serde(rename = "interval_s")]
    pub interval: Option<f64>,
    /// Address of /metrics (default 127.0.0.1 on a free port).
    #[arg(long)]
    pub metrics_addr: Option<String>,
    /// Worker threads (default 1: the watcher shares the machine with training).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Folder for pulled checkpoints and scores.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// A slice of the training stream (never the benchmark).
#[derive(Debug, Args)]
pub struct SliceArgs {
    /// The slice covers every tier from easy through this one.
    #[arg(
        long,
        value_enum,
        default_value = "hard",
        alias = "validation-last-tier"
    )]
    pub last_tier: Tier,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub threads: Option<usize>,
}

#[derive(Debug, Args)]
pub struct SelectArgs {
    /// The run's learner checkpoint folder.
    pub dir: PathBuf,
    /// How many checkpoints, best by validation first, to score again.
    #[arg(long, alias = "select-top", default_value_t = crate::select::DEFAULT_TOP)]
    pub top: usize,
    /// Instances in the selection slice, in generations of 180.
    #[arg(long, alias = "select-instances", default_value_t = crate::select::DEFAULT_INSTANCES)]
    pub instances: usize,
    /// Master seed of the selection slice (not the validation seed).
    #[arg(long, alias = "select-seed", default_value_t = crate::select::DEFAULT_SEED)]
    pub seed: u64,
    /// Select for a robot: score each candidate by the worse of the ideal robot's score
    /// and this profile's or file's (default: the `[evaluator.robot]` the run recorded;
    /// `ideal` for the ideal robot alone).
    #[arg(long, value_name = "PROFILE|FILE")]
    pub conditions: Option<String>,
    #[command(flatten)]
    pub slice: SliceArgs,
}

#[derive(Debug, Args)]
pub struct RankArgs {
    /// Checkpoint folders (each run's choice, or an exported policy).
    #[arg(required = true)]
    pub checkpoints: Vec<PathBuf>,
    /// Instances in the ranking slice, in generations of 180.
    #[arg(long, alias = "rank-instances", default_value_t = crate::select::RANK_INSTANCES)]
    pub instances: usize,
    /// Master seed of the ranking slice (neither the validation nor the selection seed).
    #[arg(long, alias = "rank-seed", default_value_t = crate::select::RANK_SEED)]
    pub seed: u64,
    /// Rank for a robot: each checkpoint's score is the worse of the ideal robot's and
    /// this profile's or file's (`robot`, or a TOML file of conditions).
    #[arg(long, value_name = "PROFILE|FILE")]
    pub conditions: Option<String>,
    /// Write ranking.json and ranking.md into this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub slice: SliceArgs,
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Sweeps (sweep-trials.json or its folder) in order, a later one's points replacing
    /// an earlier one's; PATH@FROM=TO,... renames its methods first.
    #[arg(required = true)]
    pub sweeps: Vec<String>,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct TablesArgs {
    /// A sweep.csv that `sweep` or `merge` wrote.
    pub csv: PathBuf,
}

/// `onnx`: a checkpoint's actor as an ONNX model.
#[derive(Debug, Args)]
pub struct OnnxArgs {
    /// A checkpoint folder, or a folder of step-N checkpoints (see --pick).
    #[arg(long)]
    pub checkpoint: PathBuf,
    /// In a folder of step-N checkpoints: auto (best if scored, else latest), best or latest.
    #[arg(long, value_enum, default_value_t = Pick::Auto)]
    pub pick: Pick,
    /// The model file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Observations to compare tract's actions on the written file with the Rust
    /// policy's (0: no check); the export fails if any differs by more than --tolerance.
    #[arg(long, default_value_t = 4096)]
    pub check: usize,
    /// Largest difference of an action component allowed by the check.
    #[arg(long, default_value_t = 1e-5)]
    pub tolerance: f32,
    /// Seed of the check's observations.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

const SUBCOMMANDS: [&str; 9] = [
    "run", "sweep", "watch", "select", "rank", "merge", "tables", "onnx", "help",
];

/// The command line in the subcommand shape. A flat spelling of before (`--watch DIR`,
/// `--config F`, `--select DIR`, `--rank A B`, `--sweep-merge A B`, `--sweep-conditions
/// [C]`, else a run) is rewritten into it, and the second value says so, for a warning.
pub fn modernise(args: Vec<OsString>) -> (Vec<OsString>, Option<&'static str>) {
    let first = args.get(1).and_then(|a| a.to_str()).unwrap_or("");
    let flat = first.starts_with("--") && !matches!(first, "--help" | "--version");
    if !flat || SUBCOMMANDS.contains(&first) {
        return (args, None);
    }
    let has = |flag: &str| {
        args.iter().any(|a| {
            a.to_str()
                .is_some_and(|s| s == flag || s.starts_with(&format!("{flag}=")))
        })
    };
    let (mode, flag) = if has("--watch") {
        ("watch", Some("--watch"))
    } else if has("--config") {
        ("watch", None)
    } else if has("--select") {
        ("select", Some("--select"))
    } else if has("--rank") {
        ("rank", Some("--rank"))
    } else if has("--sweep-merge") {
        ("merge", Some("--sweep-merge"))
    } else if has("--sweep-conditions") {
        ("sweep", Some("--sweep-conditions"))
    } else {
        ("run", None)
    };
    let mut out = vec![args[0].clone(), mode.into()];
    for a in &args[1..] {
        match (flag, a.to_str()) {
            // The mode's own flag goes; its values stay, as the subcommand's positionals.
            (Some(f), Some(s)) if s == f => {}
            (Some(f), Some(s)) if s.starts_with(&format!("{f}=")) => {
                out.push(s[f.len() + 1..].into())
            }
            _ => out.push(a.clone()),
        }
    }
    (out, Some(mode))
}

/// Parses the process's arguments, warning on stderr when they are a flat spelling.
pub fn parse() -> Cli {
    let (args, flat) = modernise(std::env::args_os().collect());
    if let Some(mode) = flat {
        eprintln!(
            "deadend-eval: warning: the flat flags are deprecated and go in the next release; \
             this is `deadend-eval {mode} ...` (docs/eval.md \"Migration\")"
        );
    }
    Cli::parse_from(args)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    fn modern(line: &str) -> (String, Option<&'static str>) {
        let args = line.split_whitespace().map(OsString::from).collect();
        let (out, flat) = modernise(args);
        let words: Vec<String> = out
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        (words.join(" "), flat)
    }

    #[test]
    fn the_command_line_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn flat_spellings_become_subcommands() {
        let cases = [
            (
                "e --method sac --seed 1 --out o",
                "e run --method sac --seed 1 --out o",
                Some("run"),
            ),
            (
                "e --watch d --validation-seed 3",
                "e watch d --validation-seed 3",
                Some("watch"),
            ),
            (
                "e --config f.toml",
                "e watch --config f.toml",
                Some("watch"),
            ),
            (
                "e --select=d --select-top 2",
                "e select d --select-top 2",
                Some("select"),
            ),
            ("e --rank a b --out o", "e rank a b --out o", Some("rank")),
            (
                "e --sweep-merge a b@x=y --out o",
                "e merge a b@x=y --out o",
                Some("merge"),
            ),
            (
                "e --method ftg --sweep-conditions beam-dropout --seed 2 --out o",
                "e sweep --method ftg beam-dropout --seed 2 --out o",
                Some("sweep"),
            ),
            (
                "e run --method ftg --out o",
                "e run --method ftg --out o",
                None,
            ),
            ("e --help", "e --help", None),
            ("e", "e", None),
        ];
        for (line, want, mode) in cases {
            assert_eq!(modern(line), (want.to_string(), mode), "{line}");
        }
    }

    #[test]
    fn old_flag_names_still_parse_and_mean_the_same() {
        let parse = |line: &str| {
            let args: Vec<OsString> = line.split_whitespace().map(OsString::from).collect();
            Cli::try_parse_from(modernise(args).0).unwrap().command
        };
        let Command::Select(s) =
            parse("e --select d --select-top 2 --select-seed 5 --validation-last-tier extreme")
        else {
            panic!("not select")
        };
        assert_eq!(
            (s.dir, s.top, s.seed, s.slice.last_tier),
            ("d".into(), 2, 5, Tier::Extreme)
        );
        let Command::Rank(r) = parse("e --rank a b --rank-instances 360 --out o") else {
            panic!("not rank")
        };
        assert_eq!((r.checkpoints.len(), r.instances), (2, 360));
        let Command::Watch(w) =
            parse("e --watch d --watch-interval 0.5 --validation-instances 180")
        else {
            panic!("not watch")
        };
        assert_eq!(
            (w.dir, w.interval, w.instances),
            (Some("d".into()), Some(0.5), Some(180))
        );
        let Command::Sweep(s) = parse("e --method ftg --seed 2 --out o --sweep-conditions") else {
            panic!("not sweep")
        };
        assert!(s.sweep.is_empty());
        let Command::Run(r) =
            parse("e --method sac,ftg --checkpoint c --seed 2 --out o --per-cell 1")
        else {
            panic!("not run")
        };
        assert_eq!(r.trials.methods.method, ["sac", "ftg"]);
        assert_eq!(r.trials.instances.per_cell, Some(1));
    }

    #[test]
    fn help_says_what_each_flag_does_without_dates() {
        let mut cmd = Cli::command();
        let mut checked = 0;
        for sub in cmd.get_subcommands_mut() {
            for arg in sub.get_arguments() {
                if arg.get_id() == "help" || arg.get_id() == "version" {
                    continue;
                }
                let help = arg.get_help().map(|h| h.to_string()).unwrap_or_default();
                assert!(
                    !help.is_empty(),
                    "{} --{}: no help",
                    sub.get_name(),
                    arg.get_id()
                );
                assert!(
                    !help.contains("2026") && !help.contains("README"),
                    "{} --{}: help carries history: {help}",
                    sub.get_name(),
                    arg.get_id()
                );
                checked += 1;
            }
        }
        assert!(checked > 40, "{checked} flags");
    }
}
