//! N environments stepped together with automatic reset, for actors.
//!
//! When an episode ends, the step's result carries its final observation in
//! `final_obs[i]` (what a replay buffer needs as the last next-observation) while
//! `obs[i]` is already the first observation of the next episode. Env `i`'s `k`-th
//! episode runs task `(i + k·N) mod T` with LiDAR-noise seed `mix(seed, i, k)`, so a
//! vectorised run is reproducible from its seed.

use crate::sim::env::{DeadEndEnv, EnvConfig, StepInfo, StepOutcome, Task};
use crate::sim::observation::OBS_DIM;
use std::sync::Arc;

/// Statistics of a finished episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeStats {
    pub env: usize,
    pub task: usize,
    pub episode_return: f64,
    pub steps: u32,
    pub collisions: u32,
    pub reached_goal: bool,
    pub crashed: bool,
    pub truncated: bool,
}

/// What one vectorised step produced (buffers are reused between steps).
#[derive(Debug, Clone, Default)]
pub struct VecStep {
    /// N × 45 observations, row-major.
    pub obs: Vec<f32>,
    pub rewards: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    /// For envs whose episode ended this step: the terminal observation.
    pub final_obs: Vec<Option<[f32; OBS_DIM]>>,
    /// Episodes that ended this step.
    pub finished: Vec<EpisodeStats>,
    pub infos: Vec<StepInfo>,
}

/// The caller's buffers [`VecEnv::step_into`] writes one step into: N rows each.
#[derive(Debug)]
pub struct StepBuffers<'a> {
    /// N × width observations, row-major: the next episode's first where one ended.
    pub obs: &'a mut [f32],
    pub rewards: &'a mut [f32],
    pub terminated: &'a mut [bool],
    pub truncated: &'a mut [bool],
    /// N × width: the terminal observation of the envs whose episode ended this step.
    pub final_obs: &'a mut [f32],
    /// Which envs' episode ended this step (terminated or truncated).
    pub ended: &'a mut [bool],
}

impl StepBuffers<'_> {
    /// The row width, after checking that every buffer holds N rows.
    fn check(&self, n: usize) -> usize {
        assert!(
            n > 0 && self.obs.len().is_multiple_of(n),
            "obs holds N rows"
        );
        let width = self.obs.len() / n;
        assert!(
            width <= OBS_DIM,
            "an observation row is at most OBS_DIM wide"
        );
        assert_eq!(
            self.final_obs.len(),
            n * width,
            "final_obs holds N rows like obs"
        );
        for len in [
            self.rewards.len(),
            self.terminated.len(),
            self.truncated.len(),
            self.ended.len(),
        ] {
            assert_eq!(len, n, "one reward, flag and mark per environment");
        }
        width
    }
}

pub struct VecEnv {
    envs: Vec<DeadEndEnv>,
    tasks: Vec<Arc<Task>>,
    task_of: Vec<usize>,
    episode_of: Vec<u64>,
    returns: Vec<f64>,
    seed: u64,
    out: VecStep,
}

/// SplitMix64 finaliser over (seed, env, episode).
pub fn mix(seed: u64, env: u64, episode: u64) -> u64 {
    let mut z = seed
        ^ env.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ episode.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl VecEnv {
    /// `n` environments cycling through `tasks` (must be non-empty).
    pub fn new(tasks: Vec<Arc<Task>>, n: usize, cfg: EnvConfig, seed: u64) -> Self {
        assert!(!tasks.is_empty(), "VecEnv needs at least one task");
        let envs = (0..n)
            .map(|i| DeadEndEnv::new(tasks[i % tasks.len()].clone(), cfg))
            .collect();
        Self {
            envs,
            task_of: (0..n).map(|i| i % tasks.len()).collect(),
            episode_of: vec![0; n],
            returns: vec![0.0; n],
            tasks,
            seed,
            out: VecStep::default(),
        }
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }
    pub fn envs(&self) -> &[DeadEndEnv] {
        &self.envs
    }

    /// Index into the task list of the episode env `i` is playing.
    pub fn task_index(&self, i: usize) -> usize {
        self.task_of[i]
    }

    /// Replaces the task list (must be non-empty); each env keeps its current episode
    /// and draws its next one from the new list by the same rule.
    /// Scales every env's randomised condition ranges from its next episode on.
    pub fn set_randomise_scale(&mut self, scale: f64) {
        for e in &mut self.envs {
            e.set_randomise_scale(scale);
        }
    }

    pub fn set_tasks(&mut self, tasks: Vec<Arc<Task>>) {
        assert!(!tasks.is_empty(), "VecEnv needs at least one task");
        self.tasks = tasks;
    }

    /// Resets every env to its first episode; returns N × OBS_DIM observations.
    pub fn reset(&mut self) -> &[f32] {
        let n = self.envs.len();
        self.out.obs.resize(n * OBS_DIM, 0.0);
        for i in 0..n {
            self.episode_of[i] = 0;
            self.returns[i] = 0.0;
            self.task_of[i] = i % self.tasks.len();
            self.envs[i].set_task(self.tasks[self.task_of[i]].clone());
            let o = self.envs[i].reset(mix(self.seed, i as u64, 0));
            self.out.obs[i * OBS_DIM..(i + 1) * OBS_DIM].copy_from_slice(&o);
        }
        &self.out.obs
    }

    /// Steps every env with its action (one (v̂, δ̂) per env).
    pub fn step(&mut self, actions: &[[f32; 2]]) -> &VecStep {
        let n = self.envs.len();
        assert_eq!(actions.len(), n, "one action per environment");
        self.out.obs.resize(n * OBS_DIM, 0.0);
        self.out.rewards.resize(n, 0.0);
        self.out.terminated.resize(n, false);
        self.out.truncated.resize(n, false);
        self.out.final_obs.resize(n, None);
        self.out.infos.resize(n, StepInfo::default());
        self.out.finished.clear();
        for (i, &action) in actions.iter().enumerate() {
            let (r, next) = self.advance(i, action);
            let out = &mut self.out;
            out.rewards[i] = r.reward as f32;
            out.terminated[i] = r.terminated;
            out.truncated[i] = r.truncated;
            out.infos[i] = r.info;
            let row = &mut out.obs[i * OBS_DIM..(i + 1) * OBS_DIM];
            match next {
                Some((first, stats)) => {
                    out.final_obs[i] = Some(r.obs);
                    out.finished.push(stats);
                    row.copy_from_slice(&first);
                }
                None => {
                    out.final_obs[i] = None;
                    row.copy_from_slice(&r.obs);
                }
            }
        }
        &self.out
    }

    /// As [`VecEnv::step`], writing into the caller's buffers instead of its own (a
    /// Python caller's NumPy arrays): `actions` holds N rows of (v̂, δ̂), `obs` and
    /// `final_obs` N rows of any width up to [`OBS_DIM`] (a layout's `dim()`: the
    /// first that many numbers of each observation). An env whose episode ended gets its
    /// terminal observation in its `final_obs` row and `ended` set; the other rows of
    /// `final_obs` keep what they held. Returns the episodes that ended.
    pub fn step_into(&mut self, actions: &[f32], out: StepBuffers<'_>) -> &[EpisodeStats] {
        let n = self.envs.len();
        let width = out.check(n);
        assert_eq!(actions.len(), 2 * n, "one (v̂, δ̂) row per environment");
        self.out.finished.clear();
        for i in 0..n {
            let (r, next) = self.advance(i, [actions[2 * i], actions[2 * i + 1]]);
            out.rewards[i] = r.reward as f32;
            out.terminated[i] = r.terminated;
            out.truncated[i] = r.truncated;
            let row = i * width..(i + 1) * width;
            out.ended[i] = next.is_some();
            match next {
                Some((first, stats)) => {
                    out.final_obs[row.clone()].copy_from_slice(&r.obs[..width]);
                    out.obs[row].copy_from_slice(&first[..width]);
                    self.out.finished.push(stats);
                }
                None => out.obs[row].copy_from_slice(&r.obs[..width]),
            }
        }
        &self.out.finished
    }

    /// Starts a new run of episodes from `seed`, as a fresh `VecEnv` with that seed
    /// would, writing the first observations into `obs` (N rows, as in
    /// [`VecEnv::step_into`]).
    pub fn reset_into(&mut self, seed: u64, obs: &mut [f32]) {
        self.seed = seed;
        let n = self.envs.len();
        assert!(
            n > 0 && obs.len().is_multiple_of(n) && obs.len() / n <= OBS_DIM,
            "obs holds N rows of at most OBS_DIM"
        );
        let width = obs.len() / n;
        let first = self.reset().to_vec();
        for i in 0..n {
            obs[i * width..(i + 1) * width]
                .copy_from_slice(&first[i * OBS_DIM..i * OBS_DIM + width]);
        }
    }

    /// Abandons env `i`'s episode and starts its next one, as if the episode had ended
    /// (a Gymnasium `reset()` without a seed); returns the first observation.
    pub fn next_episode(&mut self, i: usize) -> [f32; OBS_DIM] {
        self.returns[i] = 0.0;
        self.begin_next(i)
    }

    /// One env's step; when its episode ends, also the next episode's first observation
    /// and the ended episode's statistics.
    fn advance(
        &mut self,
        i: usize,
        action: [f32; 2],
    ) -> (StepOutcome, Option<([f32; OBS_DIM], EpisodeStats)>) {
        let r = self.envs[i].step(action);
        self.returns[i] += r.reward;
        if !(r.terminated || r.truncated) {
            return (r, None);
        }
        let stats = EpisodeStats {
            env: i,
            task: self.task_of[i],
            episode_return: self.returns[i],
            steps: r.info.steps,
            collisions: r.info.collisions,
            reached_goal: r.info.reached_goal,
            crashed: r.info.crashed,
            truncated: r.truncated,
        };
        self.returns[i] = 0.0;
        let first = self.begin_next(i);
        (r, Some((first, stats)))
    }

    /// Moves env `i` to its next episode: the `k`-th plays task `(i + k·N) mod T` with
    /// noise seed `mix(seed, i, k)`.
    fn begin_next(&mut self, i: usize) -> [f32; OBS_DIM] {
        let n = self.envs.len();
        self.episode_of[i] += 1;
        let k = self.episode_of[i];
        self.task_of[i] = (i + k as usize * n) % self.tasks.len();
        self.envs[i].set_task(self.tasks[self.task_of[i]].clone());
        self.envs[i].reset(mix(self.seed, i as u64, k))
    }
}
