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

/// The elements of a tensor that [`usable`] accepted, borrowed for as long as `t` is.
///
/// # Safety
/// No other live reference may point into `t`'s storage while the slice is used
/// (the callers check that the buffers they borrow together do not overlap).
#[allow(clippy::mut_from_ref)] // the &mut comes from libtorch storage, not from the &Tensor
unsafe fn elements(t: &Tensor) -> &mut [f32] {
    // The callers dispatch on `usable` first; checked again in debug builds.
    debug_assert!(usable(t), "fused kernels take contiguous f32 CPU tensors");
    // SAFETY: contiguous f32 storage of numel elements, exclusive by the caller's promise.
    unsafe { std::slice::from_raw_parts_mut(t.data_ptr() as *mut f32, t.numel()) }
}

/// The byte range of a usable tensor's elements.
fn byte_range(t: &Tensor) -> std::ops::Range<usize> {
    let start = t.data_ptr() as usize;
    start..start + t.numel() * std::mem::size_of::<f32>()
}

/// Whether no two of the tensors' element ranges overlap.
fn disjoint(ts: &[&Tensor]) -> bool {
    let r: Vec<_> = ts.iter().map(|t| byte_range(t)).collect();
    (1..r.len()).all(|i| (0..i).all(|j| r[i].end <= r[j].start || r[j].end <= r[i].start))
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
    assert!(disjoint(&[p, g, m, v]), "Adam buffers must not overlap");
    let c = AdamStep32 {
        one_minus_beta1: c.one_minus_beta1 as f32,
        one_minus_beta2: c.one_minus_beta2 as f32,
        step_size: c.step_size as f32,
        bc2_sqrt: c.bc2_sqrt as f32,
        eps: c.eps as f32,
    };
    // SAFETY: four non-overlapping ranges (checked above), nothing else reads them now.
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
    assert!(
        disjoint(&[target, online]),
        "Polyak buffers must not overlap"
    );
    // SAFETY: two non-overlapping ranges (checked above), nothing else reads them now.
    let (t, o) = unsafe { (elements(target), elements(online)) };
    for (t, &o) in t.iter_mut().zip(o.iter()) {
        *t += tau * (o - *t);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step() -> AdamStep {
        AdamStep {
            one_minus_beta1: 0.1,
            one_minus_beta2: 0.001,
            step_size: 1e-3,
            bc2_sqrt: 1.0,
            eps: 1e-8,
        }
    }

    #[test]
    fn kernels_match_tensor_ops() {
        tch::manual_seed(3);
        let make = || Tensor::randn([1000], (Kind::Float, Device::Cpu));
        let (p, g, m) = (make(), make(), make());
        let v = make().abs();
        let (p2, m2, v2) = (p.copy(), m.copy(), v.copy());
        tch::no_grad(|| {
            adam(&p, &g, &m, &v, step());
            adam_tensor_ops(&p2, &g, &m2, &v2, step());
        });
        for (a, b) in [(&p, &p2), (&m, &m2), (&v, &v2)] {
            let d = f64::try_from((a - b).abs().max()).unwrap();
            assert!(d < 1e-6, "kernel and tensor ops differ by {d}");
        }
        let (t, o) = (make(), make());
        let t2 = t.copy();
        polyak(&t, &o, 0.005);
        let expect = &t2 + (&o - &t2) * 0.005;
        assert!(f64::try_from((&t - expect).abs().max()).unwrap() < 1e-6);
    }

    #[test]
    fn overlapping_views_are_refused() {
        let base = Tensor::zeros([10], (Kind::Float, Device::Cpu));
        let (a, b) = (base.narrow(0, 0, 6), base.narrow(0, 4, 6));
        assert!(usable(&a) && usable(&b));
        assert!(!disjoint(&[&a, &b]));
        assert!(disjoint(&[&base.narrow(0, 0, 5), &base.narrow(0, 5, 5)]));
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| polyak(&a, &b, 0.5)));
        assert!(r.is_err(), "polyak accepted overlapping buffers");
    }
}
