//! The pure-Rust policy in `common` computes what the learner's tch actor computes:
//! mean action, log σ and sampled action (for the same noise) agree to 1e-5 on random
//! inputs, for both presets' widths, at initial weights and after training steps.

use deadend_common::config::learner::MatmulPrecision;
use deadend_common::policy::{Policy, PolicyScratch, PolicyWeights};
use deadend_learner::sac::{Sac, SacBatch, SacConfig};
use tch::{Device, Kind, Tensor};

fn to_vec(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.to_device(Device::Cpu).flatten(0, -1)).unwrap()
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

/// Largest difference relative to the value's size (at least 1): f32 sums of 1,024
/// products in another order differ by a few ulps of their magnitude.
fn max_rel_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / y.abs().max(1.0))
        .fold(0.0, f32::max)
}

/// The pure-Rust policy built from `sac`'s broadcast weights against the tch actor on
/// random observations: μ, log σ, the mean action, and the learner's own sampled
/// action `Actor::sample` for the noise it draws. Returns μ of the tch actor.
fn compare(sac: &Sac, version: u64) -> Vec<f32> {
    let n = 64;
    tch::manual_seed(5);
    // Observations on the scale of the real ones (ranges up to 4 m, goal distance).
    let obs = Tensor::randn([n, 45], (Kind::Float, Device::Cpu)) * 2.0;
    let (mean, log_std) = tch::no_grad(|| sac.actor.heads(&obs));
    // `sample` draws its ε with randn_like after `heads`, which draws nothing: the same
    // generator state gives the same ε here.
    tch::manual_seed(9);
    let eps = Tensor::randn([n, 2], (Kind::Float, Device::Cpu));
    tch::manual_seed(9);
    let (sampled, _) = tch::no_grad(|| sac.actor.sample(&obs));
    let weights: PolicyWeights = sac.policy_weights(version);
    // Through the broadcast encoding, as an actor receives them.
    let policy = Policy::new(PolicyWeights::from_bytes(&weights.to_bytes()).unwrap()).unwrap();
    assert_eq!(policy.version(), version);
    let obs_v = to_vec(&obs);
    let mut scratch = PolicyScratch::default();
    let mut mean_a = vec![0.0; (n * 2) as usize];
    policy.mean_actions(&obs_v, n as usize, &mut scratch, &mut mean_a);
    let d_mean = max_diff(&mean_a, &to_vec(&mean.tanh()));
    let mut samp_a = vec![0.0; (n * 2) as usize];
    policy.actions_with_noise(&obs_v, n as usize, &to_vec(&eps), &mut scratch, &mut samp_a);
    let d_samp = max_diff(&samp_a, &to_vec(&sampled));
    policy.heads(&obs_v, n as usize, &mut scratch);
    let d_ls = max_rel_diff(scratch.log_std(), &to_vec(&log_std));
    let d_mu = max_rel_diff(scratch.mean(), &to_vec(&mean));
    assert!(d_mu <= 1e-5, "μ differs by {d_mu} (version {version})");
    assert!(
        d_mean <= 1e-5,
        "mean action differs by {d_mean} (version {version})"
    );
    assert!(
        d_samp <= 1e-5,
        "sampled action differs by {d_samp} (version {version})"
    );
    assert!(d_ls <= 1e-5, "log σ differs by {d_ls} (version {version})");
    to_vec(&mean)
}

/// At the initial weights and again after updates on random transitions, so that a
/// weight the learner trains but does not broadcast (or broadcasts transposed) shows.
fn check(hidden: Vec<i64>) {
    // libtorch's generator is one per process and the tests run on threads: each check
    // holds it, since `compare` draws ε twice from the same seed.
    static TORCH_RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _rng = TORCH_RNG.lock().unwrap_or_else(|e| e.into_inner());
    let mut sac = Sac::new(
        SacConfig {
            hidden,
            device: deadend_learner::sac::DeviceChoice::Cpu,
            seed: 11,
            lr: 3e-3,
            // The actors' policy multiplies in f32; `auto` picks bf16 on CPUs with bf16
            // units, whose 8-bit products differ by about 2 %, not by a layout error.
            matmul: MatmulPrecision::F32,
            ..Default::default()
        },
        45,
        2,
    );
    let before = compare(&sac, 3);
    tch::manual_seed(21);
    let b = 32;
    let rand = |cols: i64| to_vec(&Tensor::randn([b, cols], (Kind::Float, Device::Cpu)));
    let terminated = vec![0.0f32; b as usize];
    for _ in 0..10 {
        let batch = SacBatch::from_slices(
            b as usize,
            &rand(45),
            &to_vec(&Tensor::rand([b, 2], (Kind::Float, Device::Cpu))),
            &rand(1),
            &rand(45),
            &terminated,
            None,
            Device::Cpu,
        );
        sac.update(&batch);
    }
    let after = compare(&sac, 13);
    let moved = max_diff(&before, &after);
    assert!(moved > 1e-3, "10 updates moved μ by only {moved}");
}

#[test]
fn pure_rust_policy_matches_tch_default_preset() {
    check(vec![256, 256]);
}

#[test]
fn pure_rust_policy_matches_tch_paper_preset() {
    check(vec![1024, 1024]);
}
