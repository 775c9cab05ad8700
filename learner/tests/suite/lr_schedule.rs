//! The learning-rate decay (`lr_final`, `lr_decay_updates`) reaches the optimizers: a
//! rate decayed to 0 stops the actor and the critics from moving, and the schedule
//! follows the update count, so a resumed run picks it up where it was.

use deadend_learner::sac::{DeviceChoice, Sac, SacBatch, SacConfig};
use tch::{Device, Kind, Tensor};

fn batch() -> SacBatch {
    tch::manual_seed(3);
    let f = (Kind::Float, Device::Cpu);
    SacBatch {
        obs: Tensor::randn([32, 5], f),
        actions: Tensor::rand([32, 2], f) * 2.0 - 1.0,
        rewards: Tensor::randn([32, 1], f),
        next_obs: Tensor::randn([32, 5], f),
        terminated: Tensor::zeros([32, 1], f),
        weights: None,
        critic_inputs: None,
    }
}

/// The actor's and the critics' parameters and α (not the targets, which Polyak
/// averaging moves at any learning rate).
fn trained(sac: &Sac) -> Vec<f32> {
    let mut all = Vec::new();
    for vs in [&sac.actor_vs, &sac.critic.vs] {
        let mut vars: Vec<_> = vs.variables().into_iter().collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        for (_, t) in vars {
            all.extend(Vec::<f32>::try_from(t.flatten(0, -1)).unwrap());
        }
    }
    all.push(sac.alpha() as f32);
    all
}

#[test]
fn a_rate_decayed_to_zero_stops_training_and_a_constant_one_does_not() {
    let b = batch();
    let run = |lr_final: Option<f64>| {
        let mut sac = Sac::new(
            SacConfig {
                hidden: vec![16, 16],
                batch_size: 32,
                device: DeviceChoice::Cpu,
                lr: 1e-3,
                lr_final,
                lr_decay_updates: 3,
                seed: 2,
                ..Default::default()
            },
            5,
            2,
        );
        let mut seen = vec![trained(&sac)];
        for _ in 0..5 {
            sac.update(&b);
            seen.push(trained(&sac));
        }
        seen
    };
    // Updates 0, 1, 2 run at 1e-3, 6.7e-4, 3.3e-4; from update 3 on the rate is 0.
    let decayed = run(Some(0.0));
    for k in 0..3 {
        assert_ne!(decayed[k], decayed[k + 1], "update {k} moved nothing");
    }
    assert_eq!(decayed[3], decayed[4], "update 3 ran at a rate above 0");
    assert_eq!(decayed[4], decayed[5], "update 4 ran at a rate above 0");
    // The first update is the same either way: the decay starts from `lr`.
    let constant = run(None);
    assert_eq!(constant[1], decayed[1]);
    assert_ne!(
        constant[4], constant[5],
        "without a decay the rate stays 1e-3"
    );
}
