//! The privileged critic (`privileged_critic`, issue 37): its critics take the
//! observation and the episode's conditions, its actor the observation alone. On a
//! one-step problem whose reward is set by a condition the observation does not show,
//! only the privileged critic can tell two transitions with the same observation and
//! action apart; the actor's inputs, and so the policy's weights, stay as wide as the
//! observation.

use deadend_common::sim::privileged::PRIVILEGED_DIM;
use deadend_learner::sac::{DeviceChoice, Sac, SacBatch, SacConfig};
use tch::{Device, Kind, Tensor};

const OBS: i64 = 5;
const N: i64 = 64;

/// Half the rows run a "delayed" episode (privileged delay input 1) with reward −1, the
/// others an ideal one (0) with reward +1; observations and actions are the same for
/// both halves, and every step ends the episode.
fn batch(privileged: bool) -> SacBatch {
    tch::manual_seed(4);
    let f = (Kind::Float, Device::Cpu);
    let half = Tensor::randn([N / 2, OBS], f);
    let obs = Tensor::cat(&[&half, &half], 0);
    let act_half = Tensor::rand([N / 2, 2], f) * 2.0 - 1.0;
    let actions = Tensor::cat(&[&act_half, &act_half], 0);
    let delayed = Tensor::cat(
        &[Tensor::ones([N / 2, 1], f), Tensor::zeros([N / 2, 1], f)],
        0,
    );
    let rewards = 1.0 - &delayed * 2.0;
    let b = SacBatch {
        obs: obs.shallow_clone(),
        actions,
        rewards,
        next_obs: obs.shallow_clone(),
        terminated: Tensor::ones([N, 1], f),
        weights: None,
        critic_inputs: None,
    };
    if !privileged {
        return b;
    }
    // Known, then the delay; the other privileged inputs zero.
    let mut p = Tensor::zeros([N, PRIVILEGED_DIM as i64], f);
    p = p.index_fill(1, &Tensor::from_slice(&[0i64]), 1.0);
    p.narrow(1, 1, 1).copy_(&delayed);
    let flat = Vec::<f32>::try_from(p.flatten(0, -1)).unwrap();
    b.with_privileged(&flat)
}

fn sac(privileged: bool) -> Sac {
    Sac::new(
        SacConfig {
            hidden: vec![32, 32],
            batch_size: N as usize,
            device: DeviceChoice::Cpu,
            seed: 1,
            privileged_critic: privileged,
            ..Default::default()
        },
        OBS as usize,
        2,
    )
}

/// Mean |Q₁(delayed) − Q₁(ideal)| over the pairs, after 300 updates.
fn separation(privileged: bool) -> f64 {
    let mut s = sac(privileged);
    let b = batch(privileged);
    for _ in 0..300 {
        s.update(&b);
    }
    let obs = b.critic_inputs.as_ref().map_or(&b.obs, |(o, _)| o);
    let (q1, _) = tch::no_grad(|| s.critic.q(obs, &b.actions));
    let d = q1.narrow(0, 0, N / 2) - q1.narrow(0, N / 2, N / 2);
    d.abs().mean(Kind::Float).double_value(&[])
}

#[test]
fn only_the_privileged_critic_tells_apart_what_the_observation_hides() {
    let with = separation(true);
    let without = separation(false);
    // The rewards differ by 2: a critic that sees the delay learns most of it; one that
    // does not sees identical inputs and can only give both the same value.
    assert!(
        with > 1.0,
        "privileged critic separated the halves by {with:.3}"
    );
    assert!(
        without < 1e-4,
        "plain critic separated identical inputs by {without:.6}"
    );
}

#[test]
fn the_actor_stays_as_wide_as_the_observation() {
    let s = sac(true);
    let w = s.policy_weights(0);
    assert_eq!(w.obs_dim, OBS as usize);
    let plain = sac(false);
    let count = |s: &Sac| -> i64 {
        s.critic
            .vs
            .trainable_variables()
            .iter()
            .map(|t| t.numel() as i64)
            .sum()
    };
    // Each of the two critics' first layers gains PRIVILEGED_DIM × 32 weights.
    assert_eq!(count(&s) - count(&plain), 2 * PRIVILEGED_DIM as i64 * 32);
}

#[test]
#[should_panic(expected = "a privileged critic takes batches with critic inputs")]
fn a_batch_without_critic_inputs_is_refused_by_a_privileged_critic() {
    let mut s = sac(true);
    s.update(&batch(false));
}
