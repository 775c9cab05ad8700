//! kill -9 during a running fleet (issue 15, "Faults"): an actor, the replay shard, the
//! learner, the evaluator, and then an actor and the shard at once, each while training
//! runs. After each, the supervisor restarts the role and training goes on (updates rise
//! within a bounded time); the shard restores its last periodic checkpoint; the learner
//! resumes from its newest checkpoint with its counters and version sequence, and the
//! actors take its weights; the evaluator scores checkpoints again. What each kill lost
//! is printed (`--nocapture`). Before the kills, every socket the fleet's processes hold
//! is checked to be on loopback: nothing listens on 0.0.0.0 or ::.

use crate::support::*;
use deadend_common::net::metrics_http::{metric_sum, scrape};
use deadend_fleet::config::{
    ActorsConfig, Budget, EvaluatorSection, FleetConfig, LearnerSection, ShardsConfig,
    SuperviseConfig,
};
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

fn field(run: &Path, key: &str) -> u64 {
    last_progress(run)[key].as_u64().unwrap_or(0)
}

/// Kills the role's process with SIGKILL; its pid.
fn kill(run: &Path, role: &str) -> libc::pid_t {
    let pid = *role_pids(run, role)
        .first()
        .unwrap_or_else(|| panic!("{role} is not running"));
    // SAFETY: kill(2) on a pid read from /proc; at worst it has just exited.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
    pid
}

/// Waits until the role runs again under another pid.
fn restarted(run: &Path, role: &str, old: libc::pid_t) -> bool {
    wait_for(60, || role_pids(run, role).iter().any(|&p| p != old))
}

/// The number after `key=` in the newest line of the role's log holding `marker`.
fn logged(run: &Path, role: &str, marker: &str, key: &str) -> Option<u64> {
    let log = std::fs::read_to_string(run.join("logs").join(format!("{role}.log"))).ok()?;
    let line = log.lines().rev().find(|l| l.contains(marker))?;
    let at = line.find(&format!("{key}="))? + key.len() + 1;
    line[at..]
        .split(|c: char| !c.is_ascii_digit())
        .next()?
        .parse()
        .ok()
}

fn log_tail(run: &Path, role: &str) -> String {
    let log =
        std::fs::read_to_string(run.join("logs").join(format!("{role}.log"))).unwrap_or_default();
    let lines: Vec<&str> = log.lines().collect();
    lines[lines.len().saturating_sub(15)..].join("\n")
}

/// Socket inodes held by a process.
fn socket_inodes(pid: libc::pid_t) -> BTreeSet<u64> {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|d| {
            d.flatten()
                .filter_map(|e| {
                    let link = std::fs::read_link(e.path()).ok()?;
                    let s = link.to_str()?.strip_prefix("socket:[")?;
                    s.strip_suffix(']')?.parse().ok()
                })
                .collect()
        })
        .unwrap_or_default()
}

/// (table, local address in the kernel's hex, state) of every TCP and UDP socket of
/// the fleet's processes.
fn fleet_sockets(pids: &[libc::pid_t]) -> Vec<(String, String, String)> {
    let inodes: BTreeSet<u64> = pids.iter().flat_map(|&p| socket_inodes(p)).collect();
    let mut out = Vec::new();
    for table in ["tcp", "tcp6", "udp", "udp6"] {
        let text = std::fs::read_to_string(format!("/proc/net/{table}")).unwrap_or_default();
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() > 9 && f[9].parse::<u64>().is_ok_and(|i| inodes.contains(&i)) {
                out.push((table.to_string(), f[1].to_string(), f[3].to_string()));
            }
        }
    }
    out
}

/// Whether a `/proc/net` local address (hex `ADDR:PORT`) is on loopback.
fn on_loopback(hex: &str) -> bool {
    let addr = hex.split(':').next().unwrap_or("");
    match addr.len() {
        // 127.0.0.0/8, stored as a little-endian u32: the low byte prints last.
        8 => addr.ends_with("7F"),
        // ::1, and ::ffff:127.x.x.x.
        32 => {
            addr == "00000000000000000000000001000000"
                || (addr.starts_with("0000000000000000FFFF0000") && addr.ends_with("7F"))
        }
        _ => false,
    }
}

#[test]
fn roles_killed_with_sigkill_come_back_and_training_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let cfg = FleetConfig {
        supervise: SuperviseConfig {
            max_restarts: 3,
            ..Default::default()
        },
        ..small_fleet(&run, "faults", 400.0)
    };
    let stop = Arc::new(AtomicBool::new(false));
    let fleet = std::thread::spawn({
        let stop = stop.clone();
        move || deadend_fleet::fleet::run(cfg, stop, false)
    });
    let t0 = Instant::now();
    let updates = || field(&run, "updates");
    // Training goes on: updates rise by `by` within 90 s.
    let goes_on = |what: &str, by: u64| {
        let from = updates();
        assert!(
            wait_for(90, || updates() >= from + by),
            "after {what}: updates stuck at {} (from {from})",
            updates()
        );
    };
    assert!(
        wait_for(120, || updates() >= 200
            && run.join("shard-0/shard-0.ckpt").exists()),
        "the fleet did not train to 200 updates with a shard checkpoint: {}",
        last_progress(&run)
    );

    // Every socket of the fleet is on loopback.
    let fleet_pids = pids(&[&*run.to_string_lossy()]);
    assert!(fleet_pids.len() >= 5, "{fleet_pids:?}");
    let sockets = fleet_sockets(&fleet_pids);
    let listening = sockets
        .iter()
        .filter(|(t, _, state)| t.starts_with("udp") || state == "0A")
        .count();
    assert!(listening >= 5, "every role serves /metrics: {sockets:?}");
    let exposed: Vec<_> = sockets.iter().filter(|s| !on_loopback(&s.1)).collect();
    assert!(exposed.is_empty(), "sockets off loopback: {exposed:?}");
    eprintln!(
        "{} sockets of {} fleet processes, {listening} listening or bound (UDP), all on loopback",
        sockets.len(),
        fleet_pids.len()
    );

    // An actor: restarted, and training goes on.
    let old = kill(&run, "actor-0");
    assert!(restarted(&run, "actor-0", old), "actor-0 was not restarted");
    goes_on("killing actor-0", 50);
    eprintln!("actor-0 killed: restarted; it lost what it had not sent (under one batch)");

    // The shard: it restores its last periodic checkpoint.
    let size_before = metrics_addr(&run, "shard-0")
        .and_then(|a| scrape(a).ok())
        .map(|t| metric_sum(&t, "deadend_replay_size", "") as u64)
        .expect("the shard's size");
    let old = kill(&run, "shard-0");
    assert!(restarted(&run, "shard-0", old), "shard-0 was not restarted");
    assert!(
        wait_for(30, || logged(
            &run,
            "shard-0",
            "restored checkpoint",
            "transitions"
        )
        .is_some()),
        "the restarted shard restored no checkpoint: {}",
        log_tail(&run, "shard-0")
    );
    let restored = logged(&run, "shard-0", "restored checkpoint", "transitions").unwrap();
    assert!(
        restored > 0 && restored <= size_before,
        "{restored} of {size_before}"
    );
    goes_on("killing shard-0", 50);
    eprintln!(
        "shard-0 killed holding {size_before} transitions: restored {restored} from its checkpoint, lost {}",
        size_before - restored
    );

    // The learner: it resumes from its newest checkpoint, and the actors take the
    // restarted learner's weights although its versions start lower than theirs.
    let actors_version = field(&run, "actor_version_max");
    let updates_before = metrics_addr(&run, "learner")
        .and_then(|a| scrape(a).ok())
        .map(|t| metric_sum(&t, "deadend_learner_updates_total", "") as u64)
        .expect("the learner's updates");
    let old = kill(&run, "learner");
    assert!(
        restarted(&run, "learner", old),
        "the learner was not restarted"
    );
    assert!(
        wait_for(60, || logged(&run, "learner", "resumed", "updates")
            .is_some()),
        "the learner did not resume: {}",
        log_tail(&run, "learner")
    );
    let resumed = logged(&run, "learner", "resumed", "updates").unwrap();
    // A checkpoint written in the moment between the scrape and the kill is newer.
    assert!(
        resumed > 0 && resumed <= updates_before + 10,
        "resumed at {resumed}, killed at {updates_before}"
    );
    // Each weights message carries the learner's incarnation (its start time): every
    // actor must end up acting with the restarted learner's.
    let mut new_learner = 0.0;
    let actors_follow = || {
        new_learner = metric_sum(&metrics(&run, "learner"), "deadend_learner_incarnation", "");
        new_learner > 0.0
            && (0..2).all(|i| {
                metric_sum(
                    &metrics(&run, &format!("actor-{i}")),
                    "deadend_actor_policy_incarnation",
                    "",
                ) == new_learner
            })
    };
    assert!(
        wait_for(90, actors_follow),
        "the actors did not take the restarted learner's weights (incarnation {new_learner})"
    );
    goes_on("killing the learner", 50);
    eprintln!(
        "learner killed at {updates_before} updates: resumed at {resumed} (lost {}); the actors held version {actors_version}, then took the restarted learner's weights",
        updates_before.saturating_sub(resumed)
    );

    // The evaluator: restarted, it scores checkpoints written after its restart.
    let old = kill(&run, "evaluator");
    assert!(
        restarted(&run, "evaluator", old),
        "the evaluator was not restarted"
    );
    let after = updates();
    let scored_after = || {
        std::fs::read_dir(run.join("learner")).is_ok_and(|d| {
            d.flatten().any(|e| {
                let meta = std::fs::read_to_string(e.path().join("meta.json")).unwrap_or_default();
                serde_json::from_str::<Value>(&meta).is_ok_and(|m| {
                    m["updates"].as_u64() > Some(after) && m["eval_score"].is_number()
                })
            })
        })
    };
    assert!(
        wait_for(90, scored_after),
        "no checkpoint after the evaluator's restart was scored"
    );
    eprintln!("evaluator killed: restarted, and scored a newer checkpoint");

    // Two at once: an actor and the shard.
    let a = kill(&run, "actor-1");
    let s = kill(&run, "shard-0");
    assert!(restarted(&run, "actor-1", a) && restarted(&run, "shard-0", s));
    goes_on("killing actor-1 and shard-0 together", 50);
    eprintln!("actor-1 and shard-0 killed together: both restarted, training went on");

    stop.store(true, Ordering::Relaxed);
    let summary = fleet.join().unwrap().expect("the fleet run");
    eprintln!("{:.0} s in all", t0.elapsed().as_secs_f64());
    let restarts = |r: &str| summary.restarts.get(r).copied().unwrap_or(0);
    assert_eq!(
        [
            restarts("actor-0"),
            restarts("actor-1"),
            restarts("shard-0"),
            restarts("learner"),
            restarts("evaluator")
        ],
        [1, 1, 2, 1, 1],
        "{summary:?}"
    );
    assert!(summary.clean_shutdown, "{summary:?}");
    let meta: Value = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(summary.learner_checkpoint.as_ref().unwrap()).join("meta.json"),
        )
        .unwrap(),
    )
    .unwrap();
    assert!(
        meta["updates"].as_u64() > Some(updates_before),
        "the final checkpoint went on past the kill: {meta}"
    );
}

/// A shard checkpoint damaged on disk: the shard refuses it (it would rather stop than
/// start empty over it), and the fleet stops at once with the shard's error naming the
/// file, instead of restarting it in a loop.
#[test]
fn a_damaged_shard_checkpoint_stops_the_fleet_with_the_file_named() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    std::fs::create_dir_all(run.join("shard-0")).unwrap();
    std::fs::write(
        run.join("shard-0/shard-0.ckpt"),
        b"DEADRPL2 and then garbage",
    )
    .unwrap();
    let cfg = FleetConfig {
        run_dir: run.clone(),
        namespace: Some(format!("damaged-{}", std::process::id())),
        bin_dir: Some(bin_dir()),
        budget: Budget {
            updates: None,
            seconds: Some(60.0),
            env_steps: None,
        },
        shards: ShardsConfig {
            count: 1,
            capacity: 10_000,
            ..Default::default()
        },
        actors: ActorsConfig {
            count: 1,
            envs: 2,
            ..Default::default()
        },
        learner: LearnerSection {
            device: deadend_common::config::learner::DeviceChoice::Cpu,
            ..Default::default()
        },
        evaluator: EvaluatorSection {
            enabled: false,
            ..Default::default()
        },
        ..Default::default()
    };
    let err = deadend_fleet::fleet::run(cfg, Arc::new(AtomicBool::new(false)), false)
        .expect_err("the fleet ran on a damaged checkpoint");
    let text = format!("{err:#}");
    assert!(
        text.contains("shard-0") && text.contains("shard-0.ckpt"),
        "{text}"
    );
    assert!(
        pids(&[&*run.to_string_lossy()]).is_empty(),
        "processes left behind"
    );
    let kept = std::fs::read(run.join("shard-0/shard-0.ckpt")).unwrap();
    assert_eq!(
        kept, b"DEADRPL2 and then garbage",
        "the file is left for a person to look at"
    );
}
