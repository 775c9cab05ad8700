//! The actor's settings (`deadend-actor --config`): which shard it feeds, how many
//! environments it steps, what it trains on and where it records.

use super::transport::TransportConfig;
use super::{ConfigError, DEFAULT_METRICS_ADDR};
use crate::pool::PoolConfig;
use crate::sim::conditions::RobotConditions;
use crate::sim::env::EnvConfig;
use crate::world::generator::GeneratorConfig;
use crate::world::scenario::Tier;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Episode recording to MCAP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecordConfig {
    /// Folder for `actor-A-I-episode-N.mcap` files (I: the actor's incarnation, in hex;
    /// none: no recording).
    pub dir: Option<PathBuf>,
    /// Record env 0's every K-th episode (500).
    pub every: u64,
}

/// What actors train in unless told otherwise: the simulator's defaults with the
/// on-board observation `clearance-commands` (the scan as 36 clearances from the body,
/// the last two commands sent, the measured motion and the blocked-step count), the
/// `progress` reward's blocked step at −5 (the kind's own is −3) and the real robot's
/// conditions of [`training_conditions`]. Chosen on the selection slices at three seeds
/// (docs/experiments/2026-12-23-robot.md; the observation and reward before it:
/// 2026-12-21-clearance-contact-observation.md, 2026-12-22-collision-5.md). Evaluation
/// keeps the simulator's own defaults (the ideal robot) and feeds a policy the
/// observation its checkpoint names.
pub fn training_env() -> EnvConfig {
    let mut env = EnvConfig {
        observation: crate::sim::observation::Variant::ClearanceCommands,
        conditions: training_conditions(),
        ..EnvConfig::default()
    };
    env.reward.collision = Some(TRAINING_COLLISION);
    env
}

/// The conditions actors train under: each episode draws every condition of the
/// `robot` profile between off and the profile's value, a quarter of the episodes the
/// ideal robot, with the ranges ramped in from 150,000 to 450,000 env steps of each
/// actor, after the ideal robot is learnt (docs/experiments/2026-12-23-robot.md "The
/// finalist for 30 minutes").
pub fn training_conditions() -> RobotConditions {
    RobotConditions {
        randomise: true,
        ideal_share: 0.25,
        ramp_start_steps: 150_000,
        ramp_steps: 300_000,
        ..RobotConditions::robot()
    }
}

/// The blocked-step penalty actors train with under the `progress` reward.
pub const TRAINING_COLLISION: f64 = -5.0;

impl Default for RecordConfig {
    fn default() -> Self {
        Self {
            dir: None,
            every: 500,
        }
    }
}

/// Everything an actor process needs; every default is the value shown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActorConfig {
    /// This actor's number; its transitions go to shard `actor_id mod shards` (0).
    pub actor_id: u32,
    /// Replay shards in the service (1).
    pub shards: u32,
    /// Environments stepped together (16).
    pub envs: usize,
    /// Master seed of the training stream; each actor draws its own indices from it (1).
    pub seed: u64,
    /// Env steps (summed over envs) of uniformly random actions before acting with the
    /// policy (5,000). The policy is also not used before the first weights arrive.
    pub warmup_steps: u64,
    /// Envs 0..K act with the policy's mean action tanh(μ(s)), as the evaluator does,
    /// instead of a sample, so that replay holds the states a deterministic policy
    /// reaches, its repeated blocked moves included (0: every env samples).
    pub deterministic_envs: usize,
    /// Transitions per batch sent to the shard (256).
    pub batch_size: usize,
    /// Longest wait for room in a full shard queue before a batch is dropped (and
    /// counted), s (2.0). The wait is how the shard's rate limiter paces actors.
    pub send_wait_max_s: f64,
    /// Over zenoh: transition batches in flight that the shard has not acknowledged
    /// (`acks/I`) before the actor waits, as it waits for a full queue on iceoryx2 (4).
    /// A shard silent for a second gets one batch a second anyway, so a restarted shard
    /// is found again.
    pub ack_window: u32,
    /// Tier to start at until the coordinator announces one (easy).
    pub tier: Tier,
    /// Stop after this many env steps (none: until SIGTERM).
    pub max_steps: Option<u64>,
    /// At most this many env steps a second, summed over the envs (none: as fast as it
    /// can). Many actors on few cores: paced, they leave the learner its share of the
    /// CPU instead of stepping episodes whose batches the shard's limiter refuses.
    pub max_steps_per_s: Option<f64>,
    pub pool: PoolConfig,
    pub record: RecordConfig,
    /// The simulator it trains in ([`training_env`]: `clearance-commands`, blocked step −5,
    /// the `robot` profile randomised and ramped in).
    pub env: EnvConfig,
    pub generator: GeneratorConfig,
    pub transport: TransportConfig,
    /// `/metrics` address ("127.0.0.1:0").
    pub metrics_addr: String,
}

impl Default for ActorConfig {
    fn default() -> Self {
        Self {
            actor_id: 0,
            shards: 1,
            envs: 16,
            seed: 1,
            warmup_steps: 5_000,
            deterministic_envs: 0,
            batch_size: 256,
            send_wait_max_s: 2.0,
            ack_window: 4,
            tier: Tier::Easy,
            max_steps: None,
            max_steps_per_s: None,
            pool: PoolConfig::default(),
            record: RecordConfig::default(),
            env: training_env(),
            generator: GeneratorConfig::default(),
            transport: TransportConfig::default(),
            metrics_addr: DEFAULT_METRICS_ADDR.into(),
        }
    }
}

impl ActorConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: String| Err(ConfigError::new("actor", m));
        if self.shards == 0 {
            return bad("shards must be ≥ 1".into());
        }
        if self.envs == 0 {
            return bad("envs must be ≥ 1".into());
        }
        if self.ack_window == 0 {
            return bad("ack_window must be ≥ 1".into());
        }
        if let Some(r) = self.max_steps_per_s
            && !(r.is_finite() && r > 0.0)
        {
            return bad(format!("max_steps_per_s {r} must be a positive number"));
        }
        if self.deterministic_envs > self.envs {
            return bad(format!(
                "deterministic_envs {} must be ≤ envs {}",
                self.deterministic_envs, self.envs
            ));
        }
        if self.pool.size == 0 {
            return bad("pool.size must be ≥ 1".into());
        }
        if !(0.0..=1.0).contains(&self.pool.review) {
            return bad(format!(
                "pool.review {} must be a fraction in [0, 1]",
                self.pool.review
            ));
        }
        // Training under a real robot's conditions (domain randomisation) is allowed;
        // values no robot has are not.
        self.env
            .conditions
            .validate()
            .map_err(|e| ConfigError::new("actor", format!("env.{e}")))?;
        let max = crate::wire::batch_len(self.batch_size);
        if self.batch_size == 0 || max > self.transport.max_message_bytes {
            return bad(format!(
                "batch_size {} must be ≥ 1 and fit transport.max_message_bytes {} ({} bytes needed)",
                self.batch_size, self.transport.max_message_bytes, max
            ));
        }
        if self.record.dir.is_some() && self.record.every == 0 {
            return bad("record.every must be ≥ 1".into());
        }
        Ok(())
    }
}
