//! Helpers of the tests that run a fleet in this process and poke its processes
//! (`faults.rs`, `stall.rs`, `chaos.rs`): the small fleet they train, finding a role's
//! process and `/metrics`, waiting.
#![allow(dead_code)]

use deadend_common::net::metrics_http::scrape;
use serde_json::Value;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// target/debug (or release): where `cargo test --workspace` put the role binaries.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().parent().unwrap().to_path_buf()
}

/// Pids of the processes whose command line holds every needle.
pub fn pids(needles: &[&str]) -> Vec<libc::pid_t> {
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| {
            let pid: libc::pid_t = e.file_name().to_str()?.parse().ok()?;
            let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
            let cmd = String::from_utf8_lossy(&cmd);
            needles.iter().all(|n| cmd.contains(n)).then_some(pid)
        })
        .collect()
}

/// The pids of a role of the fleet in `run` (its process runs on `roles/ROLE.toml`).
pub fn role_pids(run: &Path, role: &str) -> Vec<libc::pid_t> {
    pids(&[&format!("{}/roles/{role}.toml", run.display())])
}

/// Waits up to `secs` for `cond`; whether it came true.
pub fn wait_for(secs: u64, mut cond: impl FnMut() -> bool) -> bool {
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(secs) {
        if cond() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    cond()
}

/// The `/metrics` addresses of the roles whose name starts with `prefix`, from the
/// fleet's Prometheus targets file.
pub fn metrics_addrs(run: &Path, prefix: &str) -> Vec<String> {
    let text = std::fs::read_to_string(run.join("prometheus-targets.json")).unwrap_or_default();
    let targets: Vec<Value> = serde_json::from_str(&text).unwrap_or_default();
    targets
        .iter()
        .filter(|t| {
            t["labels"]["instance_name"]
                .as_str()
                .is_some_and(|n| n.starts_with(prefix))
        })
        .filter_map(|t| t["targets"][0].as_str().map(str::to_string))
        .collect()
}

/// A role's `/metrics` address, from the fleet's Prometheus targets file.
pub fn metrics_addr(run: &Path, role: &str) -> Option<SocketAddr> {
    let text = std::fs::read_to_string(run.join("prometheus-targets.json")).ok()?;
    let targets: Vec<Value> = serde_json::from_str(&text).ok()?;
    targets
        .iter()
        .find(|t| t["labels"]["instance_name"] == role)?["targets"][0]
        .as_str()?
        .parse()
        .ok()
}

/// A role's `/metrics` text (empty when it cannot be read).
pub fn metrics(run: &Path, role: &str) -> String {
    metrics_addr(run, role)
        .and_then(|a| scrape(a).ok())
        .unwrap_or_default()
}

/// The newest line of the run's progress.jsonl.
pub fn last_progress(run: &Path) -> Value {
    std::fs::read_to_string(run.join("progress.jsonl"))
        .unwrap_or_default()
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .unwrap_or(Value::Null)
}

/// The small fleet the fault tests train (`faults`, `chaos`): one shard checkpointing
/// every 2 s, two actors of 4 envs on a pool of 8, a CPU learner checkpointing every 100
/// updates, an evaluator on 6 instances, progress every 0.5 s, for `seconds`. Each test
/// sets what it changes over it.
pub fn small_fleet(run: &Path, name: &str, seconds: f64) -> deadend_fleet::config::FleetConfig {
    use deadend_fleet::config::{
        ActorsConfig, Budget, EvaluatorSection, FleetConfig, LearnerSection, ShardsConfig,
    };
    FleetConfig {
        run_dir: run.to_path_buf(),
        namespace: Some(format!("{name}-{}", std::process::id())),
        bin_dir: Some(bin_dir()),
        progress_interval_s: 0.5,
        budget: Budget {
            updates: None,
            seconds: Some(seconds),
            env_steps: None,
        },
        shards: ShardsConfig {
            count: 1,
            capacity: 50_000,
            min_size: 1_000,
            checkpoint_interval_s: 2.0,
            ..Default::default()
        },
        actors: ActorsConfig {
            count: 2,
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
            checkpoint_every: 100,
            ..Default::default()
        },
        evaluator: EvaluatorSection {
            instances: 6,
            interval_s: 0.5,
            ..Default::default()
        },
        ..Default::default()
    }
}
