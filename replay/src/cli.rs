//! The `deadend-replay` command line: flags over an optional TOML config.

use crate::service::{self, ServiceConfig};
use anyhow::Context;
use clap::Parser;
use deadend_common::config::replay::SamplerKind;
use deadend_common::config::transport::TransportFlags;
use deadend_common::net::lifecycle::{self, ShardEvent, ShardReady, ShardStopped};
use std::path::PathBuf;

/// One shard of deadend's replay service. Actor `a` sends its transitions to shard
/// `a mod S`; the learner samples every shard in proportion to its size. Flags override
/// the TOML config, which overrides the built-in defaults. On start the process prints
/// one JSON line `{"event":"ready",...}` with its metrics address; SIGTERM or Ctrl-C
/// writes a final checkpoint and exits 0.
#[derive(Debug, Parser, serde::Serialize)]
#[command(name = "deadend-replay", version)]
pub struct Cli {
    /// TOML file with a `ServiceConfig` (see docs/replay.md); flags below override it.
    #[arg(long)]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    /// This shard's index I, 0 ≤ I < S.
    #[arg(long)]
    pub shard: Option<u32>,
    /// Number of shards S in the service.
    #[arg(long)]
    pub shards: Option<u32>,
    /// Transitions this shard holds (FIFO eviction beyond it).
    #[arg(long)]
    #[serde(rename = "storage.capacity")]
    pub capacity: Option<usize>,
    /// Items per sample batch until the learner asks for another size.
    #[arg(long)]
    #[serde(rename = "storage.batch_size")]
    pub batch_size: Option<usize>,
    /// `uniform` (the paper's) or `prioritized` (α 0.6, β 0.4 unless the config says otherwise).
    #[arg(long, value_enum)]
    #[serde(rename = "storage.sampler.kind")]
    pub sampler: Option<SamplerKind>,
    /// Transitions stored before the first sample.
    #[arg(long)]
    #[serde(rename = "storage.rate_limiter.min_size_to_sample")]
    pub min_size: Option<u64>,
    /// Target samples per inserted transition.
    #[arg(long)]
    #[serde(rename = "storage.rate_limiter.samples_per_insert")]
    pub samples_per_insert: Option<f64>,
    /// Allowed drift from the target ratio, in samples.
    #[arg(long)]
    #[serde(rename = "storage.rate_limiter.error_buffer")]
    pub error_buffer: Option<f64>,
    #[command(flatten)]
    #[serde(flatten)]
    pub transport: TransportFlags,
    /// Folder for checkpoints; restored from on start when a checkpoint is there.
    #[arg(long)]
    #[serde(rename = "checkpoint.dir")]
    pub checkpoint_dir: Option<PathBuf>,
    /// Seconds between periodic checkpoints (0: only on shutdown).
    #[arg(long)]
    #[serde(rename = "checkpoint.interval_s")]
    pub checkpoint_interval: Option<f64>,
    /// Log every stored batch before acknowledging it, so stored batches survive
    /// kill -9 (replayed on start, truncated at each checkpoint; with --checkpoint-dir;
    /// on by default, `--write-ahead-log false` turns it off).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    #[serde(rename = "checkpoint.write_ahead_log")]
    pub write_ahead_log: Option<bool>,
    /// Write the acknowledged-transition ledger, checked after each restart against what
    /// was restored (docs/replay.md "Ledger"; needs --checkpoint-dir).
    #[arg(long, num_args = 0..=1, default_missing_value = "true", value_name = "BOOL")]
    #[serde(rename = "checkpoint.ledger")]
    pub ledger: Option<bool>,
    /// Address of the Prometheus `/metrics` endpoint (default 127.0.0.1, free port).
    #[arg(long)]
    pub metrics_addr: Option<String>,
    /// Seed of the sampling RNG.
    #[arg(long)]
    pub seed: Option<u64>,
}

impl Cli {
    /// The config these flags describe: the defaults, the file over them, the flags
    /// over both.
    pub fn config(&self) -> anyhow::Result<ServiceConfig> {
        let cfg: ServiceConfig = deadend_common::config::file::load_layered(
            &ServiceConfig::default(),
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
    let shard = cfg.shard;
    let summary = service::run(
        cfg,
        stop,
        Some(Box::new(move |metrics, restored| {
            lifecycle::announce(&ShardEvent::Ready(ShardReady {
                shard,
                metrics,
                restored,
            }));
        })),
    )?;
    lifecycle::announce(&ShardEvent::Stopped(ShardStopped {
        shard,
        size: summary.size,
        inserts: summary.inserts,
        samples: summary.samples,
        checkpoints: summary.checkpoints,
        batches: summary.batches,
        dropped_batches: summary.dropped_batches,
    }));
    Ok(())
}
