//! How the fleet starts each role: the role's full config, built from the fleet file as
//! typed data (`deadend_common::config`), written to `RUN_DIR/roles/NAME.toml`, and the
//! binary started with `--config` on it. No setting travels as a flag string, so a
//! setting exists once, in its role's struct, and the file shows exactly what a process
//! ran with.

use crate::config::FleetConfig;
use crate::process::RoleSpec;
use anyhow::{Context, bail};
use deadend_common::config::actor::{ActorConfig, RecordConfig};
use deadend_common::config::evaluator::WatchSettings;
use deadend_common::config::learner::{LearnerCheckpointConfig, LearnerConfig};
use deadend_common::config::replay::{
    CheckpointConfig, RateLimiterConfig, SamplerConfig, SamplerKind, ServiceConfig, ShardConfig,
};
use deadend_common::config::transport::TransportConfig;
use deadend_common::world::scenario::Tier;
use std::path::{Path, PathBuf};

/// The binaries and the fleet file, ready to describe any role's process.
pub(crate) struct RoleSpecs {
    cfg: FleetConfig,
    namespace: String,
    roles_dir: PathBuf,
    replay_bin: PathBuf,
    learner_bin: PathBuf,
    actor_bin: PathBuf,
    eval_bin: Option<PathBuf>,
}

fn binary(dir: &Path, name: &str) -> anyhow::Result<PathBuf> {
    let p = dir.join(name);
    if !p.exists() {
        bail!(
            "{} not found: build the workspace first (cargo build --release) or set bin_dir",
            p.display()
        );
    }
    Ok(p)
}

/// Writes `config` as `DIR/NAME.toml` and returns the path.
fn write_config(dir: &Path, name: &str, config: &impl serde::Serialize) -> anyhow::Result<PathBuf> {
    let path = dir.join(format!("{name}.toml"));
    let text = toml::to_string_pretty(config).with_context(|| format!("{name}: config"))?;
    deadend_common::atomic_file::write_atomic(&path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

impl RoleSpecs {
    /// `cfg` must have its seeds derived; `roles_dir` is where the role files go.
    pub(crate) fn new(
        cfg: &FleetConfig,
        namespace: &str,
        roles_dir: PathBuf,
    ) -> anyhow::Result<Self> {
        let bin_dir = match &cfg.bin_dir {
            Some(d) => d.clone(),
            None => std::env::current_exe()?
                .parent()
                .context("launcher has no folder")?
                .to_path_buf(),
        };
        std::fs::create_dir_all(&roles_dir)
            .with_context(|| format!("cannot create {}", roles_dir.display()))?;
        Ok(Self {
            cfg: cfg.clone(),
            namespace: namespace.into(),
            roles_dir,
            replay_bin: binary(&bin_dir, "deadend-replay")?,
            learner_bin: binary(&bin_dir, "deadend-learner")?,
            actor_bin: binary(&bin_dir, "deadend-actor")?,
            eval_bin: if cfg.evaluator.enabled {
                Some(binary(&bin_dir, "deadend-eval")?)
            } else {
                None
            },
        })
    }

    /// Where the learner keeps its checkpoints (and the evaluator watches).
    pub(crate) fn learner_dir(&self) -> PathBuf {
        self.cfg.run_dir.join("learner")
    }

    fn transport(&self) -> TransportConfig {
        TransportConfig {
            namespace: self.namespace.clone(),
            ..TransportConfig::default()
        }
    }

    fn spec(&self, name: String, program: &Path, pre: &[&str], config: PathBuf) -> RoleSpec {
        let mut args: Vec<String> = pre.iter().map(|s| s.to_string()).collect();
        args.extend(["--config".into(), config.to_string_lossy().into_owned()]);
        RoleSpec {
            name,
            program: program.to_path_buf(),
            args,
        }
    }

    /// Shard `i`'s settings.
    pub(crate) fn shard_config(&self, i: u32) -> ServiceConfig {
        let s = &self.cfg.shards;
        ServiceConfig {
            shard: i,
            shards: s.count,
            storage: ShardConfig {
                capacity: s.capacity,
                sampler: match s.sampler {
                    SamplerKind::Uniform => SamplerConfig::Uniform,
                    SamplerKind::Prioritized => SamplerConfig::prioritized(),
                },
                rate_limiter: RateLimiterConfig {
                    min_size_to_sample: s.min_size,
                    samples_per_insert: s.samples_per_insert,
                    error_buffer: s.error_buffer,
                },
                ..ShardConfig::default()
            },
            transport: self.transport(),
            checkpoint: CheckpointConfig {
                dir: Some(self.cfg.run_dir.join(format!("shard-{i}"))),
                interval_s: s.checkpoint_interval_s,
            },
            seed: s.seed.wrapping_add(i as u64),
            ..ServiceConfig::default()
        }
    }

    pub(crate) fn shard(&self, i: u32) -> anyhow::Result<RoleSpec> {
        let name = format!("shard-{i}");
        let path = write_config(&self.roles_dir, &name, &self.shard_config(i))?;
        Ok(self.spec(name, &self.replay_bin, &[], path))
    }

    /// The learner's settings; it resumes from its newest checkpoint when there is one.
    pub(crate) fn learner_config(&self) -> anyhow::Result<LearnerConfig> {
        let l = &self.cfg.learner;
        let mut sac = self.cfg.sac_config()?;
        sac.threads = l.threads as i32;
        sac.device = l.device;
        sac.publish_every = l.publish_every;
        sac.seed = l.seed;
        let dir = self.learner_dir();
        let resume = deadend_common::net::checkpoint_store::latest(&dir)
            .is_ok()
            .then(|| dir.clone());
        Ok(LearnerConfig {
            sac,
            shards: self.cfg.shards.count,
            transport: self.transport(),
            checkpoint: LearnerCheckpointConfig {
                dir: Some(dir),
                every_updates: l.checkpoint_every,
                every_seconds: l.checkpoint_every_s,
                keep_last: l.keep_last,
                serve: None,
            },
            resume,
            trained_with: crate::run_folder::trained_with(&self.cfg)?,
            ..LearnerConfig::default()
        })
    }

    pub(crate) fn learner(&self) -> anyhow::Result<RoleSpec> {
        let path = write_config(&self.roles_dir, "learner", &self.learner_config()?)?;
        Ok(self.spec("learner".into(), &self.learner_bin, &["train"], path))
    }

    /// Actor `i` at `tier`; `warm`: a policy already exists (a resume, or an actor
    /// restarted mid-run), so it skips the random warm-up.
    pub(crate) fn actor_config(&self, i: u32, tier: Tier, warm: bool) -> ActorConfig {
        let a = &self.cfg.actors;
        ActorConfig {
            actor_id: i,
            shards: self.cfg.shards.count,
            envs: a.envs,
            seed: a.seed,
            warmup_steps: if warm { 0 } else { a.warmup_steps },
            deterministic_envs: a.deterministic_envs,
            tier,
            pool: a.pool,
            record: RecordConfig {
                dir: (a.record_every > 0).then(|| self.cfg.run_dir.join("episodes")),
                every: a.record_every.max(1),
            },
            env: a.env,
            transport: self.transport(),
            ..ActorConfig::default()
        }
    }

    pub(crate) fn actor(&self, i: u32, tier: Tier, warm: bool) -> anyhow::Result<RoleSpec> {
        let name = format!("actor-{i}");
        let path = write_config(&self.roles_dir, &name, &self.actor_config(i, tier, warm))?;
        Ok(self.spec(name, &self.actor_bin, &[], path))
    }

    pub(crate) fn evaluator_config(&self) -> WatchSettings {
        let e = &self.cfg.evaluator;
        WatchSettings {
            dir: Some(self.learner_dir()),
            out: self.cfg.run_dir.join("eval"),
            validation_seed: e.validation_seed,
            validation_instances: e.instances,
            interval_s: e.interval_s,
            ..WatchSettings::default()
        }
    }

    pub(crate) fn evaluator(&self) -> anyhow::Result<Option<RoleSpec>> {
        let Some(bin) = &self.eval_bin else {
            return Ok(None);
        };
        let path = write_config(&self.roles_dir, "evaluator", &self.evaluator_config())?;
        Ok(Some(self.spec("evaluator".into(), bin, &[], path)))
    }
}
