//! The ONNX export (`deadend-eval onnx`) read back by tract: the same actions as the
//! Rust policy, the same benchmark trials, the shipped `.onnx` files current, and a model
//! for another observation layout refused.

use deadend_common::policy::onnx::{KEY_LAYOUT, describe, export_checkpoint};
use deadend_common::sim::env::EnvConfig;
use deadend_common::world::generator::{GeneratorConfig, benchmark_specs, generate_all};
use deadend_eval::methods::learned::{LearnedPolicy, load_policy, trained_observation};
use deadend_eval::methods::onnx::{OnnxModel, OnnxPolicy, max_difference};
use deadend_eval::methods::{Method, Sensing};
use deadend_eval::run_all;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../deploy")
        .join(name)
}

#[test]
fn the_shipped_models_are_the_export_of_the_shipped_checkpoints() {
    for name in ["pretrained", "pretrained-tight"] {
        let dir = shipped(name);
        let fresh = export_checkpoint(&dir).unwrap();
        let file = std::fs::read(dir.join("policy.onnx")).unwrap();
        assert!(
            fresh == file,
            "deploy/{name}/policy.onnx is not the export of its checkpoint: rewrite it with \
             `deadend-eval onnx --checkpoint deploy/{name} --out deploy/{name}/policy.onnx`"
        );
        let card = describe(&file).unwrap();
        assert_eq!(
            card.observation().unwrap(),
            trained_observation(&dir).unwrap()
        );
    }
}

/// The learned policy, keeping every observation it was fed.
struct Recording {
    inner: LearnedPolicy,
    seen: Arc<Mutex<Vec<f32>>>,
    dim: usize,
}

impl Method for Recording {
    fn reset(&mut self, s: &deadend_common::world::scenario::Scenario) {
        self.inner.reset(s)
    }
    fn act(&mut self, s: &Sensing) -> [f32; 2] {
        self.seen
            .lock()
            .unwrap()
            .extend_from_slice(&s.obs[..self.dim]);
        self.inner.act(s)
    }
}

#[test]
fn tract_acts_as_the_rust_policy_and_scores_the_same_trials() {
    let dir = shipped("pretrained");
    let model = OnnxModel::load(&dir.join("policy.onnx")).unwrap();
    let w = load_policy(&dir).unwrap();
    let random = max_difference(&model, &w, 4096, 1).unwrap();
    assert!(random <= 1e-5, "random observations: {random:e}");

    // The observations of real episodes: 60 benchmark instances of every tier.
    let cfg = EnvConfig {
        observation: model.observation,
        ..EnvConfig::default()
    };
    let specs: Vec<_> = (0..5)
        .flat_map(|g| benchmark_specs(20_251_213, g))
        .filter(|s| (s.index & 0xFFFF_FFFF) % 30 < 2)
        .collect();
    let scenarios = generate_all(&specs, &GeneratorConfig::default()).unwrap();
    let seen = Arc::new(Mutex::new(Vec::new()));
    let (w2, seen2, dim) = (w.clone(), seen.clone(), model.card.obs_dim);
    let record = move || -> Box<dyn Method> {
        Box::new(Recording {
            inner: LearnedPolicy::new(w2.clone()).unwrap(),
            seen: seen2.clone(),
            dim,
        })
    };
    let native = run_all("sac", &record, &scenarios, &cfg, &|| {});
    let obs = std::mem::take(&mut *seen.lock().unwrap());
    let n = obs.len() / dim;
    assert!(n > 1000, "{n} observations");
    let onnx = model.plan(n).unwrap().run(&obs).unwrap();
    let policy = deadend_common::policy::Policy::new(w).unwrap();
    let mut rust = vec![0.0; n * 2];
    policy.mean_actions(&obs, n, &mut Default::default(), &mut rust);
    let worst = onnx
        .iter()
        .zip(&rust)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst <= 1e-5, "{n} episode observations: {worst:e}");

    let policy = OnnxPolicy::new(&model);
    let make = move || -> Box<dyn Method> { Box::new(policy.clone()) };
    let exported = run_all("onnx", &make, &scenarios, &cfg, &|| {});
    let differ: Vec<String> = native
        .iter()
        .zip(&exported)
        .filter(|(a, b)| (a.success, a.steps, a.collisions) != (b.success, b.steps, b.collisions))
        .map(|(a, b)| {
            format!(
                "{}: sac {}/{} steps, onnx {}/{} steps",
                a.scenario, a.success, a.steps, b.success, b.steps
            )
        })
        .collect();
    assert!(differ.is_empty(), "trials that differ: {differ:#?}");
}

#[test]
fn the_command_exports_checks_and_evaluates_and_refuses_another_layout() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("policy.onnx");
    let eval = env!("CARGO_BIN_EXE_deadend-eval");
    let run = Command::new(eval)
        .args(["onnx", "--checkpoint"])
        .arg(shipped("pretrained"))
        .arg("--out")
        .arg(&out)
        .args(["--check", "2048"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("largest action difference"), "{stdout}");
    assert_eq!(
        std::fs::read(&out).unwrap(),
        std::fs::read(shipped("pretrained").join("policy.onnx")).unwrap()
    );

    // The evaluator runs it like any method.
    let trials = tmp.path().join("trials");
    let run = Command::new(eval)
        .args(["run", "--method", "onnx", "--onnx"])
        .arg(&out)
        .args(["--seed", "5", "--per-cell", "1", "--no-progress", "--out"])
        .arg(&trials)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report = std::fs::read_to_string(trials.join("report.md")).unwrap();
    assert!(report.contains("onnx"), "{report}");

    // A model whose metadata names a layout this build does not feed is refused by name,
    // and so is --method onnx without a model.
    let mut bytes = std::fs::read(&out).unwrap();
    let from = b"clearance36-commands2-contact-46";
    // Every mention (the doc strings name the layout too), the metadata's among them.
    let at: Vec<usize> = (0..=bytes.len() - from.len())
        .filter(|&i| &bytes[i..i + from.len()] == from)
        .collect();
    assert!(!at.is_empty(), "the layout is in the model");
    for i in at {
        bytes[i..i + from.len()].copy_from_slice(b"clearance36-commands2-contact-47");
    }
    let bad = tmp.path().join("bad.onnx");
    std::fs::write(&bad, &bytes).unwrap();
    let run = Command::new(eval)
        .args(["run", "--method", "onnx", "--onnx"])
        .arg(&bad)
        .args(["--seed", "5", "--per-cell", "1", "--no-progress", "--out"])
        .arg(tmp.path().join("bad"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(
        stderr.contains("clearance36-commands2-contact-47"),
        "{stderr}"
    );
    assert!(
        describe(&bytes).unwrap().metadata[KEY_LAYOUT].ends_with("47"),
        "the edit reached the layout key"
    );
    let run = Command::new(eval)
        .args([
            "run",
            "--method",
            "onnx",
            "--seed",
            "5",
            "--per-cell",
            "1",
            "--out",
        ])
        .arg(tmp.path().join("none"))
        .output()
        .unwrap();
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("--onnx FILE"));
}
