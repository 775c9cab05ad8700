//! The SAC learner: the algorithm ([`sac`]), its optimizer ([`adam`]), the Pendulum
//! proof run ([`pendulum_run`]) and the libtorch runtime probe that setup and CI use to
//! prove libtorch is installed and loadable.

pub mod adam;
mod batch;
pub mod checkpoint;
pub mod dead_end_run;
pub mod fused;
pub mod malloc_tuning;
pub mod pendulum_run;
pub mod precision;
pub mod sac;
pub mod service;
pub mod thread_tuning;
pub mod twin_critic;

use tch::{Device, Kind, Tensor};

/// What the linked libtorch reports about this machine.
#[derive(Debug, Clone, PartialEq)]
pub struct TorchRuntime {
    /// CUDA devices libtorch can use (0 on CPU-only machines).
    pub cuda_devices: i64,
    /// Intra-op threads libtorch will use.
    pub threads: i32,
    /// The device training would run on: CUDA 0 when available, else CPU.
    pub device: Device,
}

/// Loads libtorch, sets its intra-op thread count and runs one small matrix product on
/// the chosen device, returning what it found. Fails if the result is wrong.
pub fn probe_runtime(threads: i32) -> Result<TorchRuntime, ProbeError> {
    tch::set_num_threads(threads);
    let device = Device::cuda_if_available();
    let a = Tensor::from_slice(&[1.0f32, 2.0, 3.0, 4.0])
        .reshape([2, 2])
        .to_device(device);
    let product = a.matmul(&a).to_kind(Kind::Float).to_device(Device::Cpu);
    let got: Vec<f32> = Vec::<f32>::try_from(product.flatten(0, -1))
        .map_err(|e| ProbeError::Torch(e.to_string()))?;
    // [[1,2],[3,4]]² = [[7,10],[15,22]]
    if got != [7.0, 10.0, 15.0, 22.0] {
        return Err(ProbeError::WrongResult(got));
    }
    Ok(TorchRuntime {
        cuda_devices: tch::Cuda::device_count(),
        threads: tch::get_num_threads(),
        device,
    })
}

/// Why the libtorch probe failed.
#[derive(Debug, thiserror::Error)]
pub enum ProbeError {
    #[error("libtorch error: {0}")]
    Torch(String),
    #[error("libtorch computed a wrong 2x2 matrix product: {0:?}")]
    WrongResult(Vec<f32>),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn libtorch_loads_and_computes() {
        let rt = probe_runtime(1).expect("libtorch probe");
        assert_eq!(rt.threads, 1);
    }
}
