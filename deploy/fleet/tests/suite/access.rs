//! Who may reach a fleet across hosts (issue 15, "Access"): the fleet of `hosts.rs`
//! (router, shards and learner on `trainer`, two actors on `actors`) runs with mutual TLS
//! (`deploy/certs.sh` certificates, `[network] certificates`) and the router's access
//! control, the evaluator beside the actors pulling checkpoints from the learner, while
//! an intruder on a third host tries, as this test binary run inside it:
//!
//! - with no certificate, over TLS and over plain TCP: it cannot connect at all;
//! - with a certificate from another authority: it cannot connect;
//! - with a real actor's certificate: it connects (an actor may), but its weights and
//!   priorities reach no one (the actors and the shard count no bad message), it
//!   receives none of the learner's sample batches and pulls no checkpoint.
//!
//! A positive control shows the observation can fail: the same junk sent with the
//! learner's certificate, which may publish weights, reaches the actors, which count it
//! as bad. Training goes on throughout. Needs root and iproute2 (skips otherwise, fails
//! under `CI=true`).

use crate::netns::*;
use crate::support;
use deadend_common::config::transport::ZenohTls;
use deadend_common::config::transport::{Backend, TransportConfig, ZenohConfig, ZenohMode};
use deadend_common::net::metrics_http::{metric_sum, scrape};
use deadend_common::net::transport::{Topic, Transport};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn certs(dir: &Path, roles: &[&str]) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../certs.sh");
    let out = Command::new("bash")
        .arg(script)
        .arg(dir)
        .args(roles)
        .output()
        .expect("deploy/certs.sh");
    assert!(
        out.status.success(),
        "deploy/certs.sh: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn client(router: &str, namespace: &str, tls: Option<ZenohTls>) -> TransportConfig {
    TransportConfig {
        backend: Backend::Zenoh,
        namespace: namespace.into(),
        zenoh: ZenohConfig {
            mode: ZenohMode::Client,
            connect: vec![router.into()],
            tls,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// Sum of a counter over the processes at `addrs`.
fn counter(addrs: &[SocketAddr], name: &str, labels: &str) -> f64 {
    addrs
        .iter()
        .filter_map(|a| scrape(*a).ok())
        .map(|t| metric_sum(&t, name, labels))
        .sum()
}

fn env(k: &str) -> String {
    std::env::var(k).unwrap_or_else(|_| panic!("{k} unset: a child of access.rs"))
}

fn addrs(k: &str) -> Vec<SocketAddr> {
    env(k).split(',').filter_map(|a| a.parse().ok()).collect()
}

/// The intruder: run by the test inside the intruder's namespace. Prints one line
/// `RESULT {json}` for the parent.
#[test]
#[ignore = "child process of the access test"]
fn child_intruder() {
    let (router_tls, router_tcp, ns) = (env("ROUTER_TLS"), env("ROUTER_TCP"), env("NS"));
    let (certs, other) = (PathBuf::from(env("CERTS")), PathBuf::from(env("OTHER")));
    let (actors, shards) = (addrs("ACTOR_METRICS"), addrs("SHARD_METRICS"));
    let opened = |cfg: TransportConfig| match Transport::open(&cfg) {
        Ok(_) => "connected".to_string(),
        Err(e) => format!("refused: {e}"),
    };
    let no_cert = opened(client(&router_tls, &ns, None));
    let plain_tcp = opened(client(&router_tcp, &ns, None));
    let other_ca = opened(client(
        &router_tls,
        &ns,
        Some(ZenohTls::in_dir(&other, "actor")),
    ));

    // Junk on the topics an actor may not publish, with an actor's certificate.
    let bad_weights = "deadend_actor_bad_messages_total";
    let bad_priorities = "deadend_replay_bad_messages_total";
    let flood = |role: &str| -> (f64, f64, usize, bool) {
        let t = Transport::open(&client(
            &router_tls,
            &ns,
            Some(ZenohTls::in_dir(&certs, role)),
        ))
        .unwrap_or_else(|e| panic!("the {role} certificate was refused: {e}"));
        let w0 = counter(&actors, bad_weights, "topic=\"weights\"");
        let p0 = counter(&shards, bad_priorities, "topic=\"priorities\"");
        let mut samples = t.subscriber(Topic::Samples(0)).unwrap();
        let mut weights = t.publisher(Topic::Weights).unwrap();
        let mut priorities = t.publisher(Topic::Priorities(0)).unwrap();
        std::thread::sleep(Duration::from_secs(1));
        for _ in 0..50 {
            let _ = weights.send(b"junk weights");
            let _ = priorities.send(b"junk priorities");
            std::thread::sleep(Duration::from_millis(20));
        }
        let mut got = 0;
        let t0 = std::time::Instant::now();
        while t0.elapsed() < Duration::from_secs(3) {
            if samples
                .recv_timeout_with(Duration::from_millis(100), |_| ())
                .unwrap()
                .is_some()
            {
                got += 1;
            }
        }
        let pulled = t
            .query("checkpoints", "name/latest", Duration::from_secs(2))
            .ok()
            .flatten()
            .is_some();
        (
            counter(&actors, bad_weights, "topic=\"weights\"") - w0,
            counter(&shards, bad_priorities, "topic=\"priorities\"") - p0,
            got,
            pulled,
        )
    };
    let as_actor = flood("actor");
    let as_learner = flood("learner");
    let result = serde_json::json!({
        "no_cert": no_cert,
        "plain_tcp": plain_tcp,
        "other_ca": other_ca,
        "actor_cert": {
            "bad_weights_at_actors": as_actor.0,
            "bad_priorities_at_shard": as_actor.1,
            "sample_batches_received": as_actor.2,
            "checkpoint_pulled": as_actor.3,
        },
        "learner_cert": {
            "bad_weights_at_actors": as_learner.0,
            "bad_priorities_at_shard": as_learner.1,
            "sample_batches_received": as_learner.2,
        },
    });
    println!("RESULT {result}");
}

fn fleet_file(net: &TestNetwork, namespace: &str, certs: &Path) -> String {
    small_fleet_head(namespace, 100)
        + &format!(
            r#"
[evaluator]
instances = 6
interval_s = 0.5
[network]
router = "tls/{a0}:7447"
certificates = "{certs}"
[[network.hosts]]
name = "trainer"
address = "{a0}"
roles = ["router", "shards", "learner"]
[[network.hosts]]
name = "actors"
address = "{a1}"
actors = [0, 1]
roles = ["evaluator"]
"#,
            a0 = net.address(0),
            a1 = net.address(1),
            certs = certs.display(),
        )
}

#[test]
fn with_mutual_tls_only_the_fleets_roles_get_in_and_each_only_to_its_topics() {
    let Some(net) = network_or_skip(&["trainer", "actors", "intruder"]) else {
        return;
    };
    let dir = TestFolder::new(module_path!());
    let (certs_dir, other) = (dir.path().join("certs"), dir.path().join("other-ca"));
    certs(&certs_dir, &[]);
    certs(&other, &["actor"]);
    let namespace = format!("access-{}", std::process::id());
    let config = dir.path().join("fleet.toml");
    std::fs::write(&config, fleet_file(&net, &namespace, &certs_dir)).unwrap();
    let run = |h: &str| dir.path().join(h);
    let log = |h: &str| dir.path().join(format!("{h}.log"));
    let logs = || {
        let tail = |p: PathBuf| {
            let text = std::fs::read_to_string(&p).unwrap_or_default();
            let cut = text.len().saturating_sub(1500);
            let cut = (cut..text.len())
                .find(|&i| text.is_char_boundary(i))
                .unwrap_or(cut);
            format!("--- {}:\n{}", p.display(), &text[cut..])
        };
        let mut out: Vec<String> = ["trainer", "actors"].iter().map(|h| tail(log(h))).collect();
        for role in [
            "router",
            "shard-0",
            "shard-1",
            "learner",
            "actor-0",
            "evaluator",
        ] {
            for h in ["trainer", "actors"] {
                let p = run(h).join("logs").join(format!("{role}.log"));
                if p.exists() {
                    out.push(tail(p));
                }
            }
        }
        out.join("\n")
    };
    let mut trainer = net.start_fleet(0, &config, &run("trainer"), &log("trainer"));
    assert!(
        wait_for(Duration::from_secs(90), || run("trainer")
            .join("progress.jsonl")
            .exists()),
        "the trainer host did not come up\n{}",
        logs()
    );
    let mut actors = net.start_fleet(1, &config, &run("actors"), &log("actors"));
    assert!(
        wait_for(Duration::from_secs(120), || {
            let t = last_progress(&run("trainer"));
            field(&t, "stored") >= 2_000
                && field(&t, "updates") >= 100
                && field(&last_progress(&run("actors")), "actor_version_min") >= 1
        }),
        "the fleet did not train over mutual TLS: trainer {}, actors and evaluator {}\n{}",
        last_progress(&run("trainer")),
        last_progress(&run("actors")),
        logs()
    );

    // The evaluator pulls checkpoints from the learner through the router, as its
    // certificate allows.
    assert!(
        wait_for(Duration::from_secs(90), || field(
            &last_progress(&run("actors")),
            "evaluated"
        ) >= 1),
        "the evaluator scored no checkpoint pulled over mutual TLS\n{}",
        logs()
    );

    let out = Command::new("ip")
        .args(["netns", "exec", &net.hosts[2]])
        .arg(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            &format!(
                "{}::child_intruder",
                module_path!().split_once("::").unwrap().1
            ),
            "--nocapture",
        ])
        .env("ROUTER_TLS", format!("tls/{}:7447", net.address(0)))
        .env("ROUTER_TCP", format!("tcp/{}:7447", net.address(0)))
        .env("NS", &namespace)
        .env("CERTS", &certs_dir)
        .env("OTHER", &other)
        .env(
            "ACTOR_METRICS",
            support::metrics_addrs(&run("actors"), "actor-").join(","),
        )
        .env(
            "SHARD_METRICS",
            support::metrics_addrs(&run("trainer"), "shard-").join(","),
        )
        .output()
        .expect("the intruder");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("RESULT "))
        .unwrap_or_else(|| {
            panic!(
                "the intruder printed no result: {stdout}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    let r: serde_json::Value = serde_json::from_str(line).unwrap();
    eprintln!("intruder: {r:#}");
    for k in ["no_cert", "plain_tcp", "other_ca"] {
        assert!(
            r[k].as_str().is_some_and(|s| s.starts_with("refused")),
            "{k}: {}",
            r[k]
        );
    }
    let a = &r["actor_cert"];
    assert_eq!(a["bad_weights_at_actors"], 0.0, "{r}");
    assert_eq!(a["bad_priorities_at_shard"], 0.0, "{r}");
    assert_eq!(a["sample_batches_received"], 0, "{r}");
    assert_eq!(a["checkpoint_pulled"], false, "{r}");
    // The control: the learner's certificate may publish weights, and the actors see
    // (and refuse) the junk, so the zeros above are the router's doing.
    assert!(
        r["learner_cert"]["bad_weights_at_actors"].as_f64() > Some(0.0),
        "the control failed: the learner's junk weights did not reach the actors: {r}"
    );
    // Training went on.
    let updates = field(&last_progress(&run("trainer")), "updates");
    assert!(
        wait_for(Duration::from_secs(60), || field(
            &last_progress(&run("trainer")),
            "updates"
        ) >= updates + 50),
        "training stopped\n{}",
        logs()
    );
    for c in [&mut actors, &mut trainer] {
        stop(&mut c.0);
    }
    // No process of the fleet died on the way (zenoh's TLS link once crashed the router
    // and actors with SIGSEGV here: common/third_party/zenoh-link-tls/README.md).
    for h in ["trainer", "actors"] {
        let summary: serde_json::Value = std::fs::read_to_string(run(h).join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_else(|| panic!("no summary.json on the {h} host\n{}", logs()));
        let restarts: u64 = summary["restarts"]
            .as_object()
            .map(|m| m.values().filter_map(|v| v.as_u64()).sum())
            .unwrap_or(u64::MAX);
        assert!(
            restarts == 0 && summary["clean_shutdown"] == true,
            "a role died or did not stop cleanly on the {h} host: restarts {}, clean shutdown {}\n{}",
            summary["restarts"],
            summary["clean_shutdown"],
            logs()
        );
    }
    drop(net);
}
