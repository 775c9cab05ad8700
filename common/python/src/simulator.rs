//! N dead-end environments stepped in one call, writing into NumPy arrays this object
//! owns: no per-env Python loop and no array built per step. The observation, reward
//! and flag arrays come in two sets used in turn, so the arrays a step returns stay
//! valid through the next step (what a learner storing (s, s') needs) and are
//! overwritten by the one after.

use crate::settings::{self, Conditions};
use deadend_common::geometry::Pose;
use deadend_common::sim::env::Task;
use deadend_common::sim::vec_env::{StepBuffers, VecEnv};
use deadend_common::world::export::episode::{self, Episode};
use deadend_common::world::scenario::Scenario;
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyIndexError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::sync::Arc;

/// What one ended episode was: (env, instance index, return, steps, collisions,
/// reached the goal, crashed, truncated).
type Ended = (usize, usize, f64, u32, u32, bool, bool, bool);

/// One set of the arrays a step writes.
struct StepArrays {
    obs: Py<PyArray2<f32>>,
    rewards: Py<PyArray1<f32>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
}

impl StepArrays {
    fn new(py: Python<'_>, n: usize, width: usize) -> Self {
        Self {
            obs: PyArray2::zeros(py, [n, width], false).unbind(),
            rewards: PyArray1::zeros(py, n, false).unbind(),
            terminated: PyArray1::zeros(py, n, false).unbind(),
            truncated: PyArray1::zeros(py, n, false).unbind(),
        }
    }
}

fn value_error(e: String) -> PyErr {
    PyValueError::new_err(e)
}

fn borrowed(what: &str) -> PyErr {
    PyRuntimeError::new_err(format!(
        "the {what} array is borrowed elsewhere in Rust; copy it before stepping again"
    ))
}

/// N environments over one list of instances; env i's k-th episode plays instance
/// (i + k·N) mod T with noise seed mix(seed, i, k), as the Rust `VecEnv` does.
#[pyclass(module = "deadend._native")]
pub struct VecSimulator {
    venv: VecEnv,
    scenarios: Vec<Arc<Scenario>>,
    width: usize,
    layout: &'static str,
    observation: String,
    sets: [StepArrays; 2],
    /// The set the next step writes.
    turn: usize,
    final_obs: Py<PyArray2<f32>>,
    ended: Py<PyArray1<bool>>,
    actions: Vec<f32>,
    /// Per env, this episode's poses and whether each step reversed (for `render`).
    paths: Option<Vec<(Vec<Pose>, Vec<bool>)>>,
}

#[pymethods]
impl VecSimulator {
    /// `observation`: a layout (unset: the training default, `clearance-commands`);
    /// `conditions`: a profile name or a TOML file; `conditions_keys`: the same keys as
    /// JSON; `config`: JSON of any other simulator keys (`max_steps`, `reward`, …) over
    /// the training defaults.
    #[new]
    #[pyo3(signature = (num_envs, seed=0, tier=None, split="training", instances=None, instance_seed=None, observation=None, conditions=None, conditions_keys=None, config=None, track_paths=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        num_envs: usize,
        seed: u64,
        tier: Option<&str>,
        split: &str,
        instances: Option<usize>,
        instance_seed: Option<u64>,
        observation: Option<&str>,
        conditions: Option<&str>,
        conditions_keys: Option<&str>,
        config: Option<&str>,
        track_paths: bool,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(value_error("num_envs: at least one environment".into()));
        }
        let named = match (conditions, conditions_keys) {
            (Some(_), Some(_)) => {
                return Err(value_error(
                    "conditions: name a profile or file, or give the keys, not both".into(),
                ));
            }
            (Some(n), None) => Some(Conditions::Named(n)),
            (None, Some(k)) => Some(Conditions::Keys(k)),
            (None, None) => None,
        };
        let cfg = settings::env_config(observation, named, config).map_err(value_error)?;
        // Generation runs on every core and needs no Python.
        let scenarios: Vec<Arc<Scenario>> = py
            .detach(|| settings::instances(split, tier, instances, instance_seed))
            .map_err(value_error)?
            .into_iter()
            .map(Arc::new)
            .collect();
        let tasks = scenarios
            .iter()
            .map(|s| Arc::new(Task::from_scenario(s)))
            .collect();
        let width = cfg.observation.dim();
        Ok(Self {
            venv: VecEnv::new(tasks, num_envs, cfg, seed),
            scenarios,
            width,
            layout: cfg.observation.layout(),
            observation: settings::variant_name(cfg.observation),
            sets: [
                StepArrays::new(py, num_envs, width),
                StepArrays::new(py, num_envs, width),
            ],
            turn: 0,
            final_obs: PyArray2::zeros(py, [num_envs, width], false).unbind(),
            ended: PyArray1::zeros(py, num_envs, false).unbind(),
            actions: vec![0.0; 2 * num_envs],
            paths: track_paths.then(|| vec![(Vec::new(), Vec::new()); num_envs]),
        })
    }

    /// Starts every env's first episode from `seed`; returns the N × dim observations.
    fn reset(&mut self, py: Python<'_>, seed: u64) -> PyResult<Py<PyArray2<f32>>> {
        let set = &self.sets[self.turn];
        let obs = set.obs.bind(py);
        {
            let mut rw = obs.try_readwrite().map_err(|_| borrowed("observation"))?;
            let slice = rw
                .as_slice_mut()
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            self.venv.reset_into(seed, slice);
        }
        let obs = obs.clone().unbind();
        self.turn ^= 1;
        self.restart_paths(None);
        Ok(obs)
    }

    /// Steps every env with its row of `actions` (N × 2 float32: v̂, δ̂ in [−1, 1]).
    /// Returns (obs, rewards, terminated, truncated, final_obs, ended, episodes): where
    /// `ended[i]`, env i's episode ended this step, `final_obs[i]` is its terminal
    /// observation and `obs[i]` already the next episode's first; `episodes` lists the
    /// ended episodes' (env, instance, return, steps, collisions, goal, crashed,
    /// truncated).
    #[allow(clippy::type_complexity)]
    fn step(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f32>,
    ) -> PyResult<(
        Py<PyArray2<f32>>,
        Py<PyArray1<f32>>,
        Py<PyArray1<bool>>,
        Py<PyArray1<bool>>,
        Py<PyArray2<f32>>,
        Py<PyArray1<bool>>,
        Vec<Ended>,
    )> {
        let n = self.venv.len();
        let shape = actions.shape();
        if shape != [n, 2] {
            return Err(value_error(format!(
                "actions: shape {shape:?}, expected [{n}, 2] (one (v̂, δ̂) row per environment)"
            )));
        }
        match actions.as_slice() {
            Ok(a) => self.actions.copy_from_slice(a),
            // A strided view: read it element by element.
            Err(_) => {
                for (k, a) in actions.as_array().iter().enumerate() {
                    self.actions[k] = *a;
                }
            }
        }
        let set = &self.sets[self.turn];
        let (obs, rewards) = (set.obs.bind(py), set.rewards.bind(py));
        let (terminated, truncated) = (set.terminated.bind(py), set.truncated.bind(py));
        let (final_obs, ended) = (self.final_obs.bind(py), self.ended.bind(py));
        let finished: Vec<Ended> = {
            let mut o = obs.try_readwrite().map_err(|_| borrowed("observation"))?;
            let mut r = rewards.try_readwrite().map_err(|_| borrowed("reward"))?;
            let mut te = terminated
                .try_readwrite()
                .map_err(|_| borrowed("terminated"))?;
            let mut tr = truncated
                .try_readwrite()
                .map_err(|_| borrowed("truncated"))?;
            let mut f = final_obs
                .try_readwrite()
                .map_err(|_| borrowed("final_obs"))?;
            let mut e = ended.try_readwrite().map_err(|_| borrowed("ended"))?;
            let contiguous = |x| PyRuntimeError::new_err(format!("{x}"));
            let buffers = StepBuffers {
                obs: o.as_slice_mut().map_err(contiguous)?,
                rewards: r.as_slice_mut().map_err(contiguous)?,
                terminated: te.as_slice_mut().map_err(contiguous)?,
                truncated: tr.as_slice_mut().map_err(contiguous)?,
                final_obs: f.as_slice_mut().map_err(contiguous)?,
                ended: e.as_slice_mut().map_err(contiguous)?,
            };
            let (venv, actions) = (&mut self.venv, &self.actions);
            py.detach(|| {
                venv.step_into(actions, buffers)
                    .iter()
                    .map(|s| {
                        (
                            s.env,
                            s.task,
                            s.episode_return,
                            s.steps,
                            s.collisions,
                            s.reached_goal,
                            s.crashed,
                            s.truncated,
                        )
                    })
                    .collect()
            })
        };
        let out = (
            obs.clone().unbind(),
            rewards.clone().unbind(),
            terminated.clone().unbind(),
            truncated.clone().unbind(),
            final_obs.clone().unbind(),
            ended.clone().unbind(),
        );
        self.turn ^= 1;
        if self.paths.is_some() {
            let ended_envs: Vec<usize> = finished.iter().map(|e| e.0).collect();
            self.record_paths(&ended_envs);
        }
        Ok((out.0, out.1, out.2, out.3, out.4, out.5, finished))
    }

    /// Abandons env `env`'s episode and starts its next one (a Gymnasium `reset()`
    /// without a seed); returns that episode's first observation.
    fn next_episode<'py>(
        &mut self,
        py: Python<'py>,
        env: usize,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.check_env(env)?;
        let first = self.venv.next_episode(env);
        self.restart_paths(Some(env));
        Ok(PyArray1::from_slice(py, &first[..self.width]))
    }

    /// The number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.venv.len()
    }
    /// Numbers in one observation (the layout's inputs).
    #[getter]
    fn obs_dim(&self) -> usize {
        self.width
    }
    /// The observation layout's name, as checkpoints record it (`paper-45`, …).
    #[getter]
    fn layout(&self) -> &'static str {
        self.layout
    }
    /// The observation variant's name (`paper`, `clearance-commands`, …).
    #[getter]
    fn observation(&self) -> &str {
        &self.observation
    }
    /// How many instances the envs cycle through.
    #[getter]
    fn num_instances(&self) -> usize {
        self.scenarios.len()
    }
    /// The simulator settings in force, as JSON (the keys `config=` takes).
    fn config_json(&self) -> PyResult<String> {
        let cfg = self.venv.envs()[0].config();
        serde_json::to_string(cfg).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
    /// Index of the instance env `env` is playing.
    fn instance_index(&self, env: usize) -> PyResult<usize> {
        self.check_env(env)?;
        Ok(self.venv.task_index(env))
    }
    /// Instance `index` as the scenario JSON `deadend-world generate` writes.
    fn instance_json(&self, index: usize) -> PyResult<String> {
        let s = self.scenarios.get(index).ok_or_else(|| {
            PyIndexError::new_err(format!(
                "instance {index}: there are {}",
                self.scenarios.len()
            ))
        })?;
        serde_json::to_string(s.as_ref()).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
    /// Env `env`'s true pose (x, y, θ): what the robot cannot see.
    fn pose(&self, env: usize) -> PyResult<(f64, f64, f64)> {
        self.check_env(env)?;
        let p = self.venv.envs()[env].pose();
        Ok((p.x, p.y, p.theta))
    }
    /// Env `env`'s pose as its odometry measures it.
    fn odometry(&self, env: usize) -> PyResult<(f64, f64, f64)> {
        self.check_env(env)?;
        let p = self.venv.envs()[env].odometry();
        Ok((p.x, p.y, p.theta))
    }
    /// Env `env`'s last LiDAR scan, the simulator's beams (m; +inf no return, NaN
    /// dropped): what a robot's LaserScan would carry.
    fn ranges<'py>(&self, py: Python<'py>, env: usize) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.check_env(env)?;
        Ok(PyArray1::from_slice(py, self.venv.envs()[env].ranges()))
    }
    /// Env `env`'s motion over the last period as odometry measures it (v, ω; zero after
    /// a blocked step).
    fn measured_twist(&self, env: usize) -> PyResult<(f64, f64)> {
        self.check_env(env)?;
        let t = self.venv.envs()[env].measured_twist();
        Ok((t.v, t.omega))
    }
    /// Env `env`'s blocked steps in this episode so far.
    fn blocked_steps(&self, env: usize) -> PyResult<u32> {
        self.check_env(env)?;
        Ok(self.venv.envs()[env].blocked_steps())
    }
    /// Env `env`'s goal (x, y), in the frame of its poses.
    fn goal(&self, env: usize) -> PyResult<(f64, f64)> {
        self.check_env(env)?;
        let g = self.venv.envs()[env].task().goal;
        Ok((g.x, g.y))
    }

    /// Env `env`'s instance with this episode's path and footprints drawn over it, as
    /// an H × W × 3 uint8 array (`scale` × the drawing's 400 px on its longer side).
    /// Needs `track_paths=True`.
    #[pyo3(signature = (env=0, scale=1.0))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        env: usize,
        scale: f32,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        self.check_env(env)?;
        let Some(paths) = &self.paths else {
            return Err(PyRuntimeError::new_err(
                "render: construct with track_paths=True (render_mode=\"rgb_array\")",
            ));
        };
        let (poses, reverse) = &paths[env];
        let scenario = &self.scenarios[self.venv.task_index(env)];
        let mut drawn = Episode {
            poses: poses.clone(),
            reverse: reverse.clone(),
            collided: vec![false; reverse.len()],
        };
        if drawn.poses.is_empty() {
            drawn.poses.push(self.venv.envs()[env].pose());
        }
        let svg = episode::svg(scenario, &drawn, &scenario.id);
        let (w, h, rgb) = py
            .detach(|| episode::rgb(&svg, scale))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        PyArray1::from_vec(py, rgb).reshape([h as usize, w as usize, 3])
    }
}

impl VecSimulator {
    fn check_env(&self, env: usize) -> PyResult<()> {
        if env < self.venv.len() {
            Ok(())
        } else {
            Err(PyIndexError::new_err(format!(
                "env {env}: there are {}",
                self.venv.len()
            )))
        }
    }

    /// Starts the recorded path of `env` (or of every env) at its current pose.
    fn restart_paths(&mut self, env: Option<usize>) {
        let Some(paths) = &mut self.paths else { return };
        for (i, (poses, reverse)) in paths.iter_mut().enumerate() {
            if env.is_none_or(|e| e == i) {
                poses.clear();
                reverse.clear();
                poses.push(self.venv.envs()[i].pose());
            }
        }
    }

    /// Appends each env's pose after a step; an env whose episode ended starts over.
    fn record_paths(&mut self, ended: &[usize]) {
        let Some(paths) = &mut self.paths else { return };
        for (i, (poses, reverse)) in paths.iter_mut().enumerate() {
            let pose = self.venv.envs()[i].pose();
            if ended.contains(&i) {
                poses.clear();
                reverse.clear();
            } else {
                reverse.push(self.actions[2 * i] < 0.0);
            }
            poses.push(pose);
        }
    }
}
