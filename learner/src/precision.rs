//! Matrix products in bfloat16 with f32 everything else (mixed precision, as autocast
//! does on the GPU).
//!
//! On CPUs with AMX, oneDNN multiplies bf16 operands with f32 accumulation: a
//! 256×256×256 product took 49 µs against 220 µs in f32 (one core, measured here). Only
//! products whose three sizes are all at least [`MIN_SIZE`] are converted: the thin
//! ones (the 47-wide input layer, the 1- and 2-wide heads) run no faster in bf16 and
//! would pay for the conversions. Weights, biases, gradients buffers, Adam and the
//! losses stay f32, so the update is the f32 one with its products rounded to bf16's
//! 8 significant bits.

use deadend_common::config::learner::MatmulPrecision;
use tch::{Kind, Tensor};

/// The precision to use on `device`: bf16 on a CPU only where it has bf16 units (AMX or
/// AVX-512 BF16, from /proc/cpuinfo); elsewhere libtorch would emulate it, slower than
/// f32, so the learner multiplies in f32 (and says so when bf16 was asked by name).
/// `auto` is bf16 on CUDA and on such CPUs, f32 elsewhere.
pub fn effective(asked: MatmulPrecision, device: tch::Device) -> MatmulPrecision {
    let native = device != tch::Device::Cpu || cpu_has_bf16();
    if asked == MatmulPrecision::Auto {
        let chosen = if native {
            MatmulPrecision::Bf16
        } else {
            MatmulPrecision::F32
        };
        tracing::info!(?chosen, ?device, "matmul = auto");
        return chosen;
    }
    if asked == MatmulPrecision::Bf16 && !native {
        tracing::warn!(
            "matmul = bf16 asked, but this CPU has no bf16 units (AMX, AVX-512 BF16): using f32"
        );
        return MatmulPrecision::F32;
    }
    asked
}

fn cpu_has_bf16() -> bool {
    std::fs::read_to_string("/proc/cpuinfo").is_ok_and(|t| {
        t.lines().filter(|l| l.starts_with("flags")).any(|l| {
            l.split_whitespace()
                .any(|f| f == "amx_bf16" || f == "avx512_bf16")
        })
    })
}

/// Products with a smaller size than this stay in f32.
pub const MIN_SIZE: i64 = 64;

/// How the networks multiply matrices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Matmul {
    bf16: bool,
}

impl Matmul {
    pub fn new(precision: MatmulPrecision) -> Self {
        Self {
            bf16: precision == MatmulPrecision::Bf16,
        }
    }

    /// Whether `a · b` runs in bf16.
    fn converts(&self, a: &Tensor, b: &Tensor) -> bool {
        let (sa, sb) = (a.size(), b.size());
        self.bf16 && sa[0] >= MIN_SIZE && sa[1] >= MIN_SIZE && sb[1] >= MIN_SIZE
    }

    /// `a · b` as an f32 tensor (differentiable: the conversions are autograd ops).
    pub fn mm(&self, a: &Tensor, b: &Tensor) -> Tensor {
        if self.converts(a, b) {
            a.to_kind(Kind::BFloat16)
                .mm(&b.to_kind(Kind::BFloat16))
                .to_kind(Kind::Float)
        } else {
            a.mm(b)
        }
    }

    /// Writes `a · b` into the f32 tensor `out` (under no_grad).
    pub fn mm_into(&self, out: &Tensor, a: &Tensor, b: &Tensor) {
        if self.converts(a, b) {
            let product = a.to_kind(Kind::BFloat16).mm(&b.to_kind(Kind::BFloat16));
            out.shallow_clone().copy_(&product);
        } else {
            let _ = a.mm_out(out, b);
        }
    }

    /// x Wᵀ + b for a linear layer.
    pub fn linear(&self, x: &Tensor, l: &tch::nn::Linear) -> Tensor {
        let z = self.mm(x, &l.ws.tr());
        match &l.bs {
            Some(b) => z + b,
            None => z,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn bf16_products_are_close_to_f32_and_thin_ones_exact() {
        tch::manual_seed(3);
        let f = (Kind::Float, Device::Cpu);
        let (a, b) = (Tensor::randn([128, 256], f), Tensor::randn([256, 96], f));
        let exact = a.mm(&b);
        let mixed = Matmul::new(MatmulPrecision::Bf16).mm(&a, &b);
        assert_eq!(mixed.kind(), Kind::Float);
        let rel = ((&mixed - &exact).abs().max() / exact.abs().max()).double_value(&[]);
        // bf16 keeps 8 significant bits: each operand is off by at most 2⁻⁹ relatively.
        assert!(rel > 0.0 && rel < 2e-2, "relative error {rel}");
        // A thin product (one side under MIN_SIZE) is the f32 one, bit for bit.
        let thin = Tensor::randn([256, 2], f);
        assert!(
            Matmul::new(MatmulPrecision::Bf16)
                .mm(&a, &thin)
                .equal(&a.mm(&thin))
        );
        assert!(Matmul::default().mm(&a, &b).equal(&exact));
        let out = Tensor::zeros([128, 96], f);
        Matmul::new(MatmulPrecision::Bf16).mm_into(&out, &a, &b);
        assert!(out.equal(&mixed));
    }
}
