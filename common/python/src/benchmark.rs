//! The held-out benchmark for any policy: a [`Policy`] (run in Rust, in parallel, the
//! evaluator's own method) or any Python callable `obs → action`, played on the
//! instances `deadend-eval` plays, by its trial loop, under its simulator settings, and
//! written as its trials, report and tables.

use crate::policy::Policy;
use crate::settings::{self, Conditions};
use deadend_common::sim::conditions::RobotConditions;
use deadend_common::sim::observation::Variant;
use deadend_common::world::generator::BENCHMARK_PER_CELL;
use deadend_common::world::scenario::Scenario;
use deadend_common::world::seeds::BENCHMARK_SEED;
use deadend_eval::methods::learned::LearnedPolicy;
use deadend_eval::methods::{Method, Sensing};
use deadend_eval::sweep::Condition;
use deadend_eval::{Trial, report};
use numpy::PyArray1;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A Python callable as a method: called with the observation (float32, the layout's
/// width), it returns (v̂, δ̂). The first exception it raises is kept and reraised once
/// the trials end; every later step of the run acts (0, 0) without calling it.
struct PyCallable {
    f: Arc<Py<PyAny>>,
    dim: usize,
    error: Arc<Mutex<Option<PyErr>>>,
}

impl PyCallable {
    fn call(&self, py: Python<'_>, obs: &[f32]) -> PyResult<[f32; 2]> {
        let a: Vec<f64> = self
            .f
            .call1(py, (PyArray1::from_slice(py, obs),))?
            .extract(py)
            .map_err(|e| {
                value_error(format!(
                    "the policy must return two numbers (v_hat, steer_hat): {e}"
                ))
            })?;
        match a[..] {
            [v, steer] => Ok([v as f32, steer as f32]),
            _ => Err(value_error(format!(
                "the policy returned {} numbers; an action is two (v_hat, steer_hat)",
                a.len()
            ))),
        }
    }
}

impl Method for PyCallable {
    fn reset(&mut self, _scenario: &Scenario) {}

    fn act(&mut self, s: &Sensing) -> [f32; 2] {
        // The lock is held only to read or store the error, never across the call: a
        // callable that releases the GIL (torch does) runs beside the other workers'.
        let failed = || self.error.lock().unwrap_or_else(|p| p.into_inner());
        if failed().is_some() {
            return [0.0, 0.0];
        }
        Python::attach(|py| match self.call(py, &s.obs[..self.dim]) {
            Ok(a) => a,
            Err(e) => {
                failed().get_or_insert(e);
                [0.0, 0.0]
            }
        })
    }
}

/// What to run: the method's name and a factory of it per worker.
type Maker = Box<dyn Fn() -> Box<dyn Method> + Sync>;

/// Plays `policy` (a `deadend.Policy` or a callable) on the benchmark of master seed
/// `seed` (the first `per_cell` of each cell) under `conditions`, fed `observation` (a
/// `Policy`'s own; for a callable, the actors' default unless named). Without `sweep`,
/// writes trials.json, trials.csv and report.md into `out` when given; with `sweep`
/// (condition names as `deadend-eval sweep` takes them), sweeps them one at a time and
/// writes sweep.md, sweep.csv and the plots. Returns (the trials as JSON, the report).
#[pyfunction]
#[pyo3(signature = (policy, out=None, method=None, observation=None, conditions=None, conditions_keys=None, seed=None, per_cell=None, sweep=None))]
#[allow(clippy::too_many_arguments)]
pub fn benchmark(
    py: Python<'_>,
    policy: &Bound<'_, PyAny>,
    out: Option<PathBuf>,
    method: Option<&str>,
    observation: Option<&str>,
    conditions: Option<&str>,
    conditions_keys: Option<&str>,
    seed: Option<u64>,
    per_cell: Option<usize>,
    sweep: Option<Vec<String>>,
) -> PyResult<(String, String)> {
    let native = policy.cast::<Policy>().ok();
    let native = native.as_ref().map(|p| p.get());
    if native.is_none() && !policy.is_callable() {
        return Err(value_error(
            "policy: a deadend.Policy or a callable obs -> (v_hat, steer_hat)",
        ));
    }
    let variant = fed_observation(native, observation)?;
    let cfg = deadend_eval::evaluation_env(variant, fixed_conditions(conditions, conditions_keys)?);
    let per_cell = per_cell.unwrap_or(BENCHMARK_PER_CELL);
    if per_cell == 0 || per_cell > BENCHMARK_PER_CELL {
        return Err(value_error(format!(
            "per_cell {per_cell}: 1 to {BENCHMARK_PER_CELL}"
        )));
    }
    let sweep: Option<Vec<Condition>> = sweep
        .map(|names| names.iter().map(|n| sweep_condition(n)).collect())
        .transpose()?;
    let seed = seed.unwrap_or(BENCHMARK_SEED);
    let scenarios = py
        .detach(|| deadend_eval::benchmark_instances(seed, per_cell))
        .map_err(|e| value_error(format!("generating the benchmark: {e}")))?;
    let error = Arc::new(Mutex::new(None));
    let (name, make) = method_maker(native, policy, method, variant, &error);
    if let Some(dir) = &out {
        std::fs::create_dir_all(dir)
            .map_err(|e| PyOSError::new_err(format!("cannot create {}: {e}", dir.display())))?;
    }
    let t0 = Instant::now();
    match sweep {
        None => {
            let trials =
                py.detach(|| deadend_eval::run_all(&name, make.as_ref(), &scenarios, &cfg, &|| {}));
            raise_kept(&error)?;
            let secs = t0.elapsed().as_secs_f64();
            let mut md = report::markdown(&trials, false);
            md.push_str(&format!(
                "\nWall time per method: {name} {} trials in {secs:.1} s\n",
                trials.len()
            ));
            if let Some(dir) = &out {
                write_trials(dir, &trials, &md)?;
            }
            Ok((serde_json::to_string(&trials).map_err(value_error)?, md))
        }
        Some(conditions) => {
            let refs = [(name.as_str(), make.as_ref())];
            let run = py
                .detach(|| deadend_eval::sweep::run(&refs, &scenarios, &cfg, &conditions, &|| {}));
            raise_kept(&error)?;
            let md = match &out {
                Some(dir) => deadend_eval::sweep_report::write(&run.trials, dir)
                    .map_err(|e| PyOSError::new_err(format!("{e:#}")))?,
                None => deadend_eval::sweep::markdown(&deadend_eval::sweep::points(&run.trials)),
            };
            Ok((serde_json::to_string(&run.trials).map_err(value_error)?, md))
        }
    }
}

/// The observation the policy is fed: a Policy's own (naming another is an error), for
/// a callable the one named or the actors' default.
fn fed_observation(native: Option<&Policy>, observation: Option<&str>) -> PyResult<Variant> {
    match (native, observation) {
        (Some(p), Some(name)) if settings::variant(name).map_err(value_error)? != p.variant() => {
            Err(value_error(format!(
                "observation {name:?}: the policy was trained on {}",
                p.variant().layout()
            )))
        }
        (Some(p), _) => Ok(p.variant()),
        (None, Some(name)) => settings::variant(name).map_err(value_error),
        (None, None) => Ok(deadend_common::config::actor::training_env().observation),
    }
}

/// The conditions named by profile or file, or by keys (JSON); fixed ones only.
fn fixed_conditions(named: Option<&str>, keys: Option<&str>) -> PyResult<RobotConditions> {
    let which = match (named, keys) {
        (Some(name), _) => Conditions::Named(name),
        (None, Some(keys)) => Conditions::Keys(keys),
        (None, None) => return Ok(RobotConditions::default()),
    };
    let c = settings::env_config(None, Some(which), None)
        .map_err(value_error)?
        .conditions;
    if c.randomise {
        return Err(value_error(
            "conditions: randomise is for training; a benchmark runs fixed conditions",
        ));
    }
    Ok(c)
}

/// The method's name and its factory: the Policy's network in Rust, or the callable.
fn method_maker(
    native: Option<&Policy>,
    policy: &Bound<'_, PyAny>,
    method: Option<&str>,
    variant: Variant,
    error: &Arc<Mutex<Option<PyErr>>>,
) -> (String, Maker) {
    match native {
        Some(p) => {
            let w = p.weights().clone();
            (
                method.unwrap_or("sac").to_owned(),
                Box::new(move || {
                    Box::new(LearnedPolicy::new(w.clone()).expect("validated weights"))
                        as Box<dyn Method>
                }),
            )
        }
        None => {
            let (f, error) = (Arc::new(policy.clone().unbind()), error.clone());
            let dim = variant.dim();
            (
                method.unwrap_or("python").to_owned(),
                Box::new(move || {
                    Box::new(PyCallable {
                        f: f.clone(),
                        dim,
                        error: error.clone(),
                    }) as Box<dyn Method>
                }),
            )
        }
    }
}

/// Reraises the first exception the callable raised, if it did.
fn raise_kept(error: &Mutex<Option<PyErr>>) -> PyResult<()> {
    match error.lock().unwrap_or_else(|p| p.into_inner()).take() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

fn sweep_condition(name: &str) -> PyResult<Condition> {
    let c = Condition::ALL
        .into_iter()
        .find(|c| c.name() == name)
        .ok_or_else(|| {
            let names: Vec<&str> = Condition::ROBOT.iter().map(|c| c.name()).collect();
            value_error(format!("sweep {name:?}: use one of {}", names.join(", ")))
        })?;
    if c == Condition::Clearance {
        return Err(value_error(
            "sweep \"clearance\" plays the sweep benchmark's tight tiers, not this one: use `deadend-eval sweep clearance`",
        ));
    }
    Ok(c)
}

/// trials.json, trials.csv and report.md, as `deadend-eval run` writes them.
fn write_trials(dir: &Path, trials: &[Trial], md: &str) -> PyResult<()> {
    let io =
        |e: std::io::Error| PyOSError::new_err(format!("cannot write into {}: {e}", dir.display()));
    let json = serde_json::to_vec_pretty(trials).map_err(value_error)?;
    std::fs::write(dir.join("trials.json"), json).map_err(io)?;
    std::fs::write(dir.join("trials.csv"), report::csv(trials)).map_err(io)?;
    std::fs::write(dir.join("report.md"), md).map_err(io)?;
    Ok(())
}
