//! A replay shard's settings (`deadend-replay --config`): its place in the service, its
//! storage, sampler and rate limiter, and its checkpoints. The checkpoint *file* stays
//! the replay crate's own format.

use super::transport::TransportConfig;
use super::{ConfigError, DEFAULT_METRICS_ADDR};
use crate::wire::sample_batch::sample_batch_len;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Checkpoint settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CheckpointConfig {
    /// Folder for `shard-I.ckpt` (none: no checkpoints, nothing restored).
    pub dir: Option<PathBuf>,
    /// Seconds between periodic checkpoints (300; 0 turns periodic ones off, the one on
    /// shutdown is still written).
    pub interval_s: f64,
    /// With `dir`, append every stored batch to a write-ahead log in `DIR/wal-I/` before
    /// it is acknowledged, replayed on start and truncated at each checkpoint, so that
    /// what actors were told is stored survives kill -9, and a stop on SIGTERM needs no
    /// checkpoint of the whole ring, only the log's last fsync (true; false: a crash loses
    /// what came in since the last checkpoint, and a stop writes the ring: 1.6–2.4 s for
    /// a million transitions, docs/replay.md). Without `dir` there is nothing to log
    /// beside, and nothing is restored either.
    pub write_ahead_log: bool,
    /// Seconds between fsyncs of the log (1.0; 0: every batch), which bounds what a
    /// power loss, rather than a crash, takes.
    pub fsync_interval_s: f64,
    /// Write the acknowledged-transition ledger in `DIR/ledger-I/` (false): a line per
    /// batch before it is acknowledged, which a restarted shard checks against what it
    /// restored (docs/replay.md "Ledger"; chaos runs turn it on). Needs `dir`.
    pub ledger: bool,
}

impl Default for CheckpointConfig {
    fn default() -> Self {
        Self {
            dir: None,
            interval_s: 300.0,
            write_ahead_log: true,
            fsync_interval_s: 1.0,
            ledger: false,
        }
    }
}

/// Everything one shard process needs; every default is the value shown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServiceConfig {
    /// This shard's index I (0).
    pub shard: u32,
    /// Shards S in the service (1). Actor `a` writes to shard `a mod S`.
    pub shards: u32,
    pub storage: ShardConfig,
    pub transport: TransportConfig,
    pub checkpoint: CheckpointConfig,
    /// Where `/metrics` is served ("127.0.0.1:0": loopback, a free port, announced on
    /// stdout).
    pub metrics_addr: String,
    /// Seed of the sampling RNG (1000; a fleet's shard I uses this + I).
    pub seed: u64,
    /// Transition batches taken in per loop turn before the learner is served (64), so
    /// a flood of inserts never starves sampling.
    pub max_batches_per_turn: usize,
}

impl Default for ServiceConfig {
    fn default() -> Self {
        Self {
            shard: 0,
            shards: 1,
            storage: ShardConfig::default(),
            transport: TransportConfig::default(),
            checkpoint: CheckpointConfig::default(),
            metrics_addr: DEFAULT_METRICS_ADDR.into(),
            seed: 1000,
            max_batches_per_turn: 64,
        }
    }
}

impl ServiceConfig {
    /// Refuses settings the service cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: String| ConfigError::new("replay", m);
        if self.shards == 0 {
            return Err(bad("shards must be ≥ 1".into()));
        }
        if self.shard >= self.shards {
            return Err(bad(format!(
                "shard {} is out of range for {} shards",
                self.shard, self.shards
            )));
        }
        if self.storage.capacity == 0 {
            return Err(bad("storage.capacity must be ≥ 1".into()));
        }
        if self.storage.batch_size == 0 || self.storage.batch_size > self.storage.capacity {
            return Err(bad(format!(
                "storage.batch_size {} must be between 1 and the capacity {}",
                self.storage.batch_size, self.storage.capacity
            )));
        }
        if sample_batch_len(self.storage.batch_size) > self.transport.max_message_bytes {
            return Err(bad(format!(
                "a sample batch of {} items ({} bytes) exceeds transport.max_message_bytes {}",
                self.storage.batch_size,
                sample_batch_len(self.storage.batch_size),
                self.transport.max_message_bytes
            )));
        }
        if !(self.checkpoint.interval_s >= 0.0 && self.checkpoint.interval_s.is_finite()) {
            return Err(bad("checkpoint.interval_s must be ≥ 0".into()));
        }
        let fsync = self.checkpoint.fsync_interval_s;
        if !(fsync >= 0.0 && fsync.is_finite()) {
            return Err(bad(format!(
                "checkpoint.fsync_interval_s must be a number of seconds ≥ 0, not {fsync}"
            )));
        }
        if self.checkpoint.ledger && self.checkpoint.dir.is_none() {
            return Err(bad(
                "checkpoint.ledger needs checkpoint.dir (the ledger lives beside the checkpoint)"
                    .into(),
            ));
        }
        if self.max_batches_per_turn == 0 {
            return Err(bad("max_batches_per_turn must be ≥ 1".into()));
        }
        Ok(())
    }

    /// The write-ahead log's folder, when it is on.
    pub fn wal_dir(&self) -> Option<PathBuf> {
        let dir = self.checkpoint.dir.as_ref()?;
        self.checkpoint
            .write_ahead_log
            .then(|| dir.join(format!("wal-{}", self.shard)))
    }

    /// The acknowledged-transition ledger's folder, when it is on.
    pub fn ledger_dir(&self) -> Option<PathBuf> {
        let dir = self.checkpoint.dir.as_ref()?;
        self.checkpoint
            .ledger
            .then(|| dir.join(format!("ledger-{}", self.shard)))
    }

    pub fn checkpoint_path(&self) -> Option<PathBuf> {
        self.checkpoint
            .dir
            .as_ref()
            .map(|d| d.join(format!("shard-{}.ckpt", self.shard)))
    }
}

/// Shard settings; every default is the value shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShardConfig {
    /// Transitions kept (1,000,000, the paper's replay size).
    pub capacity: usize,
    /// Learner batch size the limiter is checked against (256).
    pub batch_size: usize,
    pub sampler: SamplerConfig,
    pub rate_limiter: RateLimiterConfig,
}

impl Default for ShardConfig {
    fn default() -> Self {
        Self {
            capacity: 1_000_000,
            batch_size: 256,
            sampler: SamplerConfig::Uniform,
            rate_limiter: RateLimiterConfig::default(),
        }
    }
}

/// Sampling strategy, chosen by config.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum SamplerConfig {
    /// Every stored transition equally likely (the paper's).
    #[default]
    Uniform,
    /// Proportional prioritized replay; Ape-X values: α 0.6, β 0.4.
    Prioritized {
        /// Priority exponent α (0.6).
        #[serde(default = "default_alpha")]
        alpha: f64,
        /// Importance-weight exponent β (0.4).
        #[serde(default = "default_beta")]
        beta: f64,
        /// Added to |TD error| so no item starves (default 1e-6).
        #[serde(default = "default_epsilon")]
        epsilon: f64,
    },
}

fn default_epsilon() -> f64 {
    1e-6
}

impl SamplerConfig {
    /// Prioritized with its defaults (Ape-X's α 0.6, β 0.4; ε 1e-6).
    pub fn prioritized() -> Self {
        SamplerConfig::Prioritized {
            alpha: default_alpha(),
            beta: default_beta(),
            epsilon: default_epsilon(),
        }
    }
}

fn default_alpha() -> f64 {
    0.6
}

fn default_beta() -> f64 {
    0.4
}

/// The sampler's kind alone, as the command line and the fleet file name it; its
/// parameters keep the config's values (or their defaults).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum SamplerKind {
    /// Every stored transition equally likely (the paper's).
    #[default]
    Uniform,
    /// Proportional prioritized replay (α 0.6, β 0.4 unless the config says otherwise).
    Prioritized,
}

/// Rate-limiter settings; every default is the value shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RateLimiterConfig {
    /// Inserts before the first sample (5,000; at most the capacity).
    pub min_size_to_sample: u64,
    /// Target samples per insert, counting items, not batches (spi; 8.0 = batch 256 per
    /// 32 inserted transitions).
    pub samples_per_insert: f64,
    /// Allowed drift from the target, in samples (default 25,600: 100 batches of 256).
    pub error_buffer: f64,
}

impl Default for RateLimiterConfig {
    fn default() -> Self {
        Self {
            min_size_to_sample: 5_000,
            samples_per_insert: 8.0,
            error_buffer: 25_600.0,
        }
    }
}
