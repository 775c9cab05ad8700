//! End to end on one host: 2 replay shards, the learner on the CPU and 2 actors started
//! by the launcher from the workspace's own binaries. Transitions must flow into the
//! shards, the learner must update and broadcast, the actors must act with new policy
//! versions, an actor killed mid-run must be restarted and counted, checkpoints must be
//! written and the whole fleet must shut down cleanly, within the update budget.

use deadend_fleet::config::{
    ActorsConfig, Budget, EvaluatorSection, FleetConfig, LearnerSection, ShardsConfig,
};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

/// target/debug (or release): where `cargo test --workspace` put the role binaries.
fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap().to_path_buf();
    for b in [
        "deadend-replay",
        "deadend-learner",
        "deadend-actor",
        "deadend-eval",
    ] {
        assert!(
            dir.join(b).exists(),
            "{} missing: run the whole workspace's tests (cargo test --workspace builds every binary) or cargo build --workspace",
            dir.join(b).display()
        );
    }
    dir
}

/// The pid of the process whose command line (NUL-separated) contains every needle.
fn find_process(needles: &[&str]) -> Option<libc::pid_t> {
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid: libc::pid_t = e.file_name().to_str()?.parse().ok()?;
        let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
        let cmd = String::from_utf8_lossy(&cmd);
        needles.iter().all(|n| cmd.contains(n)).then_some(pid)
    })
}

#[test]
fn a_local_fleet_trains_restarts_a_dead_actor_and_stops_cleanly() {
    let run = tempfile::tempdir().unwrap();
    let namespace = format!("e2e-{}", std::process::id());
    let cfg = FleetConfig {
        run_dir: run.path().to_path_buf(),
        namespace: Some(namespace.clone()),
        bin_dir: Some(bin_dir()),
        progress_interval_s: 0.5,
        budget: Budget {
            updates: Some(800),
            seconds: Some(100.0),
            env_steps: None,
        },
        shards: ShardsConfig {
            capacity: 50_000,
            min_size: 1_000,
            checkpoint_interval_s: 0.0,
            ..Default::default()
        },
        actors: ActorsConfig {
            envs: 4,
            warmup_steps: 400,
            record_every: 20,
            pool: deadend_common::pool::PoolConfig {
                size: 8,
                refresh_every_steps: 2_000,
                ..Default::default()
            },
            ..Default::default()
        },
        learner: LearnerSection {
            device: deadend_common::config::learner::DeviceChoice::Cpu,
            checkpoint_every: 300,
            ..Default::default()
        },
        evaluator: EvaluatorSection {
            instances: 6,
            interval_s: 0.5,
            ..Default::default()
        },
        ..Default::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    let t0 = Instant::now();
    let fleet = std::thread::spawn({
        let cfg = cfg.clone();
        let stop = stop.clone();
        move || deadend_fleet::fleet::run(cfg, stop, false)
    });
    // Once actor 1 has been up for a while, kill it the hard way.
    let mut killed = false;
    while !fleet.is_finished() && t0.elapsed() < Duration::from_secs(150) {
        std::thread::sleep(Duration::from_millis(200));
        let progress =
            std::fs::read_to_string(run.path().join("progress.jsonl")).unwrap_or_default();
        let updates = progress
            .lines()
            .last()
            .and_then(|l| serde_json::from_str::<serde_json::Value>(l).ok())
            .and_then(|v| v["updates"].as_u64())
            .unwrap_or(0);
        if !killed && updates >= 100 {
            let pid = find_process(&[
                "deadend-actor",
                &format!("{}/roles/actor-1.toml", run.path().display()),
            ])
            .expect("actor 1 is running");
            // SAFETY: kill(2) on a pid read from /proc; at worst it has just exited.
            assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
            killed = true;
        }
    }
    let summary = fleet.join().unwrap().expect("fleet run");
    assert!(killed, "the fleet ended before actor 1 could be killed");
    let secs = t0.elapsed().as_secs_f64();
    assert!(secs < 120.0, "took {secs:.0} s");
    assert_eq!(summary.stop_reason, "update budget", "{summary:?}");
    assert!(summary.updates >= 800, "{summary:?}");
    assert!(
        summary.stored >= 1_000,
        "transitions reached the shards: {summary:?}"
    );
    assert!(summary.env_steps >= summary.stored, "{summary:?}");
    assert!(
        summary.policy_version >= 60,
        "weights broadcast every 10 updates: {summary:?}"
    );
    assert!(
        summary.actor_versions.1 >= 1,
        "every actor acted with broadcast weights: {summary:?}"
    );
    assert!(
        summary.episodes > 0,
        "episode reports reached the coordinator"
    );
    assert_eq!(summary.restarts.get("actor-1"), Some(&1), "{summary:?}");
    assert_eq!(summary.restarts.values().sum::<u32>(), 1);
    assert!(summary.clean_shutdown, "{summary:?}");
    // Stopped at the update budget, in the middle of their work: each role exits within
    // 2 s of its SIGTERM (issue 39, Deliver 8), its final checkpoint written.
    assert!(
        summary.stop_seconds.len() >= 5,
        "actors, learner, shards: {:?}",
        summary.stop_seconds
    );
    for (role, t) in &summary.stop_seconds {
        assert!(*t <= 2.0, "{role} took {t:.2} s after SIGTERM");
    }
    // Checkpoints: the learner's (periodic and final) and each shard's at shutdown.
    let ck = PathBuf::from(
        summary
            .learner_checkpoint
            .as_ref()
            .expect("learner checkpoint"),
    );
    assert!(ck.join("model.safetensors").exists() && ck.join("meta.json").exists());
    let steps = std::fs::read_dir(run.path().join("learner"))
        .unwrap()
        .count();
    assert!(steps >= 2, "periodic and final learner checkpoints");
    for i in 0..2 {
        let d = run.path().join(format!("shard-{i}"));
        assert!(
            std::fs::read_dir(&d).is_ok_and(|mut e| e.next().is_some()),
            "{} empty",
            d.display()
        );
    }
    // The run folder has what the docs promise.
    for f in [
        "config.toml",
        "progress.jsonl",
        "summary.json",
        "logs/learner.log",
        "logs/actor-0.log",
        "logs/shard-1.log",
    ] {
        assert!(run.path().join(f).exists(), "{f} missing");
    }
    let targets: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run.path().join("prometheus-targets.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(targets.as_array().map(|t| t.len()), Some(6), "{targets}");
    // The evaluator scored at least one checkpoint, in its meta.json.
    assert!(summary.evaluated >= 1, "{summary:?}");
    let scored = std::fs::read_dir(run.path().join("learner"))
        .unwrap()
        .flatten()
        .filter(|e| {
            std::fs::read_to_string(e.path().join("meta.json"))
                .is_ok_and(|t| t.contains("\"eval_score\""))
        })
        .count();
    assert!(scored >= 1, "a checkpoint carries its eval_score");
    let last_meta = std::fs::read_to_string(ck.join("meta.json")).unwrap();
    assert!(
        last_meta.contains("\"eval_score\""),
        "the final checkpoint is scored too: {last_meta}"
    );
    let recorded = std::fs::read_dir(run.path().join("episodes")).map_or(0, |d| d.count());
    assert!(recorded > 0, "episodes were recorded");
    // Each role's config is in the run folder, and checkpoints say what they trained with.
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ck.join("meta.json")).unwrap()).unwrap();
    assert_eq!(
        meta["trained_with"]["observation"], "clearance36-commands2-contact-46",
        "{meta}"
    );
    assert_eq!(meta["trained_with"]["reward"]["kind"], "progress", "{meta}");
    assert!(meta["trained_with"]["commit"].is_string(), "{meta}");
    // Every process ran with `--config` on its own file, which parses as its role's
    // config and carries what the fleet file set.
    let role = |f: &str| -> String {
        std::fs::read_to_string(run.path().join("roles").join(f))
            .unwrap_or_else(|e| panic!("roles/{f}: {e}"))
    };
    use deadend_common::config::{actor, evaluator, learner, replay};
    let shard: replay::ServiceConfig = toml::from_str(&role("shard-1.toml")).unwrap();
    assert_eq!((shard.shard, shard.storage.capacity), (1, 50_000));
    assert_eq!(shard.transport.namespace, namespace);
    let l: learner::LearnerConfig = toml::from_str(&role("learner.toml")).unwrap();
    assert_eq!(l.shards, 2);
    assert_eq!(
        l.trained_with["observation"].as_str(),
        Some("clearance36-commands2-contact-46")
    );
    assert_eq!(
        l.observation.dim(),
        46,
        "the learner's networks take all 46"
    );
    let a: actor::ActorConfig = toml::from_str(&role("actor-0.toml")).unwrap();
    assert_eq!((a.actor_id, a.envs), (0, 4));
    let e: evaluator::WatchSettings = toml::from_str(&role("evaluator.toml")).unwrap();
    assert_eq!(e.dir, Some(run.path().join("learner")));
    // The restarted actor acted with the policy at once instead of a second warm-up:
    // each start's log header holds the config it ran with.
    let starts = |name: &str| -> Vec<String> {
        let log = std::fs::read_to_string(run.path().join("logs").join(name)).unwrap();
        let mut out: Vec<String> = Vec::new();
        for l in log.lines() {
            if l.starts_with("# ") {
                out.push(l.to_string());
            } else if let (Some(cfg), Some(last)) = (l.strip_prefix("#> "), out.last_mut()) {
                last.push('\n');
                last.push_str(cfg);
            }
        }
        out
    };
    let a1 = starts("actor-1.log");
    assert_eq!(a1.len(), 2, "{a1:?}");
    assert!(
        a1[0].contains("\nwarmup_steps = 400\n") && a1[1].contains("\nwarmup_steps = 0\n"),
        "{a1:?}"
    );

    // Resume the same run folder: the learner continues from its newest checkpoint, the
    // curriculum from its saved tier, the actors skip the warm-up, the curves go on.
    std::fs::write(run.path().join("curriculum.json"), "{\"tier\": \"medium\"}").unwrap();
    let lines_before = std::fs::read_to_string(run.path().join("progress.jsonl"))
        .unwrap()
        .lines()
        .count();
    let resumed = deadend_fleet::fleet::run(
        FleetConfig {
            budget: Budget {
                updates: Some(100),
                seconds: Some(60.0),
                env_steps: None,
            },
            ..cfg
        },
        stop,
        false,
    )
    .expect("resumed fleet run");
    assert_eq!(resumed.tier, "medium", "{resumed:?}");
    assert!(resumed.updates >= summary.updates + 100, "{resumed:?}");
    assert!(resumed.clean_shutdown, "{resumed:?}");
    let a0 = starts("actor-0.log");
    assert!(
        a0.last().unwrap().contains("\nwarmup_steps = 0\n"),
        "{a0:?}"
    );
    assert!(
        a0.last().unwrap().contains("\ntier = \"medium\"\n"),
        "{a0:?}"
    );
    let progress = std::fs::read_to_string(run.path().join("progress.jsonl")).unwrap();
    let ts: Vec<f64> = progress
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["t"]
                .as_f64()
                .unwrap()
        })
        .collect();
    assert!(
        ts.len() > lines_before,
        "the resumed run appended its progress"
    );
    assert!(
        ts.windows(2).all(|w| w[1] >= w[0]),
        "wall time goes on: {ts:?}"
    );
}

#[test]
fn a_bad_fleet_file_is_refused_with_the_key_named() {
    let run = tempfile::tempdir().unwrap();
    let cfg = FleetConfig {
        run_dir: run.path().to_path_buf(),
        bin_dir: Some(bin_dir()),
        learner: LearnerSection {
            sac: toml::from_str("lrr = 1e-3").unwrap(),
            ..Default::default()
        },
        ..Default::default()
    };
    let e = deadend_fleet::fleet::run(cfg, Arc::new(AtomicBool::new(false)), false)
        .unwrap_err()
        .to_string();
    assert!(e.contains("learner.sac") && e.contains("lrr"), "{e}");
    assert!(
        !run.path().join("logs").exists(),
        "nothing started before the mistake was found"
    );
    let e = toml::from_str::<FleetConfig>("[shards]\nsampler = \"greedy\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("greedy") && e.contains("sampler"), "{e}");
    let text = "[actors]\ncount = 2\nenvz = 3\n";
    let e = toml::from_str::<FleetConfig>(text).unwrap_err().to_string();
    assert!(e.contains("envz"), "{e}");
}
