//! How the fleet starts each role: the role's full config, built from the fleet file as
//! typed data (`deadend_common::config`), written to `RUN_DIR/roles/NAME.toml`, and the
//! binary started with `--config` on it. No setting travels as a flag string, so a
//! setting exists once, in its role's struct, and the file shows exactly what a process
//! ran with.

use crate::config::FleetConfig;
use crate::hosts::HostRole;
use crate::process::RoleSpec;
use anyhow::{Context, bail};
use deadend_common::config::actor::{ActorConfig, RecordConfig};
use deadend_common::config::evaluator::WatchSettings;
use deadend_common::config::learner::{LearnerCheckpointConfig, LearnerConfig};
use deadend_common::config::replay::{
    CheckpointConfig, RateLimiterConfig, SamplerConfig, SamplerKind, ServiceConfig, ShardConfig,
};
use deadend_common::config::router::RouterConfig;
use deadend_common::config::transport::{
    Backend, TransportConfig, ZenohConfig, ZenohMode, ZenohTls,
};
use deadend_common::world::scenario::Tier;
use std::path::{Path, PathBuf};

/// The binaries and the fleet file, ready to describe any role's process.
pub struct RoleSpecs {
    cfg: FleetConfig,
    namespace: String,
    roles_dir: PathBuf,
    /// Where the role binaries are; each is looked for when its role is started, so a
    /// host carries only the binaries of the roles it runs.
    bin_dir: PathBuf,
    /// Every role in a pod of its own (deploy/k8s): the evaluator pulls checkpoints,
    /// the learner resumes from its newest one after a restart.
    pods: bool,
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
        use crate::hosts::HostRole::*;
        let needed = [
            (cfg.runs(Router), "deadend-router"),
            (cfg.runs(Shards), "deadend-replay"),
            (cfg.runs(Learner), "deadend-learner"),
            (cfg.runs(Evaluator) && cfg.evaluator.enabled, "deadend-eval"),
            (!cfg.actor_ids().is_empty(), "deadend-actor"),
        ];
        // Checked up front, so a missing binary stops the start before anything runs.
        for (_, name) in needed.iter().filter(|(n, _)| *n) {
            binary(&bin_dir, name)?;
        }
        Ok(Self {
            cfg: cfg.clone(),
            namespace: namespace.into(),
            roles_dir,
            bin_dir,
            pods: false,
        })
    }

    /// Writes the role files of a fleet whose roles run as pods (deploy/k8s) into
    /// `dir`: router, shard, learner, coordinator, actor, evaluator. Shard 0's and
    /// actor 0's stand for every shard and actor: each pod names its own with
    /// `--shard` / `--actor-id`, and its `/metrics` address with `--metrics-addr`.
    /// The same code writes a local fleet's files, so the two cannot drift apart.
    pub fn render_pod_roles(cfg: &FleetConfig, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
        cfg.validate_sections()?;
        let Some(network) = cfg.network.clone() else {
            bail!("pod role files need a [network] section naming the router");
        };
        let Some(namespace) = cfg.namespace.clone() else {
            bail!("pod role files need `namespace`");
        };
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let mut cfg = cfg.clone();
        cfg.derive_seeds();
        let specs = Self {
            cfg: cfg.clone(),
            namespace: namespace.clone(),
            roles_dir: dir.to_path_buf(),
            bin_dir: PathBuf::new(),
            pods: true,
        };
        let router = RouterConfig {
            listen: vec![network.router.clone()],
            namespace: namespace.clone(),
            tls: network
                .certificates
                .as_deref()
                .map(|d| ZenohTls::in_dir(d, "router")),
            ..RouterConfig::default()
        };
        let coordinator = deadend_common::config::coordinator::CoordinatorConfig {
            curriculum: cfg.curriculum,
            transport: specs.transport("coordinator"),
            state_dir: Some(cfg.run_dir.join("coordinator")),
            ..Default::default()
        };
        Ok(vec![
            write_config(dir, "router", &router)?,
            write_config(dir, "shard", &specs.shard_config(0))?,
            write_config(dir, "learner", &{
                let mut l = specs.learner_config()?;
                // The image says which commit runs; the file stays the same across commits.
                l.trained_with.remove("commit");
                l
            })?,
            write_config(dir, "coordinator", &coordinator)?,
            write_config(
                dir,
                "actor",
                &specs.actor_config(0, cfg.curriculum.start, false),
            )?,
            write_config(dir, "evaluator", &specs.evaluator_config())?,
        ])
    }

    /// Where the learner keeps its checkpoints (and the evaluator watches).
    pub(crate) fn learner_dir(&self) -> PathBuf {
        self.cfg.run_dir.join("learner")
    }

    /// The transport every role of this fleet uses: iceoryx2 on one host; across
    /// hosts, zenoh in client mode through the router.
    /// `role` names the certificate it shows when the fleet runs with mutual TLS.
    pub(crate) fn transport(&self, role: &str) -> TransportConfig {
        TransportConfig {
            namespace: self.namespace.clone(),
            ..match &self.cfg.network {
                None => TransportConfig::default(),
                Some(n) => TransportConfig {
                    backend: Backend::Zenoh,
                    zenoh: self.router_client(n, role),
                    ..TransportConfig::default()
                },
            }
        }
    }

    /// A shard's transport, its subscriber deep enough for every batch its actors may
    /// have in flight: each of the `ceil(actors / shards)` actors that write to it keeps
    /// up to `ack_window` batches unacknowledged over zenoh, and a zenoh subscriber whose
    /// queue is full holds up its whole session (acknowledgements and samples too). So
    /// the depth grows with the fleet instead of capping it at queue_depth / ack_window
    /// (16) actors a shard.
    fn shard_transport(&self) -> TransportConfig {
        let t = self.transport("shard");
        let per_shard = self.cfg.actors.count.div_ceil(self.cfg.shards.count.max(1)) as usize;
        let in_flight = per_shard * ActorConfig::default().ack_window as usize;
        TransportConfig {
            queue_depth: t.queue_depth.max(in_flight + 16),
            ..t
        }
    }

    fn router_client(&self, n: &crate::hosts::NetworkConfig, role: &str) -> ZenohConfig {
        ZenohConfig {
            mode: ZenohMode::Client,
            listen: Vec::new(),
            connect: vec![n.router.clone()],
            tls: n.certificates.as_deref().map(|d| ZenohTls::in_dir(d, role)),
            access_control: false,
        }
    }

    /// Where this host's processes serve `/metrics`.
    fn metrics_addr(&self) -> String {
        self.cfg.host().map_or_else(
            || deadend_common::config::DEFAULT_METRICS_ADDR.to_string(),
            |h| h.metrics_addr(),
        )
    }

    /// The router of a fleet across hosts.
    pub(crate) fn router(&self) -> anyhow::Result<Option<RoleSpec>> {
        let Some(n) = self
            .cfg
            .network
            .as_ref()
            .filter(|_| self.cfg.runs(HostRole::Router))
        else {
            return Ok(None);
        };
        let bin = &binary(&self.bin_dir, "deadend-router")?;
        let config = RouterConfig {
            listen: vec![n.router.clone()],
            metrics_addr: self.metrics_addr(),
            namespace: self.namespace.clone(),
            tls: n
                .certificates
                .as_deref()
                .map(|d| ZenohTls::in_dir(d, "router")),
        };
        let path = write_config(&self.roles_dir, "router", &config)?;
        Ok(Some(self.spec("router".into(), bin, &[], path)))
    }

    fn spec(&self, name: String, program: &Path, pre: &[&str], config: PathBuf) -> RoleSpec {
        let mut args: Vec<String> = pre.iter().map(|s| s.to_string()).collect();
        args.extend(["--config".into(), config.to_string_lossy().into_owned()]);
        RoleSpec {
            name,
            program: program.to_path_buf(),
            args,
            nice: 0,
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
            transport: self.shard_transport(),
            checkpoint: CheckpointConfig {
                dir: Some(self.cfg.run_dir.join(format!("shard-{i}"))),
                interval_s: s.checkpoint_interval_s,
                write_ahead_log: s.write_ahead_log,
                fsync_interval_s: s.fsync_interval_s,
                ledger: s.ledger,
            },
            seed: s.seed.wrapping_add(i as u64),
            metrics_addr: self.metrics_addr(),
            ..ServiceConfig::default()
        }
    }

    pub(crate) fn shard(&self, i: u32) -> anyhow::Result<RoleSpec> {
        let name = format!("shard-{i}");
        let path = write_config(&self.roles_dir, &name, &self.shard_config(i))?;
        Ok(self.spec(name, &binary(&self.bin_dir, "deadend-replay")?, &[], path))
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
            transport: self.transport("learner"),
            checkpoint: LearnerCheckpointConfig {
                dir: Some(dir),
                every_updates: l.checkpoint_every,
                every_seconds: l.checkpoint_every_s,
                keep_last: l.keep_last,
                keep_top: l.keep_top,
                keep_curve_s: l.keep_curve_s,
                scores_slice: Some(self.evaluator_config().slice().to_string()),
                // Across hosts the evaluator pulls checkpoints through the router.
                serve: self
                    .cfg
                    .network
                    .as_ref()
                    .map(|n| self.router_client(n, "learner")),
                // A pod restarted on its volume goes on from its newest checkpoint.
                resume_newest: self.pods,
            },
            resume,
            metrics_addr: self.metrics_addr(),
            observation: self.cfg.actors.env.observation,
            trained_with: crate::run_folder::trained_with(&self.cfg)?,
            ..LearnerConfig::default()
        })
    }

    pub(crate) fn learner(&self) -> anyhow::Result<RoleSpec> {
        let path = write_config(&self.roles_dir, "learner", &self.learner_config()?)?;
        let bin = binary(&self.bin_dir, "deadend-learner")?;
        Ok(self.spec("learner".into(), &bin, &["train"], path))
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
            max_steps_per_s: a.max_steps_per_s,
            tier,
            pool: a.pool,
            record: RecordConfig {
                dir: (a.record_every > 0).then(|| self.cfg.run_dir.join("episodes")),
                every: a.record_every.max(1),
            },
            env: a.env,
            transport: self.transport("actor"),
            metrics_addr: self.metrics_addr(),
            ..ActorConfig::default()
        }
    }

    pub(crate) fn actor(&self, i: u32, tier: Tier, warm: bool) -> anyhow::Result<RoleSpec> {
        let name = format!("actor-{i}");
        let path = write_config(&self.roles_dir, &name, &self.actor_config(i, tier, warm))?;
        Ok(self.spec(name, &binary(&self.bin_dir, "deadend-actor")?, &[], path))
    }

    pub(crate) fn evaluator_config(&self) -> WatchSettings {
        let e = &self.cfg.evaluator;
        // On another host than the learner it pulls each new checkpoint through the
        // router into a folder of its own; beside the learner it reads the learner's.
        let pulls = self.cfg.network.is_some() && (self.pods || !self.cfg.runs(HostRole::Learner));
        WatchSettings {
            dir: Some(if pulls {
                self.cfg.run_dir.join("learner-pulled")
            } else {
                self.learner_dir()
            }),
            out: self.cfg.run_dir.join("eval"),
            validation_seed: e.validation_seed,
            validation_instances: e.instances,
            validation_last_tier: e.last_tier,
            interval_s: e.interval_s,
            metrics_addr: self.metrics_addr(),
            pull: pulls.then(|| self.transport("evaluator")),
            robot: e.robot,
            ..WatchSettings::default()
        }
    }

    pub(crate) fn evaluator(&self) -> anyhow::Result<Option<RoleSpec>> {
        if !self.cfg.evaluator.enabled {
            return Ok(None);
        }
        let bin = &binary(&self.bin_dir, "deadend-eval")?;
        let path = write_config(&self.roles_dir, "evaluator", &self.evaluator_config())?;
        Ok(Some(RoleSpec {
            nice: self.cfg.evaluator.nice,
            ..self.spec("evaluator".into(), bin, &["watch"], path)
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The keys of `got` whose values differ from `default`'s (or that only one has).
    fn differing(got: &impl serde::Serialize, default: &impl serde::Serialize) -> Vec<String> {
        fn walk(at: &str, a: &toml::Table, b: &toml::Table, out: &mut Vec<String>) {
            let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
            for k in keys {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match (a.get(k), b.get(k)) {
                    (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                        walk(&path, x, y, out)
                    }
                    (x, y) if x != y => out.push(path),
                    _ => {}
                }
            }
        }
        let (a, b) = (
            toml::Table::try_from(got).unwrap(),
            toml::Table::try_from(default).unwrap(),
        );
        let mut out = Vec::new();
        walk("", &a, &b, &mut out);
        out
    }

    /// Holds `got` to its binary's defaults but for the keys the fleet sets because it
    /// runs the roles together: where they meet, where they write, which one each is.
    fn holds(
        role: &str,
        got: &impl serde::Serialize,
        default: &impl serde::Serialize,
        wiring: &[&str],
    ) -> Vec<String> {
        let extra: Vec<String> = differing(got, default)
            .into_iter()
            .filter(|k| {
                !wiring
                    .iter()
                    .any(|w| k == w || k.starts_with(&format!("{w}.")))
            })
            .collect();
        extra.into_iter().map(|k| format!("{role}: {k}")).collect()
    }

    #[test]
    fn a_shard_queue_holds_every_batch_its_actors_may_have_in_flight() {
        let specs = |actors: u32| {
            let mut cfg: FleetConfig = toml::from_str("").unwrap();
            cfg.actors.count = actors;
            RoleSpecs {
                cfg,
                namespace: "ns".into(),
                roles_dir: "roles".into(),
                bin_dir: "bin".into(),
                pods: false,
            }
        };
        let depth = |actors| specs(actors).shard_config(0).transport.queue_depth;
        let default = TransportConfig::default().queue_depth;
        assert_eq!(depth(2), default, "a small fleet keeps the default");
        // 64 actors, 2 shards: 32 a shard, 4 batches each in flight.
        assert!(depth(64) >= 32 * 4, "{}", depth(64));
        assert!(depth(128) >= 64 * 4, "{}", depth(128));
    }

    /// One source of defaults: a fleet file that sets nothing runs every role as its
    /// binary runs by hand, but for the wiring.
    #[test]
    fn an_empty_fleet_file_gives_each_role_its_binarys_defaults() {
        let cfg: FleetConfig = toml::from_str("").unwrap();
        let specs = RoleSpecs {
            cfg,
            namespace: "ns".into(),
            roles_dir: "roles".into(),
            bin_dir: "bin".into(),
            pods: false,
        };
        let wiring = ["transport", "metrics_addr", "shards"];
        let mut extra = holds(
            "replay",
            &specs.shard_config(0),
            &ServiceConfig::default(),
            &[&wiring[..], &["checkpoint.dir"]].concat(),
        );
        extra.extend(holds(
            "learner",
            &specs.learner_config().unwrap(),
            &LearnerConfig::default(),
            &[
                &wiring[..],
                &["checkpoint.dir", "checkpoint.scores_slice", "trained_with"],
            ]
            .concat(),
        ));
        extra.extend(holds(
            "actor",
            &specs.actor_config(0, Tier::Easy, false),
            &ActorConfig::default(),
            &[&wiring[..], &["record.dir"]].concat(),
        ));
        extra.extend(holds(
            "eval",
            &specs.evaluator_config(),
            &WatchSettings::default(),
            &[&wiring[..], &["dir", "out"]].concat(),
        ));
        assert!(
            extra.is_empty(),
            "the fleet's role files differ from the binaries' own defaults in {extra:?}: a \
             default belongs in common/src/config/, not in the fleet"
        );
    }
}
