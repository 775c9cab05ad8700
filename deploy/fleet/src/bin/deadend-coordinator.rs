//! `deadend-coordinator`: the curriculum coordinator as a process of its own, for fleets
//! whose roles run as separate pods (deploy/k8s). `deadend-fleet` runs the same
//! coordinator inside itself.

#![forbid(unsafe_code)]

use clap::Parser;
use deadend_common::config::coordinator::CoordinatorConfig;
use deadend_common::net::lifecycle::{Event, Up, announce};
use deadend_common::net::metrics::{RoleMetrics, names::curriculum as n};
use deadend_common::net::metrics_http::MetricsServer;
use std::path::PathBuf;
use std::time::Duration;

/// Takes every actor's episode reports, decides the training tier for the whole fleet
/// (next tier at the threshold's goal rate over the window) and announces it to every
/// actor a few times a second. Keeps the tier reached in STATE_DIR/curriculum.json, so
/// that a restart goes on from it.
#[derive(Debug, Parser, serde::Serialize)]
#[command(name = "deadend-coordinator", version)]
struct Flags {
    /// TOML file with a CoordinatorConfig (`[curriculum]`, `[transport]`, `state_dir`,
    /// `metrics_addr`).
    #[arg(long)]
    #[serde(skip)]
    config: Option<PathBuf>,
    #[command(flatten)]
    #[serde(flatten)]
    transport: deadend_common::config::transport::TransportFlags,
    /// Folder of curriculum.json (the tier reached).
    #[arg(long)]
    state_dir: Option<PathBuf>,
    /// Address of /metrics (default 127.0.0.1 with a free port).
    #[arg(long)]
    metrics_addr: Option<String>,
}

fn main() -> std::process::ExitCode {
    deadend_common::init_logging();
    match run(Flags::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("deadend-coordinator: error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

fn run(flags: Flags) -> anyhow::Result<()> {
    let cfg: CoordinatorConfig = deadend_common::config::file::load_layered(
        &CoordinatorConfig::default(),
        flags.config.as_deref(),
        &flags,
    )?;
    let mut curriculum = cfg.curriculum;
    if let Some(dir) = &cfg.state_dir {
        std::fs::create_dir_all(dir)?;
        if let Some(t) = deadend_fleet::run_folder::saved_tier(dir)? {
            tracing::info!(tier = t.name(), "curriculum resumes at its saved tier");
            curriculum.start = t;
        }
    }
    let stop = deadend_common::net::lifecycle::stop_on_signals()?;
    let coordinator =
        deadend_fleet::coordinator::Coordinator::start(&cfg.transport, curriculum, stop.clone())?;
    let metrics = RoleMetrics::new("coordinator", &[])?;
    let (tier, episodes) = (metrics.int_gauge(n::TIER)?, metrics.int_gauge(n::EPISODES)?);
    let (goal, window) = (
        metrics.gauge(n::GOAL_RATE)?,
        metrics.gauge(n::WINDOW_GOAL_RATE)?,
    );
    let server = MetricsServer::start(&cfg.metrics_addr, metrics.registry.clone())?;
    announce(&Event::<Up, ()>::Ready(Up {
        metrics: server.addr(),
    }));
    let mut saved = curriculum.start;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(200));
        let s = coordinator.stats();
        tier.set(s.tier.index() as i64);
        episodes.set(s.episodes as i64);
        goal.set(s.recent_goal_rate);
        window.set(s.window_goal_rate);
        if let Some(dir) = cfg.state_dir.as_ref().filter(|_| s.tier != saved) {
            deadend_fleet::run_folder::save_tier(dir, s.tier.name())?;
            saved = s.tier;
        }
    }
    let s = coordinator.join()?;
    announce(&Event::<Up, serde_json::Value>::Stopped(
        serde_json::json!({ "episodes": s.episodes, "tier": s.tier.name() }),
    ));
    Ok(())
}
