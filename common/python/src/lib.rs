//! `deadend._native`: the Rust simulator for Python. The `deadend` package (python/)
//! wraps it as a Gymnasium environment, a Gymnasium vector environment and a
//! Stable-Baselines3 `VecEnv`; this layer holds only what must be fast or exact:
//! [`settings`] turns what a caller names into the simulator's settings and instances,
//! [`simulator`] steps N environments per call into NumPy arrays it owns, [`policy`]
//! runs a trained checkpoint and exports it as ONNX.

use pyo3::prelude::*;

mod benchmark;
mod onboard;
mod policy;
mod settings;
mod simulator;

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<simulator::VecSimulator>()?;
    m.add_class::<policy::Policy>()?;
    m.add_class::<onboard::ObservationBuilder>()?;
    m.add_function(wrap_pyfunction!(policy::onnx_card, m)?)?;
    m.add_function(wrap_pyfunction!(policy::check_onnx, m)?)?;
    m.add_function(wrap_pyfunction!(benchmark::benchmark, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("OBS_DIM", deadend_common::sim::observation::OBS_DIM)?;
    m.add(
        "BENCHMARK_SEED",
        deadend_common::world::seeds::BENCHMARK_SEED,
    )?;
    m.add_function(wrap_pyfunction!(settings::observation_layouts, m)?)?;
    m.add_function(wrap_pyfunction!(settings::condition_profile, m)?)?;
    Ok(())
}
