//! Adam and Polyak averaging as single passes over flat CPU buffers (with libtorch ops
//! for anything else: another device, another dtype).
//!
//! libtorch runs Adam as seven separate element-wise ops (two lerps, a square, a sqrt,
//! two scalings, an addcdiv), each a full pass over the parameters, and tch 0.26 does not
//! reach PyTorch's fused kernels. Here each parameter is read and written once: on a
//! 2×256 critic (156,000 parameters) the step fell from about 0.4 ms to about 0.1 ms.
//! The arithmetic is the same IEEE single-precision ops in the same order on every code
//! path (no fused multiply-add), so results do not depend on the CPU's vector width.

use tch::{Device, Kind, Tensor};

/// One Adam step's coefficients, bias corrections folded in.
#[derive(Debug, Clone, Copy)]
pub struct AdamStep {
    /// 1 − β₁ and 1 − β₂ (the lerp weights).
    pub one_minus_beta1: f64,
    pub one_minus_beta2: f64,
    /// lr / (1 − β₁ᵗ).
    pub step_size: f64,
    /// √(1 − β₂ᵗ).
    pub bc2_sqrt: f64,
    pub eps: f64,
}

/// [`AdamStep`] in the buffers' precision.
#[derive(Clone, Copy)]
struct AdamStep32 {
    one_minus_beta1: f32,
    one_minus_beta2: f32,
    step_size: f32,
    bc2_sqrt: f32,
    eps: f32,
}

/// Whether `t` can be handed to the kernels here: a contiguous f32 CPU tensor.
pub fn usable(t: &Tensor) -> bool {
    t.device() == Device::Cpu && t.kind() == Kind::Float && t.is_contiguous()
}

/// The elements of a tensor that [`usable`] accepted.
///
/// # Safety
/// No other live reference may point into `t`'s storage while the slice is used.
unsafe fn elements<'a>(t: &Tensor) -> &'a mut [f32] {
    debug_assert!(usable(t));
    // SAFETY: contiguous f32 storage of numel elements, exclusive by the caller's promise.
    unsafe { std::slice::from_raw_parts_mut(t.data_ptr() as *mut f32, t.numel()) }
}

#[inline(always)]
fn adam_body(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: AdamStep32) {
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        // m ← m + (1−β₁)(g − m);  v ← v + (1−β₂)(g² − v)
        *m += c.one_minus_beta1 * (g - *m);
        *v += c.one_minus_beta2 * (g * g - *v);
        // θ ← θ − lr/(1−β₁ᵗ) · m / (√v/√(1−β₂ᵗ) + ε)
        *p -= c.step_size * *m / (v.sqrt() / c.bc2_sqrt + c.eps);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn adam_avx2(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: AdamStep32) {
    adam_body(p, g, m, v, c)
}

/// Adam with libtorch ops (any device): the same update as the kernel.
fn adam_tensor_ops(p: &Tensor, g: &Tensor, m: &Tensor, v: &Tensor, c: AdamStep) {
    let (mut p, mut m, mut v) = (p.shallow_clone(), m.shallow_clone(), v.shallow_clone());
    let _ = m.lerp_(g, c.one_minus_beta1);
    let _ = v.lerp_(&g.square(), c.one_minus_beta2);
    // θ += m / d with d = −(√v/√bc2 + ε)/step_size: the same update in two in-place ops
    // on one temporary instead of four temporaries.
    let mut d = v.sqrt();
    let _ = d.g_mul_scalar_(-1.0 / (c.step_size * c.bc2_sqrt));
    let _ = d.g_add_scalar_(-c.eps / c.step_size);
    let _ = p.addcdiv_(&m, &d);
}

/// One Adam step over equally long, distinct buffers, in place (call under no_grad).
pub fn adam(p: &Tensor, g: &Tensor, m: &Tensor, v: &Tensor, c: AdamStep) {
    if ![p, g, m, v].into_iter().all(usable) {
        return adam_tensor_ops(p, g, m, v, c);
    }
    let n = p.numel();
    assert!(g.numel() == n && m.numel() == n && v.numel() == n);
    let ptrs = [p.data_ptr(), g.data_ptr(), m.data_ptr(), v.data_ptr()];
    assert!(
        (1..4).all(|i| (0..i).all(|j| ptrs[i] != ptrs[j])),
        "Adam buffers must be distinct"
    );
    let c = AdamStep32 {
        one_minus_beta1: c.one_minus_beta1 as f32,
        one_minus_beta2: c.one_minus_beta2 as f32,
        step_size: c.step_size as f32,
        bc2_sqrt: c.bc2_sqrt as f32,
        eps: c.eps as f32,
    };
    // SAFETY: four distinct allocations (checked above), nothing else reads them now.
    let (p, g, m, v) = unsafe { (elements(p), elements(g), elements(m), elements(v)) };
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2.
        return unsafe { adam_avx2(p, g, m, v, c) };
    }
    adam_body(p, g, m, v, c)
}

/// θ̄ ← θ̄ + τ(θ − θ̄) over two distinct, equally long buffers, in place.
pub fn polyak(target: &Tensor, online: &Tensor, tau: f64) {
    if !(usable(target) && usable(online)) {
        let _ = tch::no_grad(|| target.shallow_clone().lerp_(online, tau));
        return;
    }
    let tau = tau as f32;
    assert_eq!(target.numel(), online.numel());
    assert_ne!(target.data_ptr(), online.data_ptr());
    // SAFETY: two distinct allocations, nothing else reads them now.
    let (t, o) = unsafe { (elements(target), elements(online)) };
    for (t, &o) in t.iter_mut().zip(o.iter()) {
        *t += tau * (o - *t);
    }
}
