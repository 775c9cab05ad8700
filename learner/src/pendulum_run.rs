//! The proof that the learner learns: SAC on the Rust Pendulum-v1, end to end through
//! the same update code the fleet uses, acting through the same pure-Rust policy the
//! actors use (weights exported every `publish_every` updates, so the acting policy
//! lags the learner as it does in the fleet). Uniform replay in process; one update per
//! env step after `learning_starts`, as Stable Baselines3's SAC does.

use crate::sac::{Sac, SacBatch, SacConfig};
use deadend_common::policy::{Policy, PolicyScratch};
use deadend_common::sim::pendulum::{ACT_DIM, OBS_DIM, Pendulum};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::time::Instant;

/// Run settings; every default is the value shown.
#[derive(Debug, Clone)]
pub struct PendulumRun {
    pub sac: SacConfig,
    /// Env steps in all (20,000).
    pub steps: usize,
    /// Uniformly random actions before this many steps, and no updates (1,000).
    pub learning_starts: usize,
    /// Env steps between evaluations (2,000).
    pub eval_every: usize,
    /// Deterministic episodes per evaluation (10).
    pub eval_episodes: usize,
    pub seed: u64,
}

/// The proof run's learning rate on the default preset: CleanRL's 3e-4, with which its
/// figures were measured (the dead-end preset's own is 1e-3).
pub const PENDULUM_LR: f64 = 3e-4;

impl Default for PendulumRun {
    fn default() -> Self {
        Self {
            sac: SacConfig {
                lr: PENDULUM_LR,
                ..SacConfig::default()
            },
            steps: 20_000,
            learning_starts: 1_000,
            eval_every: 2_000,
            eval_episodes: 10,
            seed: 0,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct PendulumReport {
    /// (env steps, mean deterministic return over `eval_episodes`).
    pub evals: Vec<(usize, f64)>,
    /// Return of every training episode, in order.
    pub train_returns: Vec<f64>,
    pub updates: u64,
    pub updates_per_second: f64,
    pub final_alpha: f64,
}

/// Mean return of the deterministic policy over `episodes` fresh episodes.
pub fn evaluate(policy: &Policy, episodes: usize, seed: u64) -> f64 {
    let mut env = Pendulum::new(seed);
    let mut scratch = PolicyScratch::default();
    let mut total = 0.0;
    for _ in 0..episodes {
        let mut obs = env.reset();
        loop {
            let mut a = [0.0f32];
            policy.mean_actions(&obs, 1, &mut scratch, &mut a);
            let s = env.step(a[0]);
            total += s.reward as f64;
            obs = s.obs;
            if s.truncated {
                break;
            }
        }
    }
    total / episodes as f64
}

struct Buffer {
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next: Vec<f32>,
    term: Vec<f32>,
}

pub fn run(cfg: &PendulumRun) -> PendulumReport {
    assert!(
        !cfg.sac.privileged_critic,
        "{}",
        crate::sac::IN_PROCESS_HAS_NO_CONDITIONS
    );
    let mut sac = Sac::new(cfg.sac.clone(), OBS_DIM, ACT_DIM);
    let mut version = 0u64;
    let mut policy = Policy::new(sac.policy_weights(version)).expect("fresh weights");
    let mut scratch = PolicyScratch::default();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(cfg.seed);
    let mut env = Pendulum::new(cfg.seed.wrapping_add(1));
    let mut buf = Buffer {
        obs: Vec::with_capacity(cfg.steps * OBS_DIM),
        act: Vec::with_capacity(cfg.steps),
        rew: Vec::with_capacity(cfg.steps),
        next: Vec::with_capacity(cfg.steps * OBS_DIM),
        term: Vec::with_capacity(cfg.steps),
    };
    let bs = cfg.sac.batch_size;
    let (mut bo, mut ba, mut br, mut bn, mut bt) = (
        vec![0.0f32; bs * OBS_DIM],
        vec![0.0f32; bs],
        vec![0.0f32; bs],
        vec![0.0f32; bs * OBS_DIM],
        vec![0.0f32; bs],
    );
    let mut report = PendulumReport {
        evals: vec![],
        train_returns: vec![],
        updates: 0,
        updates_per_second: 0.0,
        final_alpha: 0.0,
    };
    let mut obs = env.reset();
    let mut episode_return = 0.0;
    let mut update_time = 0.0;
    for step in 0..cfg.steps {
        let action = if step < cfg.learning_starts {
            rng.random_range(-1.0f32..=1.0)
        } else {
            let mut a = [0.0f32];
            policy.sample_actions(&obs, 1, &mut rng, &mut scratch, &mut a);
            a[0]
        };
        let s = env.step(action);
        buf.obs.extend_from_slice(&obs);
        buf.act.push(action);
        buf.rew.push(s.reward);
        buf.next.extend_from_slice(&s.obs);
        // Truncation is not termination: the target still bootstraps from s′.
        buf.term.push(0.0);
        episode_return += s.reward as f64;
        obs = s.obs;
        if s.truncated {
            report.train_returns.push(episode_return);
            episode_return = 0.0;
            obs = env.reset();
        }
        if step + 1 >= cfg.learning_starts {
            let n = buf.rew.len();
            for k in 0..bs {
                let i = rng.random_range(0..n);
                bo[k * OBS_DIM..(k + 1) * OBS_DIM]
                    .copy_from_slice(&buf.obs[i * OBS_DIM..(i + 1) * OBS_DIM]);
                bn[k * OBS_DIM..(k + 1) * OBS_DIM]
                    .copy_from_slice(&buf.next[i * OBS_DIM..(i + 1) * OBS_DIM]);
                ba[k] = buf.act[i];
                br[k] = buf.rew[i];
                bt[k] = buf.term[i];
            }
            let t0 = Instant::now();
            let batch = SacBatch::from_slices(bs, &bo, &ba, &br, &bn, &bt, None, sac.device);
            sac.update(&batch);
            update_time += t0.elapsed().as_secs_f64();
            if sac.updates.is_multiple_of(cfg.sac.publish_every) {
                version += 1;
                policy = Policy::new(sac.policy_weights(version)).expect("finite weights");
            }
        }
        if (step + 1) % cfg.eval_every == 0 || step + 1 == cfg.steps {
            let current = Policy::new(sac.policy_weights(version)).expect("finite weights");
            let ret = evaluate(&current, cfg.eval_episodes, cfg.seed ^ 0xE7A1);
            tracing::info!(
                step = step + 1,
                eval_return = ret,
                alpha = sac.alpha(),
                "evaluation"
            );
            report.evals.push((step + 1, ret));
        }
    }
    report.updates = sac.updates;
    report.updates_per_second = sac.updates as f64 / update_time.max(1e-9);
    report.final_alpha = sac.alpha();
    report
}
