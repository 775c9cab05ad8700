//! The fleet file (`deploy/local.toml`): what to start and when to stop. The fleet adds
//! no defaults of its own to the roles: every section's default is its role's
//! (`common/src/config/`), so a role run by hand behaves as it does in the fleet (a test
//! in `role_specs` holds this); only what belongs to the fleet itself (how many
//! processes, budgets, supervision) is defined here.

use deadend_common::config::actor::ActorConfig;
use deadend_common::config::evaluator::WatchSettings;
use deadend_common::config::learner::{DeviceChoice, LearnerCheckpointConfig, Preset, SacConfig};
use deadend_common::config::replay::SamplerKind;
use deadend_common::config::replay::ServiceConfig;
use deadend_common::curriculum::CurriculumConfig;
use deadend_common::pool::PoolConfig;
use deadend_common::sim::conditions::RobotConditions;
use deadend_common::sim::env::EnvConfig;
use deadend_common::world::scenario::Tier;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// When the run ends (whichever comes first; none set: at Ctrl-C only). Each limit is
/// a number or `"none"`: an overlay lifts a limit its base file sets by naming it
/// `"none"` (tables merge key by key, so leaving it out keeps the base's).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Budget {
    /// Env steps summed over all actors (none).
    #[serde(deserialize_with = "limit::deserialize")]
    pub env_steps: Option<u64>,
    /// Learner updates (none).
    #[serde(deserialize_with = "limit::deserialize")]
    pub updates: Option<u64>,
    /// Wall-clock seconds from the moment every process is up (none).
    #[serde(deserialize_with = "limit::deserialize")]
    pub seconds: Option<f64>,
}

/// A budget limit: a number, or the word `none` (a file's `"none"`, a flag's `none`).
pub mod limit {
    use serde::de::{self, Deserializer, Visitor};
    use std::marker::PhantomData;

    /// A limit's number from its integer or float form (`None`: not a limit of this kind).
    pub trait Number: Sized + std::str::FromStr {
        fn from_u64(x: u64) -> Option<Self>;
        fn from_f64(x: f64) -> Option<Self>;
        /// Whether a parsed value is a limit (finite and not negative).
        fn is_limit(&self) -> bool;
    }

    impl Number for u64 {
        fn from_u64(x: u64) -> Option<Self> {
            Some(x)
        }
        fn from_f64(_: f64) -> Option<Self> {
            None
        }
        fn is_limit(&self) -> bool {
            true
        }
    }

    impl Number for f64 {
        fn from_u64(x: u64) -> Option<Self> {
            Some(x as f64)
        }
        fn from_f64(x: f64) -> Option<Self> {
            Some(x).filter(Number::is_limit)
        }
        fn is_limit(&self) -> bool {
            self.is_finite() && *self >= 0.0
        }
    }

    /// `N` or `none`, as a command-line flag takes it.
    pub fn parse<T: Number>(s: &str) -> Result<Option<T>, String> {
        if s == "none" {
            return Ok(None);
        }
        match s.parse::<T>() {
            Ok(x) if x.is_limit() => Ok(Some(x)),
            _ => Err(format!(
                "`{s}` is not a limit: a non-negative number or `none`"
            )),
        }
    }

    struct LimitVisitor<T>(PhantomData<T>);

    impl<'de, T: Number> Visitor<'de> for LimitVisitor<T> {
        type Value = Option<T>;

        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a non-negative number or \"none\"")
        }
        fn visit_u64<E: de::Error>(self, x: u64) -> Result<Self::Value, E> {
            T::from_u64(x)
                .map(Some)
                .ok_or_else(|| E::invalid_value(de::Unexpected::Unsigned(x), &self))
        }
        fn visit_i64<E: de::Error>(self, x: i64) -> Result<Self::Value, E> {
            u64::try_from(x)
                .map_err(|_| E::invalid_value(de::Unexpected::Signed(x), &self))
                .and_then(|u| self.visit_u64(u))
        }
        fn visit_f64<E: de::Error>(self, x: f64) -> Result<Self::Value, E> {
            T::from_f64(x)
                .map(Some)
                .ok_or_else(|| E::invalid_value(de::Unexpected::Float(x), &self))
        }
        fn visit_str<E: de::Error>(self, s: &str) -> Result<Self::Value, E> {
            match s {
                "none" => Ok(None),
                _ => Err(E::invalid_value(de::Unexpected::Str(s), &self)),
            }
        }
        // JSON's null (a run folder's meta.json) is none too.
        fn visit_unit<E: de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_none<E: de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
            d.deserialize_any(self)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>, T: Number>(d: D) -> Result<Option<T>, D::Error> {
        d.deserialize_option(LimitVisitor(PhantomData))
    }
}

/// The replay shards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShardsConfig {
    /// Shards (2).
    pub count: u32,
    /// Transitions per shard (1,000,000).
    pub capacity: usize,
    /// `uniform` or `prioritized` (uniform; prioritized takes α 0.6, β 0.4).
    pub sampler: SamplerKind,
    /// Transitions a shard holds before it serves samples (5,000).
    pub min_size: u64,
    /// Samples per inserted transition the rate limiter keeps (8: the learner's ~150
    /// updates/s × 256 samples pace the actors to about 4,700 env steps/s; 32 and 64
    /// learn more slowly per minute, docs/experiments/README.md).
    pub samples_per_insert: f64,
    /// Allowed drift from that ratio, samples (25,600).
    pub error_buffer: f64,
    /// Seconds between periodic shard checkpoints (300; 0: only at shutdown).
    pub checkpoint_interval_s: f64,
    /// Each shard logs every stored batch before acknowledging it (true), so a shard
    /// killed with kill -9 comes back with everything it had acknowledged and a stop
    /// needs no checkpoint of the ring; without the log it loses what came in since its
    /// last checkpoint and its stop writes the ring. docs/results.md "Faults".
    pub write_ahead_log: bool,
    /// Seconds between fsyncs of that log (1.0; 0: every batch).
    pub fsync_interval_s: f64,
    /// Each shard writes the acknowledged-transition ledger (false), which a restarted
    /// shard checks against what it restored; `deadend-fleet chaos-report` tables the
    /// verdicts. docs/replay.md "Ledger".
    pub ledger: bool,
    /// Sampling seed of shard 0; shard I uses this + I (1000).
    pub seed: u64,
}

impl Default for ShardsConfig {
    fn default() -> Self {
        let shard = ServiceConfig::default();
        let limiter = shard.storage.rate_limiter;
        Self {
            count: 2,
            capacity: shard.storage.capacity,
            sampler: SamplerKind::Uniform,
            min_size: limiter.min_size_to_sample,
            samples_per_insert: limiter.samples_per_insert,
            error_buffer: limiter.error_buffer,
            checkpoint_interval_s: shard.checkpoint.interval_s,
            write_ahead_log: shard.checkpoint.write_ahead_log,
            fsync_interval_s: shard.checkpoint.fsync_interval_s,
            ledger: shard.checkpoint.ledger,
            seed: shard.seed,
        }
    }
}

/// The actors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActorsConfig {
    /// Actor processes (2).
    pub count: u32,
    /// Environments per actor (16).
    pub envs: usize,
    /// Random-action env steps per actor before the policy acts (5,000).
    pub warmup_steps: u64,
    /// Envs per actor that act with the policy's mean action, as the evaluator does,
    /// instead of a sample (0).
    pub deterministic_envs: usize,
    /// Master seed of the training scenarios; actor A draws its own indices (1).
    pub seed: u64,
    /// Record every K-th episode of each actor's env 0 to MCAP (500; 0: none).
    pub record_every: u64,
    /// At most this many env steps a second per actor (none: unpaced). Many actors on
    /// few cores (deploy/experiments/fan-in.sh): pace them so the learner keeps its share.
    pub max_steps_per_s: Option<f64>,
    /// The training scenarios each actor holds (`[actors.pool]`: 128 instances, one
    /// replaced every 2,000 env steps).
    pub pool: PoolConfig,
    /// The simulator the actors train in (`[actors.env]`, `[actors.env.reward]`, ...;
    /// the actor's own default, `deadend_common::config::actor::training_env`:
    /// `clearance-commands`, blocked step −5, the `robot` profile randomised and ramped
    /// in; `conditions = "ideal"` turns them off). Evaluation uses the simulator's defaults
    /// whatever is set here, and feeds a policy the observation its checkpoint names.
    /// Keys given here are laid over the actor's default (not the simulator's), so
    /// `observation` stays `clearance-commands` unless named; a reward of another `kind`
    /// replaces the reward table whole, so `paper` keeps its own penalties.
    #[serde(deserialize_with = "env_over_actor_defaults")]
    pub env: EnvConfig,
}

fn env_over_actor_defaults<'de, D: serde::Deserializer<'de>>(d: D) -> Result<EnvConfig, D::Error> {
    use serde::de::Error;
    let over = toml::Table::deserialize(d)?;
    let mut env = toml::Table::try_from(ActorConfig::default().env).map_err(D::Error::custom)?;
    deadend_common::config::file::merge(&mut env, over);
    env.try_into().map_err(D::Error::custom)
}

impl Default for ActorsConfig {
    fn default() -> Self {
        let actor = ActorConfig::default();
        Self {
            count: 2,
            envs: actor.envs,
            warmup_steps: actor.warmup_steps,
            deterministic_envs: actor.deterministic_envs,
            seed: actor.seed,
            record_every: actor.record.every,
            max_steps_per_s: actor.max_steps_per_s,
            pool: actor.pool,
            env: actor.env,
        }
    }
}

/// The learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerSection {
    /// `default` (2×256) or `paper` (2×1024) (default).
    pub preset: Preset,
    /// libtorch CPU threads (0: the learner times 1 and 2 threads on its updates,
    /// beside the actors and the evaluator, keeps the faster, and times them again
    /// every 3,000 updates; N ≥ 1: N threads).
    pub threads: u32,
    /// `auto` (CUDA when the learner sees a GPU), `cpu` or `cuda` (auto).
    pub device: DeviceChoice,
    /// Updates between weight broadcasts (10).
    pub publish_every: u64,
    /// Updates between checkpoints (0: by time only, `checkpoint_every_s`, and at
    /// shutdown).
    pub checkpoint_every: u64,
    /// Seed of the initial weights and the actor noise (0).
    pub seed: u64,
    /// Seconds between checkpoints besides `checkpoint_every` (60; 0: off): one a
    /// minute gives the time-to-target curve.
    pub checkpoint_every_s: f64,
    /// The newest checkpoints kept (0: all; 0 keeps every minute's for scoring
    /// afterwards, about 4 MB each for 2×256). Above 0 the learner's retention rule
    /// also keeps the `keep_top` best, every one ever the best and one a minute of the
    /// first `keep_curve_s` seconds (docs/learner.md "Checkpoints").
    pub keep_last: usize,
    /// The best by validation kept besides the newest (5).
    pub keep_top: usize,
    /// Seconds of training kept one checkpoint a minute (1800).
    pub keep_curve_s: f64,
    /// SAC hyperparameters laid over the preset's (`[learner.sac]`, for example
    /// `hidden = [1024, 1024]` or `lr = 3e-4`; empty). Keys are SacConfig's
    /// (docs/learner.md); a wrong one stops the learner with its name.
    pub sac: toml::Table,
}

impl Default for LearnerSection {
    fn default() -> Self {
        let (sac, ckpt) = (SacConfig::default(), LearnerCheckpointConfig::default());
        Self {
            preset: Preset::Default,
            threads: sac.threads as u32,
            device: sac.device,
            publish_every: sac.publish_every,
            checkpoint_every: ckpt.every_updates,
            seed: sac.seed,
            checkpoint_every_s: ckpt.every_seconds,
            keep_last: ckpt.keep_last,
            keep_top: ckpt.keep_top,
            keep_curve_s: ckpt.keep_curve_s,
            sac: toml::Table::new(),
        }
    }
}

/// The long-lived evaluator (`deadend-eval --watch`): scores each new learner
/// checkpoint on a validation slice of the training stream (never the benchmark) and
/// writes the score into the checkpoint, so the learner keeps the best.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvaluatorSection {
    /// Run it (true).
    pub enabled: bool,
    /// Instances in the validation slice (900: five generations of 180, disjoint from
    /// every actor's pool; ties broken by fewer collisions, then fewer steps).
    pub instances: usize,
    /// Master seed of the validation slice (7777).
    pub validation_seed: u64,
    /// The slice covers every tier from easy through this one ("hard": the paper's
    /// three; "extreme" for a fleet whose curriculum goes on to it, deploy/tight.toml).
    pub last_tier: Tier,
    /// Seconds between looks for a new checkpoint (5).
    pub interval_s: f64,
    /// Niceness the evaluator process runs with above the fleet's own, 0–19 (0). Scoring
    /// an early checkpoint takes a core for up to 35 s; a higher value makes it wait
    /// for spare CPU instead of competing with the learner and actors (on this 2-core
    /// machine 10 gave 1 % more updates in 5 minutes, within the noise: docs/experiments/README.md).
    pub nice: i32,
    /// Select for a robot: the evaluator scores each checkpoint under these conditions
    /// too (`[evaluator.robot]`, the keys of `[actors.env.conditions]`) and records the
    /// worse of the two scores, which `best` ranks by (the `robot` profile, as the
    /// actors train for; `robot = "ideal"`: the ideal robot's alone).
    #[serde(
        serialize_with = "deadend_common::sim::conditions::write_robot_or_ideal",
        deserialize_with = "deadend_common::sim::conditions::robot_or_profile"
    )]
    pub robot: Option<RobotConditions>,
}

impl Default for EvaluatorSection {
    fn default() -> Self {
        let w = WatchSettings::default();
        Self {
            enabled: true,
            instances: w.validation_instances,
            validation_seed: w.validation_seed,
            last_tier: w.validation_last_tier,
            interval_s: w.interval_s,
            nice: 0,
            robot: w.robot,
        }
    }
}

/// Which roles a chaos schedule may kill.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChaosRole {
    Actor,
    Shard,
    Learner,
    Evaluator,
    Router,
}

/// Faults on purpose while training (`deadend-fleet run --chaos SEED`; off without a
/// seed): SIGKILL to a role every `min_interval_s`–`max_interval_s` seconds, seeded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChaosConfig {
    /// Seed of the schedule (none: no chaos).
    pub seed: Option<u64>,
    /// Shortest wait between kills, seconds (30).
    pub min_interval_s: f64,
    /// Longest wait between kills, seconds (90).
    pub max_interval_s: f64,
    /// Share of the kills that take two roles at once (0.2).
    pub pair_share: f64,
    /// The roles it may kill (all: actor, shard, learner, evaluator, router).
    pub roles: Vec<ChaosRole>,
}

impl Default for ChaosConfig {
    fn default() -> Self {
        Self {
            seed: None,
            min_interval_s: 30.0,
            max_interval_s: 90.0,
            pair_share: 0.2,
            roles: vec![
                ChaosRole::Actor,
                ChaosRole::Shard,
                ChaosRole::Learner,
                ChaosRole::Evaluator,
                ChaosRole::Router,
            ],
        }
    }
}

/// Restarts and start-up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SuperviseConfig {
    /// Restarts of one process within `restart_window_s` before the run gives up (3):
    /// a budget by rate, so a long run survives many faults and a crash loop still
    /// stops. Deaths from `--chaos` kills are not counted.
    pub max_restarts: u32,
    /// The window, in seconds, that `max_restarts` counts restarts in (600; 0: the
    /// whole run).
    pub restart_window_s: f64,
    /// Seconds a process may take to print its ready line (120).
    pub ready_timeout_s: f64,
    /// Seconds a process may take to exit after SIGTERM before it is killed (60).
    pub stop_timeout_s: f64,
    /// On the way out, seconds to wait for the evaluator to score the learner's final
    /// checkpoint before it is stopped (300; 0: do not wait, that one goes unscored).
    pub final_score_timeout_s: f64,
}

impl Default for SuperviseConfig {
    fn default() -> Self {
        Self {
            max_restarts: 3,
            restart_window_s: 600.0,
            ready_timeout_s: 120.0,
            stop_timeout_s: 60.0,
            final_score_timeout_s: 300.0,
        }
    }
}

/// A fleet: on one host (transport: ipc) or, with `[network]`, across hosts (zenoh).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FleetConfig {
    /// Folder of this run: config, logs, checkpoints, episodes, progress ("runs/local").
    pub run_dir: PathBuf,
    /// Topic prefix (none: `fleet-PID`, so that runs on one host never meet).
    pub namespace: Option<String>,
    /// Folder holding deadend-replay, deadend-learner, deadend-actor and deadend-eval (none: the
    /// folder of deadend-fleet itself).
    pub bin_dir: Option<PathBuf>,
    /// Seconds between progress lines (1).
    pub progress_interval_s: f64,
    /// One seed for the whole run (none: the sections' own seeds). When set it derives
    /// `actors.seed` (the training scenarios and action noise), `learner.seed` (initial
    /// weights) and the shards' sampling seeds, so runs with seeds 0, 1, 2 differ in
    /// everything random.
    pub seed: Option<u64>,
    pub budget: Budget,
    pub shards: ShardsConfig,
    pub actors: ActorsConfig,
    pub learner: LearnerSection,
    pub curriculum: CurriculumConfig,
    pub evaluator: EvaluatorSection,
    pub supervise: SuperviseConfig,
    pub chaos: ChaosConfig,
    /// Across hosts: the router and which host runs what (none: every role on this
    /// host over iceoryx2). docs/hosts.md.
    pub network: Option<crate::hosts::NetworkConfig>,
    /// The host of `network` this process starts (`deadend-fleet --host NAME`).
    #[serde(skip)]
    pub this_host: Option<String>,
}

impl Default for FleetConfig {
    fn default() -> Self {
        Self {
            run_dir: "runs/local".into(),
            namespace: None,
            bin_dir: None,
            progress_interval_s: 1.0,
            seed: None,
            budget: Budget::default(),
            shards: ShardsConfig::default(),
            actors: ActorsConfig::default(),
            learner: LearnerSection::default(),
            curriculum: CurriculumConfig::default(),
            evaluator: EvaluatorSection::default(),
            supervise: SuperviseConfig::default(),
            chaos: ChaosConfig::default(),
            network: None,
            this_host: None,
        }
    }
}

/// A fleet file that cannot work.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid fleet config: {0}")]
pub struct FleetConfigError(pub String);

impl FleetConfig {
    pub fn validate(&self) -> Result<(), FleetConfigError> {
        self.validate_sections()?;
        self.validate_hosts()
    }

    /// Every section but `[network]`'s host list.
    pub fn validate_sections(&self) -> Result<(), FleetConfigError> {
        let bad = |m: &str| Err(FleetConfigError(m.into()));
        if self.shards.count == 0 {
            return bad("shards.count must be ≥ 1");
        }
        if self.actors.count == 0 || self.actors.envs == 0 {
            return bad("actors.count and actors.envs must be ≥ 1");
        }
        if self.actors.deterministic_envs > self.actors.envs {
            return bad("actors.deterministic_envs must be ≤ actors.envs");
        }
        // Refused here, before any process starts, rather than by each actor.
        self.actors
            .env
            .conditions
            .validate()
            .map_err(|e| FleetConfigError(format!("actors.env.{e}")))?;
        self.sac_config()?;
        if self.learner.publish_every == 0 {
            return bad("learner.publish_every must be ≥ 1");
        }
        if self.evaluator.enabled && self.evaluator.instances == 0 {
            return bad("evaluator.instances must be ≥ 1");
        }
        if !(0..=19).contains(&self.evaluator.nice) {
            return bad("evaluator.nice must be in 0..=19 (0: as the fleet, 19: lowest priority)");
        }
        if let Some(r) = &self.evaluator.robot {
            r.validate().map_err(|e| {
                FleetConfigError(format!(
                    "evaluator.robot.{}",
                    e.trim_start_matches("conditions.")
                ))
            })?;
            if r.randomise {
                return bad(
                    "evaluator.robot.randomise: a robot to select for has fixed conditions",
                );
            }
        }
        let s = &self.supervise;
        for (key, v) in [
            ("restart_window_s", s.restart_window_s),
            ("ready_timeout_s", s.ready_timeout_s),
            ("stop_timeout_s", s.stop_timeout_s),
            ("final_score_timeout_s", s.final_score_timeout_s),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return bad(&format!(
                    "supervise.{key} must be a number of seconds ≥ 0, not {v}"
                ));
            }
        }
        let c = &self.chaos;
        if !(c.min_interval_s > 0.0
            && c.min_interval_s <= c.max_interval_s
            && c.max_interval_s.is_finite())
        {
            return bad("chaos.min_interval_s must be > 0 and ≤ chaos.max_interval_s");
        }
        if !(0.0..=1.0).contains(&c.pair_share) {
            return bad("chaos.pair_share must lie in [0, 1]");
        }
        if self.progress_interval_s.is_nan() || self.progress_interval_s <= 0.0 {
            return bad("progress_interval_s must be > 0");
        }
        if !(0.0..=1.0).contains(&self.curriculum.threshold) || self.curriculum.window == 0 {
            return bad("curriculum.threshold must lie in [0, 1] and curriculum.window be ≥ 1");
        }
        Ok(())
    }

    /// `[network]` and `--host` agree: both or neither, every role on one host.
    fn validate_hosts(&self) -> Result<(), FleetConfigError> {
        let bad = |m: &str| Err(FleetConfigError(m.into()));
        match (&self.network, &self.this_host) {
            (None, None) => {}
            (None, Some(h)) => {
                return bad(&format!(
                    "--host {h} needs a [network] section naming the hosts"
                ));
            }
            (Some(_), None) => {
                return bad(
                    "this fleet file describes several hosts ([network]): give --host NAME",
                );
            }
            (Some(n), Some(h)) => {
                if self.namespace.is_none() {
                    return bad("a fleet across hosts needs `namespace`, the same on every host");
                }
                n.validate(self.actors.count, self.evaluator.enabled)
                    .map_err(|e| FleetConfigError(e.to_string()))?;
                let host = n.host(h).map_err(|e| FleetConfigError(e.to_string()))?;
                // The fleet counts env steps from its own host's actors, so on the host
                // whose budget ends the run an env-step limit would never be reached.
                let elsewhere = self.actors.count as usize - host.actors.len();
                if self.budget.env_steps.is_some()
                    && host.runs(crate::hosts::HostRole::Learner)
                    && elsewhere > 0
                {
                    return bad(&format!(
                        "budget.env_steps counts this host's actors only, and {elsewhere} of the \
                         {} run on other hosts: on the learner's host ({h}) end the run by \
                         `updates` or `seconds` (env_steps = \"none\" lifts a base file's)",
                        self.actors.count
                    ));
                }
            }
        }
        Ok(())
    }

    /// The host this process runs (none: a fleet on one host, every role here).
    pub fn host(&self) -> Option<&crate::hosts::Host> {
        let (n, h) = (self.network.as_ref()?, self.this_host.as_ref()?);
        n.host(h).ok()
    }

    /// Whether this process runs `role`.
    pub fn runs(&self, role: crate::hosts::HostRole) -> bool {
        match (&self.network, self.host()) {
            (None, _) => role != crate::hosts::HostRole::Router,
            (Some(_), Some(h)) => h.runs(role),
            (Some(_), None) => false,
        }
    }

    /// The actor ids this process runs.
    pub fn actor_ids(&self) -> Vec<u32> {
        match (&self.network, self.host()) {
            (None, _) => (0..self.actors.count).collect(),
            (Some(_), Some(h)) => h.actors.clone(),
            (Some(_), None) => Vec::new(),
        }
    }

    /// The learner's SAC values: the preset with `[learner.sac]` over it. A key SacConfig
    /// does not have is refused by name.
    pub fn sac_config(&self) -> Result<SacConfig, FleetConfigError> {
        // The preset's values, as `deadend-learner train --preset` takes them.
        let base = self.learner.preset.sac();
        let mut table = toml::Table::try_from(base).expect("a SacConfig serialises to a table");
        deadend_common::config::file::merge(&mut table, self.learner.sac.clone());
        table
            .try_into()
            .map_err(|e: toml::de::Error| FleetConfigError(format!("learner.sac: {}", e.message())))
    }

    /// This config with `[learner.sac]` written out whole (every SAC hyperparameter the
    /// learner will train with, the preset's and the fleet's included), so that the file
    /// `deadend-fleet print-config` prints and the run folder keeps pins them all.
    pub fn resolved(&self) -> Result<FleetConfig, FleetConfigError> {
        let sac = self.sac_config()?;
        let mut out = self.clone();
        let mut table = toml::Table::try_from(sac)
            .map_err(|e| FleetConfigError(format!("learner.sac: {e}")))?;
        // The learner section's own keys set these (role_specs), whatever sac says.
        for key in ["threads", "device", "publish_every", "seed"] {
            table.remove(key);
        }
        out.learner.sac = table;
        Ok(out)
    }

    /// Applies `seed`, if set, to every section's seed.
    pub fn derive_seeds(&mut self) {
        if let Some(seed) = self.seed {
            // 63 bits: TOML integers are signed, and the role files carry the seeds.
            let derive = |k| deadend_common::sim::vec_env::mix(seed, k, 0) >> 1;
            self.actors.seed = derive(1);
            self.learner.seed = derive(2);
            self.shards.seed = derive(3);
        }
    }

    pub fn namespace(&self) -> String {
        self.namespace
            .clone()
            .unwrap_or_else(|| format!("fleet-{}", std::process::id()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use deadend_common::sim::observation::Variant;

    /// Loads a fleet file as `deadend-fleet --config` does, through its `extends`.
    fn load_file(path: &std::path::Path) -> FleetConfig {
        deadend_common::config::file::load_extending(&[path.to_path_buf()])
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
    }

    #[test]
    fn the_tight_fleet_file_extends_the_default_with_its_own_keys() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let tight = load_file(&dir.join("tight.toml"));
        assert_eq!(tight.curriculum.last, Tier::Extreme);
        assert_eq!(tight.evaluator.last_tier, Tier::Extreme);
        assert_eq!(tight.run_dir, PathBuf::from("runs/tight"));
        assert_eq!(tight.actors.env.observation, Variant::Clearance);
        // Its own clock budget, the base's env-step limit lifted.
        assert_eq!(
            (tight.budget.env_steps, tight.budget.seconds),
            (None, Some(2100.0))
        );
        // Trained and selected on the ideal robot, over a base that randomises the real one.
        assert!(tight.actors.env.conditions.is_ideal());
        assert_eq!(tight.evaluator.robot, None);
        tight.validate().unwrap();
        let ideal = load_file(&dir.join("experiments/r-ideal.toml"));
        assert!(ideal.actors.env.conditions.is_ideal());
        assert_eq!(ideal.actors.env.observation, Variant::ClearanceContact);
        assert_eq!(
            (ideal.evaluator.robot, ideal.budget.seconds),
            (None, Some(1140.0))
        );
    }

    #[test]
    fn a_budget_limit_is_a_number_or_none_and_anything_else_is_named() {
        let b: FleetConfig =
            toml::from_str("[budget]\nenv_steps = \"none\"\nupdates = 7\nseconds = 60\n").unwrap();
        assert_eq!(
            b.budget,
            Budget {
                env_steps: None,
                updates: Some(7),
                seconds: Some(60.0),
            }
        );
        // As a run folder's meta.json stores it: null is none.
        let j: Budget =
            serde_json::from_str(r#"{"env_steps":null,"updates":null,"seconds":1.5}"#).unwrap();
        assert_eq!((j.env_steps, j.seconds), (None, Some(1.5)));
        for (text, named) in [
            ("env_steps = \"never\"", "never"),
            ("env_steps = -3", "-3"),
            ("env_steps = 2.5", "2.5"),
            ("seconds = -1.0", "-1"),
            ("seconds = \"1800\"", "1800"),
        ] {
            let e = toml::from_str::<FleetConfig>(&format!("[budget]\n{text}\n"))
                .unwrap_err()
                .to_string();
            assert!(e.contains(named) && e.contains("\"none\""), "{text}: {e}");
        }
        assert_eq!(limit::parse::<u64>("none"), Ok(None));
        assert_eq!(limit::parse::<f64>("90"), Ok(Some(90.0)));
        for bad in ["-1", "inf", "NaN", "ten"] {
            let e = limit::parse::<f64>(bad).unwrap_err();
            assert!(e.contains(bad) && e.contains("none"), "{e}");
        }
        assert!(limit::parse::<u64>("1.5").is_err());
    }

    /// A run folder's `config.toml` (the resolved config) runs the same fleet again:
    /// read back, it resolves to itself, with the same SAC hyperparameters.
    #[test]
    fn a_resolved_config_read_back_is_the_same_run() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        for f in ["local.toml", "tight.toml", "experiments/a-2x1024.toml"] {
            let cfg = load_file(&dir.join(f));
            let resolved = cfg.resolved().unwrap();
            let text = toml::to_string_pretty(&resolved).unwrap();
            let again: FleetConfig = toml::from_str(&text).unwrap();
            assert_eq!(again.resolved().unwrap(), resolved, "{f}");
            assert_eq!(
                again.sac_config().unwrap(),
                cfg.sac_config().unwrap(),
                "{f}"
            );
        }
    }

    #[test]
    fn every_experiment_file_is_an_overlay_that_loads_and_validates() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments");
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        assert!(
            files.len() >= 20,
            "{} fleet files in {}",
            files.len(),
            dir.display()
        );
        for f in &files {
            let text = std::fs::read_to_string(f).unwrap();
            let table: toml::Table = toml::from_str(&text).unwrap();
            assert!(
                table.contains_key("extends"),
                "{}: an experiment names its base (`extends`) and the keys it changes",
                f.display()
            );
            load_file(f)
                .validate()
                .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        }
        for (text, key) in [
            (
                "[evaluator.robot]\nsteering_lag = 99\n",
                "evaluator.robot.steering_lag",
            ),
            (
                "[evaluator.robot]\nrandomise = true\n",
                "evaluator.robot.randomise",
            ),
        ] {
            let bad: FleetConfig = toml::from_str(text).unwrap();
            let e = bad.validate().unwrap_err().to_string();
            assert!(e.contains(key), "{e}");
        }
        let bad: FleetConfig = toml::from_str(
            "[actors.env.conditions]\nactuation_delay = 3\nactuation_delay_max = 2\n",
        )
        .unwrap();
        let e = bad.validate().unwrap_err().to_string();
        assert!(
            e.contains("actors.env.conditions.actuation_delay_max"),
            "{e}"
        );
    }

    #[test]
    fn the_shipped_fleet_file_states_the_defaults_and_typos_are_named() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../local.toml");
        let file: FleetConfig = deadend_common::config::file::load(Some(&path)).unwrap();
        let mut expected = FleetConfig {
            budget: Budget {
                env_steps: Some(4_800_000),
                seconds: Some(1800.0),
                updates: None,
            },
            ..FleetConfig::default()
        };
        expected.run_dir = file.run_dir.clone();
        assert_eq!(
            file, expected,
            "deploy/local.toml and the defaults disagree"
        );
        let bad: Result<FleetConfig, _> = toml::from_str("[actors.env.reward]\ngaol = 1.0\n");
        assert!(bad.unwrap_err().to_string().contains("gaol"));
        // Other [actors.env] keys keep the fleet's observation; naming it changes it.
        let some: FleetConfig = toml::from_str("[actors.env]\nmax_steps = 300\n").unwrap();
        assert_eq!(some.actors.env.max_steps, 300);
        assert_eq!(some.actors.env.observation, Variant::ClearanceCommands);
        assert_eq!(
            some.actors.env.conditions,
            deadend_common::config::actor::training_conditions()
        );
        // A profile's name replaces the table the file below set: the ideal robot, in
        // training and in selection.
        let ideal: FleetConfig = toml::from_str(
            "[actors.env]\nconditions = \"ideal\"\n[evaluator]\nrobot = \"ideal\"\n",
        )
        .unwrap();
        assert!(ideal.actors.env.conditions.is_ideal());
        assert_eq!(ideal.evaluator.robot, None);
        assert_eq!(file.evaluator.robot, Some(RobotConditions::robot()));
        let e = toml::from_str::<FleetConfig>("[actors.env]\nconditions = \"jetacker\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("jetacker") && e.contains("ideal, robot"), "{e}");
        let e = toml::from_str::<FleetConfig>("[actors.env.conditions]\nsteering_slw = 2.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("steering_slw"), "{e}");
        let paper: FleetConfig = toml::from_str("[actors.env]\nobservation = \"paper\"\n").unwrap();
        assert_eq!(paper.actors.env.observation, Variant::Paper);
        // The fleet's collision penalty applies to `progress` only: the paper's reward
        // keeps its own, and a value in the file wins.
        assert_eq!(
            file.actors.env.reward.collision,
            Some(deadend_common::config::actor::TRAINING_COLLISION)
        );
        let paper: FleetConfig = toml::from_str("[actors.env.reward]\nkind = \"paper\"\n").unwrap();
        assert_eq!(paper.actors.env.reward.collision, None);
        let own: FleetConfig = toml::from_str("[actors.env.reward]\ncollision = -1.0\n").unwrap();
        assert_eq!(own.actors.env.reward.collision, Some(-1.0));
        let bad: Result<FleetConfig, _> = toml::from_str("[shards]\nsampler = \"prioritised\"\n");
        assert!(bad.unwrap_err().to_string().contains("prioritised"));
        // [learner.sac] is laid over the preset when the fleet starts: a typo is
        // refused then, by name, before any process runs.
        let typo: FleetConfig = toml::from_str("[learner.sac]\nlrr = 1e-3\n").unwrap();
        let e = typo.validate().unwrap_err().to_string();
        assert!(e.contains("learner.sac") && e.contains("lrr"), "{e}");
        let ok: FleetConfig =
            toml::from_str("[learner]\npreset = \"paper\"\n[learner.sac]\nlr = 1e-3\n").unwrap();
        let sac = ok.sac_config().unwrap();
        assert_eq!((sac.lr, sac.hidden.as_slice()), (1e-3, &[1024, 1024][..]));
        // The preset's learning rate: 1e-3 on the default preset, the paper's on its
        // own, and a file's value over either.
        assert_eq!(FleetConfig::default().sac_config().unwrap().lr, 1e-3);
        let paper: FleetConfig = toml::from_str("[learner]\npreset = \"paper\"\n").unwrap();
        assert_eq!(paper.sac_config().unwrap().lr, 1e-4);
        let slow: FleetConfig = toml::from_str("[learner.sac]\nlr = 3e-4\n").unwrap();
        assert_eq!(slow.sac_config().unwrap().lr, 3e-4);
    }

    #[test]
    fn one_seed_derives_every_seed_of_a_run() {
        let mut a = FleetConfig {
            seed: Some(0),
            ..FleetConfig::default()
        };
        let mut b = FleetConfig {
            seed: Some(1),
            ..FleetConfig::default()
        };
        a.derive_seeds();
        b.derive_seeds();
        assert_ne!(a.actors.seed, b.actors.seed);
        assert_ne!(a.learner.seed, b.learner.seed);
        assert_ne!(a.shards.seed, b.shards.seed);
        let mut again = FleetConfig {
            seed: Some(0),
            ..FleetConfig::default()
        };
        again.derive_seeds();
        assert_eq!(again, a);
    }
}
