//! The `deadend-fleet` command line: `run | print-config | render-pod-roles |
//! chaos-report`, `run` being the default (`deadend-fleet --config F` is `deadend-fleet
//! run --config F`). The main only parses; [`main_with`] does the work, so tests drive
//! the same code.

use crate::config::FleetConfig;
use clap::{Args, Parser, Subcommand};
use std::ffi::OsString;
use std::path::PathBuf;

/// Brings up a deadend training fleet from a TOML file (replay shards, the SAC learner,
/// actors, the evaluator and the curriculum coordinator), restarts processes that die,
/// shows live progress, and on Ctrl-C or when the budget is spent stops it in order and
/// prints a summary. `run` is the default subcommand.
#[derive(Debug, Parser)]
#[command(name = "deadend-fleet", version)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Train: start the fleet, supervise it until the budget is spent or Ctrl-C, then
    /// stop it in order (the default subcommand).
    Run(RunArgs),
    /// Print the fleet config fully resolved (its bases, the flags and every default
    /// filled in) as TOML, and start nothing.
    PrintConfig(FleetArgs),
    /// Write the role files of a fleet whose roles run as pods (router, shard, learner,
    /// coordinator, actor, evaluator) into DIR, and start nothing. The fleet file needs
    /// `namespace` and `[network] router` (docs/kubernetes.md).
    RenderPodRoles(RenderArgs),
    /// What a `--chaos` run's kills cost, from its run folder: kills, seconds until each
    /// role was ready again, the learner's updates lost, as a Markdown table.
    ChaosReport(ChaosReportArgs),
}

#[derive(Debug, Args)]
pub struct ChaosReportArgs {
    /// The run folder (its chaos.jsonl, restarts.jsonl and progress.jsonl).
    pub run_dir: PathBuf,
}

/// The fleet file and the keys a flag may override.
#[derive(Debug, Args)]
pub struct FleetArgs {
    /// Fleet file (deploy/local.toml documents every key); repeat it to lay each file
    /// over the one before. A file may name its own base with `extends = "PATH"`.
    #[arg(long, default_value = "deploy/local.toml")]
    pub config: Vec<PathBuf>,
    /// A few-minute budget: 200,000 env steps or 240 s, whichever first.
    #[arg(long)]
    pub quick: bool,
    /// Stop after this many env steps, or `none` for no such limit (overrides the
    /// file's `env_steps`; its other limits still apply, whichever comes first).
    #[arg(long, value_name = "N|none", value_parser = limit_flag::<u64>)]
    pub env_steps: Option<Limit<u64>>,
    /// Stop after this many seconds, or `none` for no such limit (overrides the file's
    /// `seconds`; its other limits still apply, whichever comes first).
    #[arg(long, value_name = "S|none", value_parser = limit_flag::<f64>)]
    pub seconds: Option<Limit<f64>>,
    /// One seed for the whole run: derives the actors', learner's and shards' seeds
    /// (overrides the file's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run folder (overrides the file).
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Folder of the role binaries (default: this binary's folder).
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Across hosts: this host's part of the fleet file's `[network]` (its name there).
    /// One command per host brings the fleet up (docs/hosts.md).
    #[arg(long)]
    pub host: Option<String>,
    /// Chaos: SIGKILL to a random role of the fleet every 30–90 s, on a schedule this
    /// seed fixes (the file's `[chaos]` section; docs/usage.md "Chaos").
    #[arg(long, value_name = "SEED")]
    pub chaos: Option<u64>,
}

/// A budget flag's value: a limit, or none (`none`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limit<T>(pub Option<T>);

fn limit_flag<T: crate::config::limit::Number>(s: &str) -> Result<Limit<T>, String> {
    crate::config::limit::parse(s).map(Limit)
}

#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub fleet: FleetArgs,
    /// Plain log lines instead of the progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Folder to write the role files into (deploy/k8s/base/config for the shipped
    /// manifests).
    pub dir: PathBuf,
    #[command(flatten)]
    pub fleet: FleetArgs,
}

impl FleetArgs {
    /// The fleet config: the files laid over each other, then the flags over them.
    pub fn load(&self) -> anyhow::Result<FleetConfig> {
        let mut cfg: FleetConfig = deadend_common::config::file::load_extending(&self.config)?;
        if self.quick {
            cfg.budget.env_steps = Some(200_000);
            cfg.budget.seconds = Some(240.0);
        }
        if let Some(Limit(n)) = self.env_steps {
            cfg.budget.env_steps = n;
        }
        if let Some(Limit(s)) = self.seconds {
            cfg.budget.seconds = s;
        }
        if let Some(s) = self.seed {
            cfg.seed = Some(s);
        }
        if let Some(d) = &self.run_dir {
            cfg.run_dir = d.clone();
        }
        if let Some(d) = &self.bin_dir {
            cfg.bin_dir = Some(d.clone());
        }
        if let Some(seed) = self.chaos {
            cfg.chaos.seed = Some(seed);
        }
        cfg.this_host = self.host.clone();
        Ok(cfg)
    }
}

const SUBCOMMANDS: [&str; 4] = ["run", "print-config", "render-pod-roles", "chaos-report"];

/// The command line in subcommand form. No subcommand means `run`; the old mode flags
/// `--print-config` and `--render-pod-roles DIR` become their subcommands, and the
/// second value says which, so the caller can warn that the spelling is deprecated.
pub fn modernise(args: Vec<OsString>) -> (Vec<OsString>, Option<&'static str>) {
    let first = args.get(1).and_then(|a| a.to_str());
    let explicit = match first {
        None => false,
        Some(s) => {
            SUBCOMMANDS.contains(&s) || matches!(s, "help" | "--help" | "-h" | "--version" | "-V")
        }
    };
    if explicit || first.is_some_and(|s| !s.starts_with('-')) {
        return (args, None);
    }
    let mut mode = "run";
    let mut dir: Option<OsString> = None;
    let mut rest = Vec::new();
    let mut it = args.iter().skip(1);
    while let Some(a) = it.next() {
        match a.to_str() {
            Some("--print-config") => mode = "print-config",
            Some("--render-pod-roles") => {
                mode = "render-pod-roles";
                dir = it.next().cloned();
            }
            Some(s) if s.starts_with("--render-pod-roles=") => {
                mode = "render-pod-roles";
                dir = Some(s["--render-pod-roles=".len()..].into());
            }
            _ => rest.push(a.clone()),
        }
    }
    let mut out = vec![args[0].clone(), mode.into()];
    out.extend(dir);
    out.extend(rest);
    let old = (mode != "run").then_some(mode);
    (out, old)
}

/// Parses the process's command line (old spellings included, with a warning).
pub fn parse() -> Cli {
    let (args, old) = modernise(std::env::args_os().collect());
    if let Some(mode) = old {
        eprintln!(
            "deadend-fleet: warning: --{mode} is deprecated and goes in the next release; \
             this is `deadend-fleet {mode} ...` (docs/usage.md \"Migration\")"
        );
    }
    Cli::parse_from(args)
}

/// Runs the parsed command line.
pub fn main_with(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::PrintConfig(a) => {
            print!("{}", toml::to_string_pretty(&a.load()?.resolved()?)?);
            Ok(())
        }
        Command::ChaosReport(a) => {
            print!("{}", crate::chaos_report::report(&a.run_dir)?);
            Ok(())
        }
        Command::RenderPodRoles(a) => {
            let cfg = a.fleet.load()?;
            for p in crate::role_specs::RoleSpecs::render_pod_roles(&cfg, &a.dir)? {
                println!("{}", p.display());
            }
            Ok(())
        }
        Command::Run(a) => {
            let cfg = a.fleet.load()?;
            let stop = deadend_common::net::lifecycle::stop_on_signals()?;
            let summary = crate::fleet::run(cfg, stop, !a.no_progress)?;
            println!("{}", crate::fleet::summary_table(&summary));
            println!("run folder: {}", summary.run_dir.display());
            if !summary.clean_shutdown {
                anyhow::bail!("some processes did not exit cleanly (see the logs)");
            }
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    fn modern(line: &str) -> (String, Option<&'static str>) {
        let args = line.split_whitespace().map(OsString::from).collect();
        let (out, old) = modernise(args);
        let words: Vec<String> = out
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect();
        (words.join(" "), old)
    }

    #[test]
    fn the_command_line_is_well_formed() {
        Cli::command().debug_assert();
    }

    #[test]
    fn no_subcommand_is_run_and_old_mode_flags_become_subcommands() {
        let cases = [
            ("f", "f run", None),
            (
                "f --config a.toml --seed 2",
                "f run --config a.toml --seed 2",
                None,
            ),
            ("f run --quick", "f run --quick", None),
            (
                "f print-config --config a",
                "f print-config --config a",
                None,
            ),
            ("f --help", "f --help", None),
            (
                "f --config a --print-config --seed 1",
                "f print-config --config a --seed 1",
                Some("print-config"),
            ),
            (
                "f --config k.toml --render-pod-roles out",
                "f render-pod-roles out --config k.toml",
                Some("render-pod-roles"),
            ),
            (
                "f --render-pod-roles=out --config k.toml",
                "f render-pod-roles out --config k.toml",
                Some("render-pod-roles"),
            ),
        ];
        for (line, want, old) in cases {
            assert_eq!(modern(line), (want.to_string(), old), "{line}");
        }
    }

    #[test]
    fn flags_override_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("base.toml");
        std::fs::write(&base, "seed = 5\n[budget]\nseconds = 60.0\n").unwrap();
        let cli = Cli::parse_from(["f", "print-config", "--config", base.to_str().unwrap()]);
        let Command::PrintConfig(a) = &cli.command else {
            panic!("not print-config: {cli:?}")
        };
        let cfg = a.load().unwrap();
        assert_eq!((cfg.seed, cfg.budget.seconds), (Some(5), Some(60.0)));
        // A bare command line as a user types it (no subcommand), parsed as `run`.
        let run = |flags: &[&str]| {
            let head = ["f", "--config", base.to_str().unwrap()];
            let line = head.iter().chain(flags);
            let (args, _) = modernise(line.map(OsString::from).collect());
            let Command::Run(a) = Cli::parse_from(args).command else {
                panic!("not run")
            };
            a
        };
        let a = run(&["--quick", "--seed", "9"]);
        let cfg = a.fleet.load().unwrap();
        assert_eq!(cfg.seed, Some(9));
        assert_eq!(
            (cfg.budget.env_steps, cfg.budget.seconds),
            (Some(200_000), Some(240.0))
        );
        assert!(a.fleet.load().is_ok());
        // `none` lifts the file's limit; the file's other limits stay.
        std::fs::write(&base, "[budget]\nenv_steps = 10\nseconds = 60.0\n").unwrap();
        let cfg = run(&["--env-steps", "none"]).fleet.load().unwrap();
        assert_eq!(
            (cfg.budget.env_steps, cfg.budget.seconds),
            (None, Some(60.0))
        );
        let e = Cli::try_parse_from(["f", "run", "--seconds", "soon"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("soon") && e.contains("none"), "{e}");
        let missing = Cli::parse_from(["f", "run", "--config", "/nonexistent/fleet.toml"]);
        let Command::Run(a) = missing.command else {
            panic!("not run")
        };
        let err = format!("{:#}", a.fleet.load().unwrap_err());
        assert!(err.contains("/nonexistent/fleet.toml"), "{err}");
    }
}
