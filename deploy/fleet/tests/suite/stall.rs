//! A stalled learner (issue 15, "Faults"): SIGSTOP on the learner while 4 actors go on
//! for a minute. The shard's rate limiter stops taking their batches, so the actors'
//! sends are refused and counted, nothing queues without bound: the resident memory of
//! the shard and of every actor stays flat over the second half of the stall (peak RSS
//! is printed with `--nocapture`). Nothing deadlocks: on SIGCONT the learner trains on.

use crate::support::*;
use deadend_common::net::metrics_http::metric_sum;
use deadend_fleet::config::{
    ActorsConfig, Budget, EvaluatorSection, FleetConfig, LearnerSection, ShardsConfig,
};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

const STALL_S: u64 = 60;

fn pid_of(run: &Path, role: &str) -> libc::pid_t {
    *role_pids(run, role)
        .first()
        .unwrap_or_else(|| panic!("{role} is not running"))
}

/// (VmRSS, VmHWM) in KiB.
fn rss_kib(pid: libc::pid_t) -> (u64, u64) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let get = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
            .unwrap_or(0)
    };
    (get("VmRSS:"), get("VmHWM:"))
}

fn learner_updates(run: &Path) -> u64 {
    metric_sum(
        &metrics(run, "learner"),
        "deadend_learner_updates_total",
        "",
    ) as u64
}

#[test]
fn a_stopped_learner_holds_memory_flat_and_training_resumes_on_sigcont() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let cfg = FleetConfig {
        run_dir: run.clone(),
        namespace: Some(format!("stall-{}", std::process::id())),
        bin_dir: Some(bin_dir()),
        progress_interval_s: 1.0,
        budget: Budget {
            updates: None,
            seconds: Some(300.0),
            env_steps: None,
        },
        shards: ShardsConfig {
            count: 1,
            capacity: 200_000,
            min_size: 1_000,
            checkpoint_interval_s: 0.0,
            ..Default::default()
        },
        actors: ActorsConfig {
            count: 4,
            envs: 4,
            warmup_steps: 400,
            record_every: 0,
            pool: deadend_common::pool::PoolConfig {
                size: 8,
                refresh_every_steps: 2_000,
                ..Default::default()
            },
            ..Default::default()
        },
        learner: LearnerSection {
            device: deadend_common::config::learner::DeviceChoice::Cpu,
            checkpoint_every: 0,
            ..Default::default()
        },
        evaluator: EvaluatorSection {
            enabled: false,
            ..Default::default()
        },
        ..Default::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    let fleet = std::thread::spawn({
        let stop = stop.clone();
        move || deadend_fleet::fleet::run(cfg, stop, false)
    });
    assert!(
        wait_for(120, || learner_updates(&run) >= 100),
        "the fleet did not reach 100 updates"
    );
    let roles = ["shard-0", "actor-0", "actor-1", "actor-2", "actor-3"];
    let learner = pid_of(&run, "learner");
    // SAFETY: kill(2) on a pid read from /proc.
    assert_eq!(unsafe { libc::kill(learner, libc::SIGSTOP) }, 0);
    let stalled = Instant::now();
    let undelivered = || {
        (0..4)
            .map(|i| {
                metric_sum(
                    &metrics(&run, &format!("actor-{i}")),
                    "deadend_actor_batches_undelivered_total",
                    "",
                ) as u64
            })
            .sum::<u64>()
    };
    let steps =
        |role: &str| metric_sum(&metrics(&run, role), "deadend_actor_env_steps_total", "") as u64;
    let inserts = || {
        metric_sum(
            &metrics(&run, "shard-0"),
            "deadend_replay_inserts_total",
            "",
        ) as u64
    };
    std::thread::sleep(Duration::from_secs(STALL_S / 2));
    let half: Vec<(u64, u64)> = roles.iter().map(|r| rss_kib(pid_of(&run, r))).collect();
    let (undelivered_half, inserts_half) = (undelivered(), inserts());
    std::thread::sleep(stalled + Duration::from_secs(STALL_S) - Instant::now());
    let end: Vec<(u64, u64)> = roles.iter().map(|r| rss_kib(pid_of(&run, r))).collect();
    let (undelivered_end, inserts_end) = (undelivered(), inserts());
    let actor_steps: u64 = (0..4).map(|i| steps(&format!("actor-{i}"))).sum();
    // SAFETY: as above.
    assert_eq!(unsafe { libc::kill(learner, libc::SIGCONT) }, 0);
    for ((role, h), e) in roles.iter().zip(&half).zip(&end) {
        eprintln!(
            "{role}: RSS {} MiB at {}s, {} MiB at {STALL_S}s of the stall, peak {} MiB",
            h.0 / 1024,
            STALL_S / 2,
            e.0 / 1024,
            e.1 / 1024
        );
        // Flat: the second half of the stall adds no more than 16 MiB to anyone.
        assert!(
            e.0 <= h.0 + 16 * 1024,
            "{role} grew from {} to {} KiB while the learner was stopped",
            h.0,
            e.0
        );
    }
    eprintln!(
        "second half of the stall: shard stored {} transitions, actors' refused sends {} (counted in deadend_actor_batches_undelivered_total), actors at {actor_steps} env steps",
        inserts_end - inserts_half,
        undelivered_end - undelivered_half
    );
    assert!(
        undelivered_end > undelivered_half,
        "the actors' refused batches are counted"
    );
    let before = learner_updates(&run);
    assert!(
        wait_for(60, || learner_updates(&run) >= before + 50),
        "the learner did not train on after SIGCONT (at {})",
        learner_updates(&run)
    );
    stop.store(true, Ordering::Relaxed);
    let summary = fleet.join().unwrap().expect("the fleet run");
    assert!(summary.clean_shutdown, "{summary:?}");
    assert_eq!(summary.restarts.values().sum::<u32>(), 0, "{summary:?}");
}
