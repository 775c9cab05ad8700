//! Learnability in CI: a seeded SAC run in one process on 8 easy training dead ends,
//! bounded by env steps, must bring the goal rate of its last 100 episodes to a level a
//! random policy never reaches, and the same run with the learning rate at 0 (a negative
//! control) must not. Steps, not seconds, bound it: one thread, env steps and updates
//! interleaved in a fixed order, so the same seed gives the same run on a loaded CI
//! machine as on an idle one (bounded by 80 s instead, it reached a goal rate of 0.44
//! under load, after 30,480 env steps). The full fleet's curves are in docs/experiments/.

use deadend_learner::dead_end_run::{DeadEndRun, run};
use deadend_learner::sac::{DeviceChoice, SacConfig};
use std::time::Duration;

/// Env steps of the trained run, and of the control (enough for its 100 episodes).
const TRAINED_STEPS: usize = 40_000;
const CONTROL_STEPS: usize = 16_000;

fn cfg(lr: f64, steps: usize) -> DeadEndRun {
    DeadEndRun {
        sac: SacConfig {
            device: DeviceChoice::Cpu,
            threads: 1,
            seed: 3,
            lr,
            ..Default::default()
        },
        max_env_steps: steps,
        // Only a guard against a machine far slower than any CI runner.
        max_time: Duration::from_secs(400),
        seed: 3,
        ..Default::default()
    }
}

#[test]
fn sac_learns_to_escape_easy_dead_ends_and_not_with_lr_zero() {
    let trained = run(&cfg(3e-4, TRAINED_STEPS)).unwrap();
    let control = run(&cfg(0.0, CONTROL_STEPS)).unwrap();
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
    assert!(
        trained.env_steps >= TRAINED_STEPS && control.env_steps >= CONTROL_STEPS,
        "stopped by the time guard, not the step bound"
    );
    assert!(trained.goals.len() >= 100 && control.goals.len() >= 100);
    assert!(t >= 0.5, "trained goal rate {t:.2} < 0.5");
    assert!(c < 0.1, "a policy that never learns reached {c:.2}");
}
