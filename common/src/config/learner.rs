//! The learner's settings (`deadend-learner train --config`): the SAC hyperparameters
//! with the reference values beside them, the shards it samples, its checkpoints and
//! what the run trains with. Plain data: the learner turns [`DeviceChoice`] into a
//! libtorch device, the fleet writes the file without linking libtorch.

use super::transport::{TransportConfig, ZenohConfig};
use super::{ConfigError, DEFAULT_METRICS_ADDR};
use crate::sim::observation::Variant;
use crate::sim::privileged::PrivilegedInput;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Where the networks live.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DeviceChoice {
    /// CUDA 0 when libtorch sees a GPU, else the CPU.
    #[default]
    Auto,
    Cpu,
    Cuda,
}

/// The number format of the networks' large matrix products (weights stay f32).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum MatmulPrecision {
    /// Single precision throughout.
    F32,
    /// bfloat16 operands, f32 accumulation and f32 master weights, optimizer and loss:
    /// on CPUs with AMX (or CUDA) a 256×256×256 product runs about 4 times faster.
    Bf16,
    /// bf16 where the device multiplies it natively (CUDA, or a CPU with AVX-512 BF16,
    /// which every AMX CPU has), f32 elsewhere, where libtorch would emulate bf16 more
    /// slowly than f32 (the learner decides at start and logs its choice).
    #[default]
    Auto,
}

/// A named starting point for the SAC hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// 2×256, batch 256, lr 1e-3: what trains on this CPU.
    #[default]
    Default,
    /// The paper's: 2×1024, batch 40, lr 1e-4.
    Paper,
}

impl Preset {
    pub fn sac(self) -> SacConfig {
        match self {
            Preset::Default => SacConfig::default(),
            Preset::Paper => SacConfig::paper(),
        }
    }
}

/// Every SAC hyperparameter, with the `default` preset's value and the paper's beside it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SacConfig {
    /// Hidden layer widths of actor and critics, ReLU (default [256, 256]; paper [1024, 1024]).
    pub hidden: Vec<i64>,
    /// Transitions per update (256; paper 40).
    pub batch_size: usize,
    /// Adam learning rate of actor, critics and α (1e-3, chosen on validation over
    /// CleanRL's 3e-4, docs/experiments/2026-12-16-learning-rate-1e-3.md; paper 1e-4).
    pub lr: f64,
    /// The learning rate reached after `lr_decay_updates`, linearly from `lr` and held
    /// there (none: `lr` throughout; CleanRL and the paper: no decay).
    pub lr_final: Option<f64>,
    /// Updates over which the learning rate falls linearly from `lr` to `lr_final`
    /// (0: no decay; set both or neither).
    pub lr_decay_updates: u64,
    /// Discount γ (0.99; paper 0.99).
    pub gamma: f64,
    /// Polyak factor τ of the target critics (0.005; paper 0.005).
    pub tau: f64,
    /// Starting temperature α (1.0, CleanRL's log α = 0; paper 0.1).
    pub initial_alpha: f64,
    /// Tune α toward the target entropy (true; paper true).
    pub autotune_alpha: bool,
    /// Target entropy H̄; none means −|A| (none; paper −2 = −|A| for its 2-D action).
    pub target_entropy: Option<f64>,
    /// Critic updates per actor and α update (1, as SB3; CleanRL uses 2).
    pub policy_frequency: u64,
    /// Updates between target-network averages (1).
    pub target_network_frequency: u64,
    /// Updates between weight broadcasts to actors (10).
    pub publish_every: u64,
    /// libtorch intra-op threads on the CPU (0: the learner times each count from 1 up
    /// to min(cores, 2) on its updates, keeps the fastest and times them again every
    /// 3,000 updates, `learner/src/thread_tuning.rs`; in-process runs take 1; N: N).
    pub threads: i32,
    pub device: DeviceChoice,
    /// Number format of the hidden layers' matrix products (`auto`: bf16 where the
    /// device has it natively, else f32; `bf16`; `f32`; the paper: f32).
    pub matmul: MatmulPrecision,
    /// Seed of libtorch's RNG (initial weights and actor noise) (0).
    pub seed: u64,
    /// The critics also take the episode's true conditions (delay, lag, actuator limits,
    /// body mismatch: `sim::privileged`), which actors write into each transition; the
    /// actor network never does, so the policy stays on-board (false; the paper: no).
    /// Fleet learners only; an asymmetric actor-critic for the robot's latency.
    pub privileged_critic: bool,
    /// Privileged inputs the critics read as 0, the ideal robot's value, whatever the
    /// episode ran under: any of "delay", "lag", "lock", "acceleration", "mismatch"
    /// ([]: all seen). With `privileged_critic` only; an ablation of which condition the
    /// privileged critic's gains and losses come from.
    pub privileged_hidden: Vec<PrivilegedInput>,
}

impl Default for SacConfig {
    fn default() -> Self {
        Self {
            hidden: vec![256, 256],
            batch_size: 256,
            lr: 1e-3,
            lr_final: None,
            lr_decay_updates: 0,
            gamma: 0.99,
            tau: 0.005,
            initial_alpha: 1.0,
            autotune_alpha: true,
            target_entropy: None,
            policy_frequency: 1,
            target_network_frequency: 1,
            publish_every: 10,
            threads: 0,
            device: DeviceChoice::Auto,
            matmul: MatmulPrecision::Auto,
            seed: 0,
            privileged_critic: false,
            privileged_hidden: Vec::new(),
        }
    }
}

impl SacConfig {
    /// The learning rate of update `t` (from 0): lr + (lr_final − lr)·min(1, t/T).
    pub fn lr_at(&self, t: u64) -> f64 {
        match self.lr_final {
            Some(end) if self.lr_decay_updates > 0 => {
                let f = (t as f64 / self.lr_decay_updates as f64).min(1.0);
                self.lr + (end - self.lr) * f
            }
            _ => self.lr,
        }
    }

    /// The paper's values (docs/paper.md): 2×1024, batch 40, lr 1e-4, α from 0.1, H̄ = −2.
    /// Its schedule (500 updates every 2 episodes) belongs to the run, not the update.
    pub fn paper() -> Self {
        Self {
            hidden: vec![1024, 1024],
            batch_size: 40,
            lr: 1e-4,
            initial_alpha: 0.1,
            target_entropy: Some(-2.0),
            ..Self::default()
        }
    }

    /// `default` or `paper`.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "default" => Some(Preset::Default.sac()),
            "paper" => Some(Preset::Paper.sac()),
            _ => None,
        }
    }
}

/// Checkpoint settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerCheckpointConfig {
    /// Folder of `step-N/` checkpoints (none: no checkpoints).
    pub dir: Option<PathBuf>,
    /// Updates between checkpoints (0: by time only, and on shutdown).
    pub every_updates: u64,
    /// Seconds between checkpoints besides `every_updates` (60: one a minute, for the
    /// time-to-target curve; 0: off).
    pub every_seconds: f64,
    /// The newest checkpoints kept (0: all, about 4 MB each for 2×256). Above 0 the
    /// retention rule of docs/learner.md "Checkpoints" applies: also kept are the
    /// `keep_top` best by validation, every one that was ever the best, and one a minute
    /// of the first `keep_curve_s` seconds of training.
    pub keep_last: usize,
    /// The best by validation score kept besides the newest (5: what the final
    /// selection rescores).
    pub keep_top: usize,
    /// Seconds of training whose checkpoints are kept one a minute, the time-to-target
    /// curve's points (1800).
    pub keep_curve_s: f64,
    /// Serve the checkpoints on a zenoh queryable (`NAMESPACE/checkpoints/latest`,
    /// `.../best`, `.../step/N`) with these endpoints, e.g. listen on
    /// `tcp/127.0.0.1:7448` (none: not served).
    pub serve: Option<ZenohConfig>,
    /// The run's validation slice, as `WatchSettings::slice` writes it (JSON): scores
    /// that evaluators on other hosts send count for `best` only when measured on it
    /// (none: any score counts; `deadend-fleet` sets its evaluator's).
    pub scores_slice: Option<String>,
    /// Continue from the newest checkpoint in `dir` when there is one, and start
    /// fresh when there is none (false): what a restarted pod needs, where `resume`
    /// would refuse an empty folder.
    pub resume_newest: bool,
}

impl Default for LearnerCheckpointConfig {
    fn default() -> Self {
        Self {
            dir: None,
            every_updates: 0,
            every_seconds: 60.0,
            keep_last: 0,
            keep_top: 5,
            keep_curve_s: 1800.0,
            serve: None,
            scores_slice: None,
            resume_newest: false,
        }
    }
}

/// Everything the learner process needs; every default is the value shown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearnerConfig {
    pub sac: SacConfig,
    /// Replay shards to sample from (1).
    pub shards: u32,
    /// Sample batches each shard streams ahead (4).
    pub window: u32,
    pub transport: TransportConfig,
    pub checkpoint: LearnerCheckpointConfig,
    /// Continue from this checkpoint folder, or from the newest in this checkpoint dir.
    pub resume: Option<PathBuf>,
    /// Stop after this many updates (none: run until SIGTERM).
    pub max_updates: Option<u64>,
    /// `/metrics` address ("127.0.0.1:0").
    pub metrics_addr: String,
    /// The observation layout the actors send (`clearance-commands`, as the actors'
    /// default; `paper`, `odometry`, `contact`, ...): the
    /// networks take its `dim()` inputs of each stored observation.
    pub observation: Variant,
    /// What this run trains with (observation layout, reward, commit, ...), copied into
    /// every checkpoint's meta.json as `trained_with` (empty; `deadend-fleet` fills it).
    pub trained_with: toml::Table,
}

impl Default for LearnerConfig {
    fn default() -> Self {
        Self {
            sac: SacConfig::default(),
            shards: 1,
            window: 4,
            transport: TransportConfig::default(),
            checkpoint: LearnerCheckpointConfig::default(),
            resume: None,
            max_updates: None,
            metrics_addr: DEFAULT_METRICS_ADDR.into(),
            observation: Variant::ClearanceCommands,
            trained_with: toml::Table::new(),
        }
    }
}

impl LearnerConfig {
    /// The preset's SAC values with every other setting at its default.
    pub fn with_preset(preset: Preset) -> Self {
        Self {
            sac: preset.sac(),
            ..Self::default()
        }
    }

    /// Refuses settings the learner cannot run with, naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::new("learner", m));
        if self.shards == 0 {
            return bad("shards must be ≥ 1");
        }
        if self.sac.publish_every == 0 {
            return bad("sac.publish_every must be ≥ 1");
        }
        if self.sac.threads < 0 {
            return bad("sac.threads must be ≥ 0 (0: chosen by measurement at start-up)");
        }
        if self.sac.batch_size == 0 || self.sac.hidden.iter().any(|&h| h < 1) {
            return bad("sac.batch_size and every sac.hidden width must be ≥ 1");
        }
        if !(self.sac.lr.is_finite() && self.sac.lr >= 0.0) {
            return bad("sac.lr must be finite and ≥ 0");
        }
        match self.sac.lr_final {
            Some(end) if !(end.is_finite() && end >= 0.0) => {
                return bad("sac.lr_final must be finite and ≥ 0");
            }
            None if self.sac.lr_decay_updates > 0 => {
                return bad("sac.lr_decay_updates needs sac.lr_final, the rate it decays to");
            }
            Some(_) if self.sac.lr_decay_updates == 0 => {
                return bad("sac.lr_final needs sac.lr_decay_updates ≥ 1, the updates it takes");
            }
            _ => {}
        }
        if !self.sac.privileged_hidden.is_empty() && !self.sac.privileged_critic {
            return bad(
                "sac.privileged_hidden hides inputs of the privileged critic: it needs sac.privileged_critic = true",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_learning_rate_falls_linearly_to_lr_final_and_stays() {
        let c = SacConfig {
            lr: 1e-3,
            lr_final: Some(1e-4),
            lr_decay_updates: 1_000,
            ..SacConfig::default()
        };
        assert_eq!(c.lr_at(0), 1e-3);
        assert!((c.lr_at(500) - 5.5e-4).abs() < 1e-12, "{}", c.lr_at(500));
        assert!((c.lr_at(1_000) - 1e-4).abs() < 1e-12);
        assert!((c.lr_at(50_000) - 1e-4).abs() < 1e-12);
        assert_eq!(SacConfig::default().lr_at(10_000), 1e-3);
    }

    #[test]
    fn a_decay_without_its_end_or_to_a_negative_rate_is_refused_by_name() {
        let with = |lr_final, lr_decay_updates| LearnerConfig {
            sac: SacConfig {
                lr_final,
                lr_decay_updates,
                ..SacConfig::default()
            },
            ..LearnerConfig::default()
        };
        let e = with(None, 100).validate().unwrap_err().to_string();
        assert!(
            e.contains("lr_decay_updates") && e.contains("lr_final"),
            "{e}"
        );
        let e = with(Some(-1e-4), 100).validate().unwrap_err().to_string();
        assert!(e.contains("sac.lr_final"), "{e}");
        let e = with(Some(f64::NAN), 10).validate().unwrap_err().to_string();
        assert!(e.contains("sac.lr_final"), "{e}");
        let e = with(Some(1e-4), 0).validate().unwrap_err().to_string();
        assert!(e.contains("lr_decay_updates ≥ 1"), "{e}");
        with(Some(1e-4), 100).validate().unwrap();
        with(None, 0).validate().unwrap();
    }

    #[test]
    fn hidden_privileged_inputs_need_the_privileged_critic_and_known_names() {
        let with = |privileged_critic| LearnerConfig {
            sac: SacConfig {
                privileged_critic,
                privileged_hidden: vec![PrivilegedInput::Delay],
                ..SacConfig::default()
            },
            ..LearnerConfig::default()
        };
        let e = with(false).validate().unwrap_err().to_string();
        assert!(
            e.contains("privileged_hidden") && e.contains("privileged_critic"),
            "{e}"
        );
        with(true).validate().unwrap();
        let read: SacConfig =
            toml::from_str("privileged_critic = true\nprivileged_hidden = [\"delay\", \"lag\"]")
                .unwrap();
        assert_eq!(
            read.privileged_hidden,
            vec![PrivilegedInput::Delay, PrivilegedInput::Lag]
        );
        let e = toml::from_str::<SacConfig>("privileged_hidden = [\"latency\"]")
            .unwrap_err()
            .to_string();
        assert!(e.contains("latency") && e.contains("delay"), "{e}");
    }
}
