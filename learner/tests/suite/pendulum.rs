//! The short version of the learning proof: a few thousand Pendulum steps through the
//! learner's SAC must lift the deterministic return far above a random policy's
//! (about −1,200). The full 20,000-step run is `deadend-learner pendulum` (docs/results.md "Measured").

use deadend_learner::pendulum_run::{PendulumRun, run};
use deadend_learner::sac::{DeviceChoice, SacConfig};

#[test]
fn sac_learns_pendulum_short() {
    let cfg = PendulumRun {
        sac: SacConfig {
            device: DeviceChoice::Cpu,
            threads: 1,
            seed: 1,
            lr: deadend_learner::pendulum_run::PENDULUM_LR,
            ..Default::default()
        },
        steps: 5_000,
        learning_starts: 1_000,
        eval_every: 2_500,
        eval_episodes: 5,
        seed: 1,
    };
    let report = run(&cfg);
    let first = report.evals.first().unwrap().1;
    let last = report.evals.last().unwrap().1;
    eprintln!(
        "evals {:?}, {:.0} updates/s",
        report.evals, report.updates_per_second
    );
    assert_eq!(report.updates, 4_001);
    assert_eq!(report.train_returns.len(), 25);
    assert!(
        last > -700.0,
        "return after 5,000 steps: {last} (first eval {first})"
    );
    assert!(report.final_alpha < 1.0, "α should have been tuned down");
}
