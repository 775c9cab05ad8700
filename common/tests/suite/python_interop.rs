//! An independent reader decodes our live stream: the Python `eclipse-zenoh` package
//! (installed by deploy/setup.sh into .deps/python) subscribes to transition batches
//! that this test publishes over zenoh on loopback, and decodes them with NumPy by the
//! layout in docs/wire.md (docs/examples/decode_transitions.py).

use deadend_common::net::transport::{Backend, Topic, Transport, TransportConfig, ZenohConfig};
use deadend_common::wire::{TransitionRecord, encode_batch};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn record(batch: u32, k: u32) -> TransitionRecord {
    let mut r = TransitionRecord::zeroed();
    // Above 2³² so a 32-bit misread would show.
    r.episode_id = 1_000_000_000_007 + batch as u64;
    r.policy_version = 42;
    r.actor_id = 5;
    r.env_id = k;
    r.step = 17 + k;
    r.obs = std::array::from_fn(|i| batch as f32 * 100.0 + k as f32 + i as f32 * 0.25);
    r.next_obs = std::array::from_fn(|i| -(i as f32) * 0.5);
    r.action = [0.75, -0.125 * (batch % 8) as f32];
    r.reward = -100.5;
    r.terminated = (k == 2) as u8;
    r
}

#[test]
fn python_eclipse_zenoh_decodes_a_live_stream() {
    let python = repo().join(".deps/python/bin/python");
    assert!(
        python.exists(),
        "{} is missing: run deploy/setup.sh (the test command does)",
        python.display()
    );
    let endpoint = deadend_common::testkit::free_endpoint();
    let cfg = TransportConfig {
        backend: Backend::Zenoh,
        namespace: format!("py-{}", std::process::id()),
        zenoh: ZenohConfig {
            listen: vec![endpoint.clone()],
            ..Default::default()
        },
        ..Default::default()
    };
    let t = Transport::open(&cfg).unwrap();
    let mut publisher = t.publisher(Topic::Transitions(0)).unwrap();
    let key = Topic::Transitions(0).key(&cfg.namespace);
    let batches = 6u32;
    let mut reader = Command::new(&python)
        .arg(repo().join("docs/examples/decode_transitions.py"))
        .args(["--connect", &endpoint, "--key", &key])
        .args(["--batches", &batches.to_string()])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(
        publisher
            .wait_for_receivers(Duration::from_secs(30))
            .unwrap(),
        "the Python subscriber never appeared"
    );
    // One foreign batch first: the reader must refuse it, not misread it.
    let mut foreign = encode_batch(&[record(0, 0)], 0);
    foreign[8] = 1; // schema 1
    publisher.send(&foreign).unwrap();
    let mut expected_sum = 0.0f64;
    for b in 0..batches {
        let recs: Vec<_> = (0..4).map(|k| record(b, k)).collect();
        expected_sum += recs.iter().map(|r| r.obs[0] as f64).sum::<f64>();
        publisher.send(&encode_batch(&recs, 100 + b)).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let start = Instant::now();
    let status = loop {
        if let Some(s) = reader.try_wait().unwrap() {
            break s;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "reader hung");
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut out = String::new();
    std::io::Read::read_to_string(&mut reader.stdout.take().unwrap(), &mut out).unwrap();
    assert!(status.success(), "python reader failed: {out}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["batches"], batches);
    assert_eq!(v["records"], batches * 4);
    assert_eq!(v["refused"], 1);
    let seqs: Vec<u64> = v["seqs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap())
        .collect();
    assert_eq!(seqs, (100..100 + batches as u64).collect::<Vec<_>>());
    assert_eq!(v["obs0_sum"].as_f64().unwrap(), expected_sum);
    let first = &v["first"];
    let r = record(0, 0);
    assert_eq!(first["episode_id"].as_u64().unwrap(), r.episode_id);
    assert_eq!(first["policy_version"], 42);
    assert_eq!(first["actor_id"], 5);
    assert_eq!(first["step"], 17);
    assert_eq!(first["reward"].as_f64().unwrap(), -100.5);
    assert_eq!(first["terminated"], 0);
    let next: Vec<f64> = first["next_obs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(next.len(), 46);
    assert_eq!(next[45], -22.5);
    let actions = v["actions"].as_array().unwrap();
    assert_eq!(actions[3][1].as_f64().unwrap(), -0.375);
}
