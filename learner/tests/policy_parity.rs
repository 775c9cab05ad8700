//! The pure-Rust policy in `common` computes what the learner's tch actor computes:
//! mean action, log σ and sampled action (for the same noise) agree to 1e-5 on random
//! inputs, for both presets' widths.

use deadend_common::policy::{Policy, PolicyScratch, PolicyWeights};
use deadend_learner::sac::{Sac, SacConfig};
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

fn check(hidden: Vec<i64>) {
    let sac = Sac::new(
        SacConfig {
            hidden,
            device: deadend_learner::sac::DeviceChoice::Cpu,
            seed: 11,
            ..Default::default()
        },
        45,
        2,
    );
    let n = 64;
    tch::manual_seed(5);
    // Observations on the scale of the real ones (ranges up to 4 m, goal distance).
    let obs = Tensor::randn([n, 45], (Kind::Float, Device::Cpu)) * 2.0;
    let eps = Tensor::randn([n, 2], (Kind::Float, Device::Cpu));
    let (mean, log_std) = tch::no_grad(|| sac.actor.heads(&obs));
    let sampled = tch::no_grad(|| (&mean + log_std.exp() * &eps).tanh());
    let weights: PolicyWeights = sac.policy_weights(3);
    // Through the broadcast encoding, as an actor receives them.
    let policy = Policy::new(PolicyWeights::from_bytes(&weights.to_bytes()).unwrap()).unwrap();
    assert_eq!(policy.version(), 3);
    let obs_v = to_vec(&obs);
    let mut scratch = PolicyScratch::default();
    let mut mean_a = vec![0.0; (n * 2) as usize];
    policy.mean_actions(&obs_v, n as usize, &mut scratch, &mut mean_a);
    let d_mean = max_diff(&mean_a, &to_vec(&mean.tanh()));
    let mut samp_a = vec![0.0; (n * 2) as usize];
    policy.actions_with_noise(&obs_v, n as usize, &to_vec(&eps), &mut scratch, &mut samp_a);
    let d_samp = max_diff(&samp_a, &to_vec(&sampled));
    policy.heads(&obs_v, n as usize, &mut scratch);
    let d_ls = max_diff(scratch.log_std(), &to_vec(&log_std));
    let d_mu = max_diff(scratch.mean(), &to_vec(&mean));
    assert!(d_mu <= 1e-5, "μ differs by {d_mu}");
    assert!(d_mean <= 1e-5, "mean action differs by {d_mean}");
    assert!(d_samp <= 1e-5, "sampled action differs by {d_samp}");
    assert!(d_ls <= 1e-5, "log σ differs by {d_ls}");
}

#[test]
fn pure_rust_policy_matches_tch_default_preset() {
    check(vec![256, 256]);
}

#[test]
fn pure_rust_policy_matches_tch_paper_preset() {
    check(vec![1024, 1024]);
}
