//! The fleet's metrics in a real Prometheus (issue 14): Debian's `prometheus` (installed
//! by deploy/setup.sh), with the shipped `dashboards/prometheus.yml`, scrapes a short
//! local fleet through the targets file the fleet writes, on loopback, and the key series come back through its HTTP API: env steps/s,
//! inserts/s, updates/s, policy lag and the goal rate by tier. Skips with a message when
//! `prometheus` is not installed, and fails instead when `CI=true`.

use deadend_common::testkit::wait_until;
use deadend_fleet::config::{
    ActorsConfig, Budget, EvaluatorSection, FleetConfig, LearnerSection, ShardsConfig,
};
use std::io::{Read, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().parent().unwrap().to_path_buf()
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Percent-encodes a PromQL query for a URL.
fn encode(q: &str) -> String {
    q.bytes()
        .map(|b| match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'~' => {
                (b as char).to_string()
            }
            _ => format!("%{b:02X}"),
        })
        .collect()
}

/// `GET /api/v1/query?query=Q` on Prometheus at `port`: the result vector.
fn query(port: u16, q: &str) -> Vec<serde_json::Value> {
    let Ok(mut s) = std::net::TcpStream::connect(("127.0.0.1", port)) else {
        return Vec::new();
    };
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let req = format!(
        "GET /api/v1/query?query={} HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n",
        encode(q)
    );
    if s.write_all(req.as_bytes()).is_err() {
        return Vec::new();
    }
    let mut text = String::new();
    let _ = s.read_to_string(&mut text);
    let body = text.split("\r\n\r\n").nth(1).unwrap_or("");
    serde_json::from_str::<serde_json::Value>(body)
        .ok()
        .and_then(|v| v["data"]["result"].as_array().cloned())
        .unwrap_or_default()
}

/// The values of a query's series, by their `tier` label (or "" without one).
fn values(port: u16, q: &str) -> Vec<(String, f64)> {
    query(port, q)
        .iter()
        .filter_map(|r| {
            let v: f64 = r["value"][1].as_str()?.parse().ok()?;
            Some((r["metric"]["tier"].as_str().unwrap_or("").to_string(), v))
        })
        .collect()
}

#[test]
fn prometheus_scrapes_a_running_fleet_and_answers_the_key_queries() {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    if Command::new("prometheus")
        .arg("--version")
        .output()
        .is_err()
    {
        assert!(
            !ci,
            "CI=true and prometheus is missing: deploy/setup.sh installs it"
        );
        eprintln!("skipped: prometheus not installed (deploy/setup.sh installs it)");
        return;
    }
    let run = tempfile::tempdir().unwrap();
    let cfg = FleetConfig {
        run_dir: run.path().join("run"),
        namespace: Some(format!("prom-{}", std::process::id())),
        bin_dir: Some(bin_dir()),
        progress_interval_s: 0.5,
        budget: Budget {
            seconds: Some(120.0),
            ..Budget::default()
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
            checkpoint_every_s: 0.0,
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
        let (cfg, stop) = (cfg.clone(), stop.clone());
        move || deadend_fleet::fleet::run(cfg, stop, false)
    });
    let targets = cfg.run_dir.join("prometheus-targets.json");
    wait_until(Duration::from_secs(90), Duration::from_millis(200), || {
        targets.exists() || fleet.is_finished()
    });
    assert!(targets.exists(), "the fleet wrote no targets file");
    let port = free_port();
    // The shipped scrape config (README: `prometheus --config.file=dashboards/prometheus.yml`),
    // pointed at this run's targets file instead of runs/local's.
    let shipped = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../dashboards/prometheus.yml"),
    )
    .unwrap();
    assert!(shipped.contains("../runs/local/prometheus-targets.json"));
    let config = run.path().join("prometheus.yml");
    std::fs::write(
        &config,
        shipped.replace(
            "../runs/local/prometheus-targets.json",
            &targets.display().to_string(),
        ),
    )
    .unwrap();
    let mut prometheus = Command::new("prometheus")
        .arg(format!("--config.file={}", config.display()))
        .arg(format!("--web.listen-address=127.0.0.1:{port}"))
        .arg(format!(
            "--storage.tsdb.path={}",
            run.path().join("tsdb").display()
        ))
        .stdout(Stdio::null())
        .stderr(Stdio::from(
            std::fs::File::create(run.path().join("prometheus.log")).unwrap(),
        ))
        .spawn()
        .expect("prometheus");

    let queries = [
        (
            "env steps/s",
            "sum(rate(deadend_actor_env_steps_total[20s]))",
        ),
        ("inserts/s", "sum(rate(deadend_replay_inserts_total[20s]))"),
        ("updates/s", "sum(rate(deadend_learner_updates_total[20s]))"),
        ("policy lag", "max(deadend_learner_policy_lag_avg) >= 0"),
        (
            "goal rate by tier",
            "sum by (tier) (increase(deadend_actor_episodes_total{outcome=\"goal\"}[1m])) \
             / sum by (tier) (increase(deadend_actor_episodes_total[1m]))",
        ),
    ];
    let mut got = std::collections::BTreeMap::new();
    let mut roles = std::collections::BTreeSet::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(85) && (got.len() < queries.len() || roles.len() < 3) {
        std::thread::sleep(Duration::from_secs(1));
        // Every series says which role exported it.
        for r in query(port, "count by (role) ({__name__=~\"deadend_.+\"})") {
            if let Some(role) = r["metric"]["role"].as_str() {
                roles.insert(role.to_string());
            }
        }
        for (what, q) in queries {
            let v = values(port, q);
            let ok = match what {
                // Rates must be positive: the fleet is running.
                "env steps/s" | "inserts/s" | "updates/s" => v.iter().any(|(_, x)| *x > 0.0),
                // A ratio per tier that has had episodes.
                "goal rate by tier" => v.iter().any(|(t, x)| !t.is_empty() && x.is_finite()),
                _ => !v.is_empty(),
            };
            if ok {
                got.insert(what, v);
            }
        }
    }
    let _ = prometheus.kill();
    let _ = prometheus.wait();
    stop.store(true, Ordering::Relaxed);
    let summary = fleet.join().unwrap().expect("fleet run");
    let log = std::fs::read_to_string(run.path().join("prometheus.log")).unwrap_or_default();
    for (what, q) in queries {
        assert!(
            got.contains_key(what),
            "Prometheus never answered {what} ({q}); got {got:?}\n{}",
            &log[log.len().saturating_sub(2000)..]
        );
    }
    eprintln!("{got:?}, roles {roles:?}");
    for role in ["actor", "replay", "learner"] {
        assert!(
            roles.contains(role),
            "no series labelled role={role}: {roles:?}"
        );
    }
    assert!(summary.updates > 0, "{summary:?}");
}
