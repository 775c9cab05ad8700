//! `deadend-fleet --config deploy/local.toml [--quick]`: see deploy/fleet/src/fleet.rs.

#![forbid(unsafe_code)]

use clap::Parser;
use deadend_fleet::config::FleetConfig;
use std::path::PathBuf;

/// Starts a local deadend training fleet (replay shards, the SAC learner, actors and the
/// curriculum coordinator) from a TOML file, restarts processes that die, prints live
/// progress, and on Ctrl-C or when the budget is spent stops the actors, then the
/// learner and the shards (both checkpoint), and prints a summary table.
#[derive(Debug, Parser)]
#[command(name = "deadend-fleet", version)]
struct Cli {
    /// Fleet file (deploy/local.toml documents every key); repeat it to lay each file
    /// over the one before. A file may name its own base with `extends = "PATH"`.
    #[arg(long, default_value = "deploy/local.toml")]
    config: Vec<PathBuf>,
    /// A few-minute budget: 200,000 env steps or 240 s, whichever first.
    #[arg(long)]
    quick: bool,
    /// Stop after this many env steps (overrides the file).
    #[arg(long)]
    env_steps: Option<u64>,
    /// Stop after this many seconds (overrides the file).
    #[arg(long)]
    seconds: Option<f64>,
    /// One seed for the whole run: derives the actors', learner's and shards' seeds
    /// (overrides the file's `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Run folder (overrides the file).
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Folder of the role binaries (default: this binary's folder).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// Plain log lines instead of the progress bar.
    #[arg(long)]
    no_progress: bool,
    /// Across hosts: start this host's part of the fleet file's `[network]` (its name
    /// there). One command per host brings the fleet up (docs/hosts.md).
    #[arg(long)]
    host: Option<String>,
    /// Write the role files of a fleet whose roles run as pods (deploy/k8s/base/config:
    /// router, shard, learner, coordinator, actor, evaluator) into this folder, and
    /// start nothing. The fleet file needs `namespace` and `[network] router`.
    #[arg(long, value_name = "DIR")]
    render_pod_roles: Option<PathBuf>,
    /// Print the fleet config fully resolved (its bases, the other flags and every
    /// default filled in) as TOML, and start nothing.
    #[arg(long)]
    print_config: bool,
}

fn main() -> std::process::ExitCode {
    deadend_common::init_logging();
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("deadend-fleet: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let mut cfg: FleetConfig = deadend_common::config::file::load_extending(&cli.config)?;
    if cli.quick {
        cfg.budget.env_steps = Some(200_000);
        cfg.budget.seconds = Some(240.0);
    }
    if let Some(n) = cli.env_steps {
        cfg.budget.env_steps = Some(n);
    }
    if let Some(s) = cli.seconds {
        cfg.budget.seconds = Some(s);
    }
    if let Some(s) = cli.seed {
        cfg.seed = Some(s);
    }
    if let Some(d) = cli.run_dir {
        cfg.run_dir = d;
    }
    if let Some(d) = cli.bin_dir {
        cfg.bin_dir = Some(d);
    }
    cfg.this_host = cli.host;
    if cli.print_config {
        print!("{}", toml::to_string_pretty(&cfg.resolved()?)?);
        return Ok(());
    }
    if let Some(dir) = &cli.render_pod_roles {
        for p in deadend_fleet::role_specs::RoleSpecs::render_pod_roles(&cfg, dir)? {
            println!("{}", p.display());
        }
        return Ok(());
    }
    let stop = deadend_common::net::lifecycle::stop_on_signals()?;
    let summary = deadend_fleet::fleet::run(cfg, stop, !cli.no_progress)?;
    println!("{}", deadend_fleet::fleet::summary_table(&summary));
    println!("run folder: {}", summary.run_dir.display());
    if !summary.clean_shutdown {
        anyhow::bail!("some processes did not exit cleanly (see the logs)");
    }
    Ok(())
}
