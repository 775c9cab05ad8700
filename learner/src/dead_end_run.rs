//! The learnability check: SAC on a small slice of easy training dead ends, in one
//! process, through the same update code the fleet's learner runs and the same
//! pure-Rust policy its actors act with (weights exported every `publish_every`
//! updates). Uniform replay in process; one update per `steps_per_update` env steps,
//! the replay ratio the fleet's rate limiter keeps (batch 256 / 8 = 32 samples per
//! insert). Bounded by env steps and by seconds, whichever comes first.

use crate::sac::{Sac, SacBatch, SacConfig};
use deadend_common::OBS_DIM;
use deadend_common::policy::{Policy, PolicyScratch};
use deadend_common::sim::env::{EnvConfig, Task};
use deadend_common::sim::vec_env::VecEnv;
use deadend_common::world::generator::{GeneratorConfig, generate_instance, instance_specs};
use deadend_common::world::scenario::Tier;
use deadend_common::world::seeds::Stream;
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::sync::Arc;
use std::time::{Duration, Instant};

const ACT_DIM: usize = 2;

/// Run settings; every default is the value shown.
#[derive(Debug, Clone)]
pub struct DeadEndRun {
    pub sac: SacConfig,
    /// The simulator (defaults: the `progress` reward).
    pub env: EnvConfig,
    /// Training-stream instances of `tier` (8).
    pub instances: usize,
    pub tier: Tier,
    /// Environments stepped together (8).
    pub envs: usize,
    /// Env steps (summed over envs) of uniformly random actions first (4,000).
    pub learning_starts: usize,
    /// Env steps per SAC update (8).
    pub steps_per_update: usize,
    /// Stop after this many env steps (200,000) ...
    pub max_env_steps: usize,
    /// ... or this much wall time (150 s).
    pub max_time: Duration,
    /// Seed of the instances, the env noise, the exploration and the replay draws.
    pub seed: u64,
}

impl Default for DeadEndRun {
    fn default() -> Self {
        Self {
            sac: SacConfig::default(),
            env: EnvConfig::default(),
            instances: 8,
            tier: Tier::Easy,
            envs: 8,
            learning_starts: 4_000,
            steps_per_update: 8,
            max_env_steps: 200_000,
            max_time: Duration::from_secs(150),
            seed: 0,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct DeadEndReport {
    /// Whether each finished training episode reached the goal, in order.
    pub goals: Vec<bool>,
    pub env_steps: usize,
    pub updates: u64,
    pub seconds: f64,
}

impl DeadEndReport {
    /// Goal rate over the last `n` episodes (all of them when fewer).
    pub fn recent_goal_rate(&self, n: usize) -> f64 {
        let tail = &self.goals[self.goals.len().saturating_sub(n)..];
        tail.iter().filter(|&&g| g).count() as f64 / tail.len().max(1) as f64
    }
}

/// One replayed transition.
struct Stored {
    obs: [f32; OBS_DIM],
    act: [f32; ACT_DIM],
    rew: f32,
    next: [f32; OBS_DIM],
    term: f32,
}

pub fn run(cfg: &DeadEndRun) -> anyhow::Result<DeadEndReport> {
    let started = Instant::now();
    let g = GeneratorConfig::default();
    let specs = instance_specs(
        Stream::Training,
        cfg.seed,
        0,
        cfg.instances,
        Some(cfg.tier),
        None,
        &g,
    );
    let tasks = specs
        .iter()
        .map(|s| Ok(Arc::new(Task::from_scenario(&generate_instance(s, &g)?))))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let n = cfg.envs;
    let mut venv = VecEnv::new(tasks, n, cfg.env, cfg.seed);
    let mut obs = venv.reset().to_vec();
    // The networks take the layout's own inputs; observations are stored OBS_DIM wide.
    let dim = cfg.env.observation.dim();
    anyhow::ensure!(
        !cfg.sac.privileged_critic,
        crate::sac::IN_PROCESS_HAS_NO_CONDITIONS
    );
    let mut sac = Sac::new(cfg.sac.clone(), dim, ACT_DIM);
    let mut version = 0u64;
    let mut policy = Policy::new(sac.policy_weights(version))?;
    let mut scratch = PolicyScratch::default();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(cfg.seed ^ 0x5AC);
    let mut replay: Vec<Stored> = Vec::with_capacity(cfg.max_env_steps);
    let bs = cfg.sac.batch_size;
    let (mut bo, mut ba, mut br, mut bn, mut bt) = (
        vec![0.0f32; bs * dim],
        vec![0.0f32; bs * ACT_DIM],
        vec![0.0f32; bs],
        vec![0.0f32; bs * dim],
        vec![0.0f32; bs],
    );
    let mut flat = vec![0.0f32; n * ACT_DIM];
    let mut actions = vec![[0.0f32; ACT_DIM]; n];
    let mut goals = Vec::new();
    let mut steps = 0usize;
    let mut owed = 0usize;
    while steps < cfg.max_env_steps && started.elapsed() < cfg.max_time {
        if steps < cfg.learning_starts {
            for a in &mut actions {
                *a = [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)];
            }
        } else {
            policy.sample_actions(&obs, n, &mut rng, &mut scratch, &mut flat);
            for (a, f) in actions.iter_mut().zip(flat.chunks_exact(ACT_DIM)) {
                *a = [f[0], f[1]];
            }
        }
        let step = venv.step(&actions);
        for i in 0..n {
            let next = match &step.final_obs[i] {
                Some(f) => *f,
                None => step.obs[i * OBS_DIM..(i + 1) * OBS_DIM].try_into()?,
            };
            replay.push(Stored {
                obs: obs[i * OBS_DIM..(i + 1) * OBS_DIM].try_into()?,
                act: actions[i],
                rew: step.rewards[i],
                next,
                // Truncated episodes still bootstrap; only real ends stop the return.
                term: step.terminated[i] as u8 as f32,
            });
        }
        goals.extend(step.finished.iter().map(|f| f.reached_goal));
        obs.copy_from_slice(&step.obs);
        steps += n;
        if steps < cfg.learning_starts {
            continue;
        }
        owed += n;
        while owed >= cfg.steps_per_update {
            owed -= cfg.steps_per_update;
            for k in 0..bs {
                let t = &replay[rng.random_range(0..replay.len())];
                bo[k * dim..(k + 1) * dim].copy_from_slice(&t.obs[..dim]);
                bn[k * dim..(k + 1) * dim].copy_from_slice(&t.next[..dim]);
                ba[k * ACT_DIM..(k + 1) * ACT_DIM].copy_from_slice(&t.act);
                br[k] = t.rew;
                bt[k] = t.term;
            }
            let batch = SacBatch::from_slices(bs, &bo, &ba, &br, &bn, &bt, None, sac.device);
            sac.update(&batch);
            if sac.updates.is_multiple_of(cfg.sac.publish_every) {
                version += 1;
                policy = Policy::new(sac.policy_weights(version))?;
            }
        }
    }
    Ok(DeadEndReport {
        goals,
        env_steps: steps,
        updates: sac.updates,
        seconds: started.elapsed().as_secs_f64(),
    })
}
