//! Training under chaos, short (`deadend-fleet run --chaos SEED`): a seeded schedule
//! kills the fleet's processes with SIGKILL every few seconds, now and then two at once.
//! Every kind of role is killed at least once, each kill is restarted (the kills do not
//! use up the crash-loop budget), training goes on after every kill, the run still
//! ends on its budget with a clean stop, progress is sampled while restarted roles come
//! back, and every restart of a shard (write-ahead log and ledger on) finds every
//! transition it had acknowledged, none twice.

use crate::support::*;
use deadend_fleet::config::{ChaosConfig, FleetConfig, SuperviseConfig};
use serde_json::Value;
use std::collections::BTreeSet;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

#[test]
fn a_fleet_trains_through_a_chaos_schedule_and_every_role_comes_back() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let cfg = FleetConfig {
        // A budget of one restart: the chaos kills (several a role) must not use it up,
        // only deaths of a process's own would.
        supervise: SuperviseConfig {
            max_restarts: 1,
            ..Default::default()
        },
        chaos: ChaosConfig {
            seed: Some(CHAOS_SEED),
            min_interval_s: 5.0,
            max_interval_s: 8.0,
            pair_share: 0.3,
            ..Default::default()
        },
        bin_dir: Some(slow_evaluator(dir.path())),
        ..small_fleet(&run, "chaos", 75.0)
    };
    let cfg = FleetConfig {
        shards: deadend_fleet::config::ShardsConfig {
            write_ahead_log: true,
            ledger: true,
            ..cfg.shards.clone()
        },
        ..cfg
    };
    let summary = deadend_fleet::fleet::run(cfg, Arc::new(AtomicBool::new(false)), false)
        .expect("the fleet ran through the chaos");
    let kills: Vec<Value> = std::fs::read_to_string(run.join("chaos.jsonl"))
        .expect("chaos.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let kinds: BTreeSet<&str> = kills.iter().filter_map(|k| k["kind"].as_str()).collect();
    eprintln!(
        "{} kills ({:?}), {:?} restarts, {} updates, clean stop {}",
        kills.len(),
        kinds,
        summary.restarts,
        summary.updates,
        summary.clean_shutdown
    );
    assert!(kills.len() >= 6, "{} kills", kills.len());
    for kind in ["actor", "shard", "learner", "evaluator"] {
        assert!(kinds.contains(kind), "no {kind} was killed: {kinds:?}");
    }
    let restarts: u32 = summary.restarts.values().sum();
    assert!(
        restarts as usize >= kills.len(),
        "{restarts} restarts for {} kills",
        kills.len()
    );
    assert!(summary.clean_shutdown, "the stop after the chaos was clean");
    // Nothing acknowledged lost: each shard restart checked its predecessors' ledgers.
    let shard_kills = kills.iter().filter(|k| k["kind"] == "shard").count();
    let ledgers = deadend_fleet::chaos_report::ledger_verdicts(&run).unwrap();
    let (checks, c) = ledgers.get("shard-0").copied().unwrap_or_default();
    eprintln!(
        "ledger: {checks} restarts checked, acknowledged / present / evicted / lost / altered / twice / torn = {c:?}"
    );
    // A restart killed again before it opened its store leaves no verdict of its own.
    assert!(
        checks >= 1 && checks <= shard_kills,
        "{checks} verdicts for {shard_kills} shard kills"
    );
    assert!(c[0] > 0, "the checks saw acknowledged transitions");
    assert_eq!(c[0], c[1] + c[2] + c[3] + c[4], "every one accounted for");
    assert_eq!((c[3], c[4], c[5]), (0, 0, 0), "lost, altered, held twice");
    // Training goes on after each kill: the learner's updates rise in the samples
    // after it (the learner's own kill sends them back to its newest checkpoint first).
    let samples: Vec<(f64, u64)> = std::fs::read_to_string(run.join("progress.jsonl"))
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .map(|v| {
            (
                v["t"].as_f64().unwrap_or(0.0),
                v["updates"].as_u64().unwrap_or(0),
            )
        })
        .collect();
    // The supervisor never waits on a restart: while a role was down for three sample
    // intervals or more, progress was still sampled (a supervisor blocked on a ready
    // line took no sample until it came). The evaluator's restarts take over 2.5 s
    // (`slow_evaluator`), the other roles' mostly a second or two.
    let restarts_seen: Vec<Value> = std::fs::read_to_string(run.join("restarts.jsonl"))
        .expect("restarts.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let long: Vec<(f64, f64)> = restarts_seen
        .iter()
        .map(|r| (r["t_s"].as_f64().unwrap(), r["down_s"].as_f64().unwrap()))
        .filter(|&(_, down)| down >= 1.5)
        .collect();
    eprintln!(
        "{} of {} restarts took 1.5 s or more",
        long.len(),
        restarts_seen.len()
    );
    assert!(
        !long.is_empty(),
        "the evaluator was killed, but no restart took 1.5 s or more"
    );
    for (t, down) in long {
        assert!(
            samples
                .iter()
                .any(|s| s.0 > t + 0.25 && s.0 < t + down - 0.25),
            "no progress sample while a role was down from {t:.1} s for {down:.1} s"
        );
    }
    let end = samples.last().map_or(0.0, |s| s.0);
    for k in &kills {
        let t = k["t_s"].as_f64().unwrap();
        if t > end - 12.0 {
            continue;
        }
        let after: Vec<u64> = samples.iter().filter(|s| s.0 > t).map(|s| s.1).collect();
        let first = after.first().copied().unwrap_or(0);
        assert!(
            after.iter().any(|&u| u > first),
            "no update after the kill at {t:.1} s ({}): stuck at {first}",
            k["role"]
        );
    }
}

/// A seed whose schedule takes every kind of role within the run's first kills
/// (checked by the test above).
const CHAOS_SEED: u64 = 1;

/// A folder of the fleet's binaries in which `deadend-eval` waits 2.5 s before it
/// starts: a role slow to come back (a real evaluator's slice takes 25-35 s to build),
/// where CI's evaluator of 6 instances is ready again within a second. The wrapper
/// `exec`s the binary, so the supervisor's pid and the chaos kills reach it.
fn slow_evaluator(dir: &std::path::Path) -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let real = bin_dir();
    let bins = dir.join("bin");
    std::fs::create_dir_all(&bins).unwrap();
    for e in std::fs::read_dir(&real).unwrap().flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if name.starts_with("deadend-") && !name.contains('.') && e.path().is_file() {
            std::os::unix::fs::symlink(e.path(), bins.join(&*name)).unwrap();
        }
    }
    let eval = bins.join("deadend-eval");
    std::fs::remove_file(&eval).unwrap();
    std::fs::write(
        &eval,
        format!(
            "#!/bin/sh\nsleep 2.5\nexec '{}' \"$@\"\n",
            real.join("deadend-eval").display()
        ),
    )
    .unwrap();
    std::fs::set_permissions(&eval, std::fs::Permissions::from_mode(0o755)).unwrap();
    bins
}
