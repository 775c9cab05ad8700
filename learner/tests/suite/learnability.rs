//! Learnability in CI: a seeded, bounded SAC run in one process on 8 easy training dead
//! ends must bring the goal rate of its last 100 episodes to a level a random policy
//! never reaches, and the same run with the learning rate at 0 (a negative control)
//! must not. The full fleet's curves are in docs/experiments/.

use deadend_learner::dead_end_run::{DeadEndRun, run};
use deadend_learner::sac::{DeviceChoice, SacConfig};
use std::time::Duration;

fn cfg(lr: f64) -> DeadEndRun {
    DeadEndRun {
        sac: SacConfig {
            device: DeviceChoice::Cpu,
            threads: 1,
            seed: 3,
            lr,
            ..Default::default()
        },
        max_env_steps: 120_000,
        max_time: Duration::from_secs(80),
        seed: 3,
        ..Default::default()
    }
}

#[test]
fn sac_learns_to_escape_easy_dead_ends_and_not_with_lr_zero() {
    let trained = run(&cfg(3e-4)).unwrap();
    let control = run(&cfg(0.0)).unwrap();
    let (t, c) = (trained.recent_goal_rate(100), control.recent_goal_rate(100));
    eprintln!(
        "trained: goal rate {t:.2} over the last 100 of {} episodes, {} env steps, {} updates, {:.0} s; \
         lr 0: {c:.2} over the last 100 of {} episodes, {} env steps",
        trained.goals.len(),
        trained.env_steps,
        trained.updates,
        trained.seconds,
        control.goals.len(),
        control.env_steps
    );
    assert!(trained.goals.len() >= 100 && control.goals.len() >= 100);
    assert!(t >= 0.5, "trained goal rate {t:.2} < 0.5");
    assert!(c < 0.1, "a policy that never learns reached {c:.2}");
}
