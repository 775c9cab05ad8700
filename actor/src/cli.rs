//! The `deadend-actor` command line: flags over an optional TOML config.

use crate::config::ActorConfig;
use crate::service;
use anyhow::Context;
use clap::Parser;
use deadend_common::config::transport::TransportFlags;
use deadend_common::net::lifecycle::{self, ActorEvent, ActorReady, ActorStopped};
use deadend_common::world::scenario::Tier;
use std::path::PathBuf;

/// One actor of deadend's training fleet: steps `--envs` simulators on training dead
/// ends, acts with the newest policy the learner broadcasts (uniform random during
/// warm-up) and sends transitions to shard `actor-id mod shards`. Flags override the
/// TOML config, which overrides the built-in defaults (docs/actor.md). Prints
/// `{"event":"ready",...}` when up and `{"event":"stopped",...}` after SIGTERM, Ctrl-C
/// or `--max-steps`.
#[derive(Debug, Parser, serde::Serialize)]
#[command(name = "deadend-actor", version)]
pub struct Cli {
    /// TOML file with an `ActorConfig`; flags below override it.
    #[arg(long)]
    #[serde(skip)]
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
    pub tier: Option<Tier>,
    /// Stop after this many env steps.
    #[arg(long)]
    pub max_steps: Option<u64>,
    /// Folder for MCAP recordings of env 0's episodes.
    #[arg(long)]
    #[serde(rename = "record.dir")]
    pub record_dir: Option<PathBuf>,
    /// Record every K-th episode of env 0.
    #[arg(long)]
    #[serde(rename = "record.every")]
    pub record_every: Option<u64>,
    #[command(flatten)]
    #[serde(flatten)]
    pub transport: TransportFlags,
    /// Address of the Prometheus `/metrics` endpoint (default 127.0.0.1, free port).
    #[arg(long)]
    pub metrics_addr: Option<String>,
}

impl Cli {
    /// The config these flags describe: the defaults, the file over them, the flags
    /// over both.
    pub fn config(&self) -> anyhow::Result<ActorConfig> {
        let cfg: ActorConfig = deadend_common::config::file::load_layered(
            &ActorConfig::default(),
            self.config.as_deref(),
            self,
        )?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use deadend_common::net::transport::{Backend, ZenohMode};

    #[test]
    fn every_flag_sets_its_config_key_over_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("actor.toml");
        std::fs::write(
            &file,
            "envs = 3\nseed = 5\n[pool]\nsize = 9\n[transport]\nnamespace = \"file\"\n",
        )
        .unwrap();
        let path = file.to_str().unwrap();
        let cli = Cli::try_parse_from([
            "deadend-actor",
            "--config",
            path,
            "--actor-id",
            "3",
            "--shards",
            "2",
            "--seed",
            "11",
            "--warmup-steps",
            "7",
            "--deterministic-envs",
            "1",
            "--batch-size",
            "64",
            "--tier",
            "hard",
            "--max-steps",
            "100",
            "--record-dir",
            "rec",
            "--record-every",
            "4",
            "--backend",
            "zenoh",
            "--zenoh-mode",
            "client",
            "--connect",
            "tcp/127.0.0.1:7447",
            "--metrics-addr",
            "127.0.0.1:9100",
        ])
        .unwrap();
        let c = cli.config().unwrap();
        assert_eq!((c.envs, c.pool.size), (3, 9), "the file's keys stay");
        assert_eq!(c.transport.namespace, "file");
        assert_eq!((c.actor_id, c.shards, c.seed), (3, 2, 11), "flags win");
        assert_eq!(
            (c.warmup_steps, c.deterministic_envs, c.batch_size),
            (7, 1, 64)
        );
        assert_eq!((c.tier, c.max_steps), (Tier::Hard, Some(100)));
        assert_eq!(c.record.dir, Some(PathBuf::from("rec")));
        assert_eq!(c.record.every, 4);
        assert_eq!(c.transport.backend, Backend::Zenoh);
        assert_eq!(c.transport.zenoh.mode, ZenohMode::Client);
        assert_eq!(c.transport.zenoh.connect, vec!["tcp/127.0.0.1:7447"]);
        assert!(c.transport.zenoh.listen.is_empty());
        assert_eq!(c.metrics_addr, "127.0.0.1:9100");
        // No flags, no file: the defaults.
        let bare = Cli::try_parse_from(["deadend-actor"]).unwrap();
        assert_eq!(bare.config().unwrap(), ActorConfig::default());
        // A setting that cannot work is refused by name.
        let bad =
            Cli::try_parse_from(["deadend-actor", "--envs", "2", "--deterministic-envs", "3"])
                .unwrap();
        let e = bad.config().unwrap_err().to_string();
        assert!(e.contains("deterministic_envs"), "{e}");
    }
}
