//! The default benchmark's 900 trials of the shipped policy, pinned by a digest: a
//! change to the simulator, the conditions or the evaluation that alters any of them
//! (with every condition off) fails here, beside the generator's byte-identical
//! scenario test. A new shipped policy changes the digest on purpose: print it with
//! `cargo nextest run -p deadend-eval -E 'test(/shipped_policy_trials/)'
//! --no-capture` and update it with the policy.

use deadend_common::sim::env::EnvConfig;
use deadend_common::world::generator::{GeneratorConfig, benchmark_specs, generate_all};
use deadend_eval::methods::Method;
use deadend_eval::methods::learned::{LearnedPolicy, load_policy, trained_observation};
use deadend_eval::run_all;
use sha2::{Digest, Sha256};

/// SHA-256 of the 900 trials of `deploy/pretrained` on `deadend-world benchmark`'s
/// default instances (every field but the planning times, which are wall-clock).
const SHIPPED_TRIALS_SHA256: &str =
    "1c2ab27521f04f457f375e4221e9b1929ee64dfe13fdc80bc2c2cba323abf82f";

#[test]
fn the_shipped_policy_trials_on_the_default_benchmark_are_pinned() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/pretrained");
    let w = load_policy(&dir).unwrap();
    let cfg = EnvConfig {
        observation: trained_observation(&dir).unwrap(),
        ..EnvConfig::default()
    };
    assert!(cfg.conditions.is_ideal());
    let specs: Vec<_> = (0..5)
        .flat_map(|g| benchmark_specs(20_251_213, g))
        .collect();
    let scenarios = generate_all(&specs, &GeneratorConfig::default()).unwrap();
    assert_eq!(scenarios.len(), 900);
    let make = move || -> Box<dyn Method> { Box::new(LearnedPolicy::new(w.clone()).unwrap()) };
    let trials = run_all("sac", &make, &scenarios, &cfg, &|| {});
    let mut h = Sha256::new();
    for t in &trials {
        let line = format!(
            "{},{},{},{},{},{},{:016x}\n",
            t.scenario,
            t.success,
            t.crashed,
            t.truncated,
            t.steps,
            t.collisions,
            t.episode_return.to_bits()
        );
        h.update(line.as_bytes());
    }
    let digest: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    let ok = trials.iter().filter(|t| t.success).count();
    println!("{ok} of 900 escaped; digest {digest}");
    assert_eq!(digest, SHIPPED_TRIALS_SHA256, "{ok} of 900 escaped");
}
