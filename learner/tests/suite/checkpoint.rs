//! Checkpoints restore the learner exactly: a run interrupted, saved and resumed ends
//! with the same weights, α, optimizer moments and counters as one that never stopped;
//! retention keeps the last N and the best; Python's safetensors reads the file.

use deadend_learner::checkpoint;
use deadend_learner::sac::{DeviceChoice, Sac, SacBatch, SacConfig};
use std::collections::BTreeMap;
use tch::{Device, Kind, Tensor};

/// libtorch's RNG is process-wide and every update reseeds it: tests that update in
/// parallel threads would draw each other's noise, so they take turns.
static TORCH_RNG: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn batches() -> Vec<SacBatch> {
    tch::manual_seed(9);
    let f = (Kind::Float, Device::Cpu);
    (0..4)
        .map(|_| SacBatch {
            obs: Tensor::randn([32, 5], f),
            actions: Tensor::rand([32, 2], f) * 2.0 - 1.0,
            rewards: Tensor::randn([32, 1], f),
            next_obs: Tensor::randn([32, 5], f),
            terminated: Tensor::zeros([32, 1], f),
            weights: None,
            critic_inputs: None,
        })
        .collect()
}

fn cfg() -> SacConfig {
    SacConfig {
        hidden: vec![32, 32],
        batch_size: 32,
        device: DeviceChoice::Cpu,
        seed: 4,
        ..Default::default()
    }
}

fn params(sac: &Sac) -> Vec<f32> {
    let mut all = Vec::new();
    for vs in [&sac.actor_vs, &sac.critic.vs, &sac.critic_target.vs] {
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
fn resume_continues_exactly_where_it_stopped() {
    let _turn = TORCH_RNG.lock().unwrap_or_else(|e| e.into_inner());
    let bs = batches();
    let dir = tempfile::tempdir().unwrap();
    let mut a = Sac::new(cfg(), 5, 2);
    for k in 0..30 {
        a.update(&bs[k % 4]);
    }
    let saved = checkpoint::save(&a, dir.path(), 3, Some(-10.0), BTreeMap::new()).unwrap();
    for k in 30..50 {
        a.update(&bs[k % 4]);
    }
    let (mut b, meta) = checkpoint::load(&saved, DeviceChoice::Cpu).unwrap();
    assert_eq!(meta.updates, 30);
    assert_eq!(meta.policy_version, 3);
    assert_eq!(b.updates, 30);
    for k in 30..50 {
        b.update(&bs[k % 4]);
    }
    assert_eq!(b.updates, a.updates);
    assert_eq!(b.critic_opt.step, a.critic_opt.step);
    assert_eq!(params(&a), params(&b), "resumed run diverged");
    // A fresh learner (no checkpoint) differs, so the comparison above can fail.
    let mut c = Sac::new(cfg(), 5, 2);
    for k in 30..50 {
        c.update(&bs[k % 4]);
    }
    assert_ne!(params(&a), params(&c));
}

#[test]
fn retention_keeps_the_last_n_and_the_best() {
    let _turn = TORCH_RNG.lock().unwrap_or_else(|e| e.into_inner());
    let bs = batches();
    let dir = tempfile::tempdir().unwrap();
    let mut s = Sac::new(cfg(), 5, 2);
    let scores = [-50.0, -5.0, -40.0, -30.0, -20.0];
    for score in scores {
        s.update(&bs[0]);
        checkpoint::save(&s, dir.path(), s.updates, Some(score), BTreeMap::new()).unwrap();
    }
    let rule = checkpoint::Retention {
        keep_last: 2,
        keep_top: 0,
        curve_s: 0.0,
    };
    checkpoint::prune(dir.path(), &rule).unwrap();
    let left: Vec<String> = checkpoint::list(dir.path())
        .unwrap()
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().to_string())
        .collect();
    assert_eq!(left, ["step-000000002", "step-000000004", "step-000000005"]);
    assert!(
        checkpoint::best(dir.path())
            .unwrap()
            .ends_with("step-000000002")
    );
    assert!(
        checkpoint::latest(dir.path())
            .unwrap()
            .ends_with("step-000000005")
    );
    let Err(err) = checkpoint::load(&dir.path().join("step-000000001"), DeviceChoice::Cpu) else {
        panic!("a pruned checkpoint loaded");
    };
    assert!(err.to_string().contains("meta.json"), "{err}");
}

#[test]
fn python_safetensors_reads_the_checkpoint() {
    let _turn = TORCH_RNG.lock().unwrap_or_else(|e| e.into_inner());
    let python =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../.deps/python/bin/python");
    assert!(python.exists(), "run deploy/setup.sh first");
    let dir = tempfile::tempdir().unwrap();
    let mut s = Sac::new(cfg(), 5, 2);
    s.update(&batches()[0]);
    let ckpt = checkpoint::save(&s, dir.path(), 1, None, BTreeMap::new()).unwrap();
    let script = r#"
import json, sys
from safetensors.numpy import load_file
t = load_file(sys.argv[1] + "/model.safetensors")
meta = json.load(open(sys.argv[1] + "/meta.json"))
print(json.dumps({"n": len(t), "actor_fc0": list(t["actor.fc0.weight"].shape),
                  "log_alpha": float(t["log_alpha"][0]), "updates": meta["updates"],
                  "critic": sorted(k for k in t if k.startswith("critic.q1."))}))
"#;
    let out = std::process::Command::new(python)
        .args(["-c", script])
        .arg(&ckpt)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["actor_fc0"], serde_json::json!([32, 5]));
    assert_eq!(v["updates"], 1);
    assert!((v["log_alpha"].as_f64().unwrap() - s.alpha().ln()).abs() < 1e-6);
    assert_eq!(v["critic"].as_array().unwrap().len(), 6);
    assert!(v["n"].as_u64().unwrap() > 20);
}

#[test]
fn evaluators_pull_latest_best_and_a_step_over_zenoh() {
    let _turn = TORCH_RNG.lock().unwrap_or_else(|e| e.into_inner());
    use deadend_common::net::checkpoint_store;
    use deadend_common::net::transport::{Backend, Transport, TransportConfig};
    use std::time::Duration;
    let bs = batches();
    let dir = tempfile::tempdir().unwrap();
    let mut s = Sac::new(cfg(), 5, 2);
    for score in [-30.0, -10.0, -20.0] {
        s.update(&bs[0]);
        checkpoint::save(&s, dir.path(), s.updates, Some(score), BTreeMap::new()).unwrap();
    }
    let endpoint = deadend_common::testkit::free_endpoint();
    let ns = format!("pull-{}", std::process::id());
    let zenoh = |listen: bool| TransportConfig {
        backend: Backend::Zenoh,
        namespace: ns.clone(),
        zenoh: deadend_common::testkit::zenoh_side(listen, &endpoint),
        ..Default::default()
    };
    let learner = Transport::open(&zenoh(true)).unwrap();
    let _server = checkpoint_store::serve(&learner, dir.path().to_path_buf()).unwrap();
    let evaluator = Transport::open(&zenoh(false)).unwrap();
    let dest = tempfile::tempdir().unwrap();
    // The first query may race the link coming up: retry briefly.
    let mut latest = None;
    for _ in 0..50 {
        latest = checkpoint_store::pull(&evaluator, "latest", dest.path(), Duration::from_secs(2))
            .unwrap();
        if latest.is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let latest = latest.expect("latest pulled");
    let (pulled, meta) = checkpoint::load(&latest, DeviceChoice::Cpu).unwrap();
    assert_eq!(meta.updates, 3);
    assert_eq!(params(&pulled), params(&s), "pulled weights differ");
    let best = checkpoint_store::pull(&evaluator, "best", dest.path(), Duration::from_secs(5))
        .unwrap()
        .unwrap();
    assert_eq!(checkpoint::read_meta(&best).unwrap().updates, 2);
    let step1 = checkpoint_store::pull(&evaluator, "step/1", dest.path(), Duration::from_secs(5))
        .unwrap()
        .unwrap();
    assert_eq!(
        checkpoint::read_meta(&step1).unwrap().eval_score,
        Some(-30.0)
    );
    let none =
        checkpoint_store::pull(&evaluator, "step/99", dest.path(), Duration::from_secs(5)).unwrap();
    assert!(none.is_none(), "a missing step is answered as missing");
}
