//! The `deadend-actor` command line: flags over an optional TOML config.

use crate::config::ActorConfig;
use crate::service;
use anyhow::Context;
use clap::Parser;
use deadend_common::net::lifecycle::{self, ActorEvent, ActorReady, ActorStopped};
use deadend_common::net::transport::{Backend, ZenohMode};
use deadend_common::world::scenario::Tier;
use std::path::PathBuf;

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum TierArg {
    Easy,
    Medium,
    Hard,
}

/// One actor of deadend's training fleet: steps `--envs` simulators on training dead
/// ends, acts with the newest policy the learner broadcasts (uniform random during
/// warm-up) and sends transitions to shard `actor-id mod shards`. Flags override the
/// TOML config, which overrides the built-in defaults (docs/actor.md). Prints
/// `{"event":"ready",...}` when up and `{"event":"stopped",...}` after SIGTERM, Ctrl-C
/// or `--max-steps`.
#[derive(Debug, Parser)]
#[command(name = "deadend-actor", version)]
pub struct Cli {
    /// TOML file with an `ActorConfig`; flags below override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// This actor's number A (its transitions go to shard A mod S).
    #[arg(long)]
    pub actor_id: Option<u32>,
    /// Number of replay shards S.
    #[arg(long)]
    pub shards: Option<u32>,
    /// Environments stepped together.
    #[arg(long)]
    pub envs: Option<usize>,
    /// Master seed of the training scenarios and of the action noise.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Env steps of uniformly random actions before the policy acts.
    #[arg(long)]
    pub warmup_steps: Option<u64>,
    /// Envs 0..K act with the mean action (as the evaluator does) instead of a sample.
    #[arg(long)]
    pub deterministic_envs: Option<usize>,
    /// Transitions per batch sent to the shard.
    #[arg(long)]
    pub batch_size: Option<usize>,
    /// Tier to start at until the coordinator announces one.
    #[arg(long, value_enum)]
    pub tier: Option<TierArg>,
    /// Stop after this many env steps.
    #[arg(long)]
    pub max_steps: Option<u64>,
    /// Folder for MCAP recordings of env 0's episodes.
    #[arg(long)]
    pub record_dir: Option<PathBuf>,
    /// Record every K-th episode of env 0.
    #[arg(long)]
    pub record_every: Option<u64>,
    /// Transport: `ipc` (iceoryx2, this host) or `zenoh` (TCP).
    #[arg(long, value_enum)]
    pub backend: Option<Backend>,
    /// Topic prefix; separate runs on one host use different ones.
    #[arg(long)]
    pub namespace: Option<String>,
    /// zenoh mode (`peer` or `client`).
    #[arg(long, value_enum)]
    pub zenoh_mode: Option<ZenohMode>,
    /// zenoh endpoint to listen on (repeatable).
    #[arg(long)]
    pub listen: Vec<String>,
    /// zenoh endpoint to connect to, e.g. a shard's tcp/127.0.0.1:7447 (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Address of the Prometheus `/metrics` endpoint (default 127.0.0.1, free port).
    #[arg(long)]
    pub metrics_addr: Option<String>,
}

impl Cli {
    /// The config these flags describe.
    pub fn config(&self) -> anyhow::Result<ActorConfig> {
        let mut cfg: ActorConfig = deadend_common::config_file::load(self.config.as_deref())?;
        macro_rules! set {
            ($flag:expr, $field:expr) => {
                if let Some(v) = $flag.clone() {
                    $field = v;
                }
            };
        }
        set!(self.actor_id, cfg.actor_id);
        set!(self.shards, cfg.shards);
        set!(self.envs, cfg.envs);
        set!(self.seed, cfg.seed);
        set!(self.warmup_steps, cfg.warmup_steps);
        set!(self.deterministic_envs, cfg.deterministic_envs);
        set!(self.batch_size, cfg.batch_size);
        set!(self.record_every, cfg.record.every);
        set!(self.backend, cfg.transport.backend);
        set!(self.namespace, cfg.transport.namespace);
        set!(self.zenoh_mode, cfg.transport.zenoh.mode);
        set!(self.metrics_addr, cfg.metrics_addr);
        if let Some(t) = self.tier {
            cfg.tier = match t {
                TierArg::Easy => Tier::Easy,
                TierArg::Medium => Tier::Medium,
                TierArg::Hard => Tier::Hard,
            };
        }
        if self.max_steps.is_some() {
            cfg.max_steps = self.max_steps;
        }
        if let Some(d) = &self.record_dir {
            cfg.record.dir = Some(d.clone());
        }
        if !self.listen.is_empty() {
            cfg.transport.zenoh.listen = self.listen.clone();
        }
        if !self.connect.is_empty() {
            cfg.transport.zenoh.connect = self.connect.clone();
        }
        cfg.validate()?;
        Ok(cfg)
    }
}

/// Runs the command line; the exit code is 0 after a clean shutdown.
pub fn main_with(cli: Cli) -> anyhow::Result<()> {
    let cfg = cli.config()?;
    let stop = lifecycle::stop_on_signals().context("cannot install signal handler")?;
    let actor = cfg.actor_id;
    let s = service::run(
        cfg,
        stop,
        Some(Box::new(move |metrics| {
            lifecycle::announce(&ActorEvent::Ready(ActorReady { actor, metrics }));
        })),
    )?;
    lifecycle::announce(&ActorEvent::Stopped(ActorStopped {
        actor,
        env_steps: s.env_steps,
        episodes: s.episodes,
        goals: s.goals,
        batches_sent: s.batches_sent,
        batches_undelivered: s.batches_undelivered,
        policy_version: s.policy_version,
        tier: s.tier.name().into(),
        recorded: s.recorded.len(),
    }));
    Ok(())
}
