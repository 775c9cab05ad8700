//! A fleet across three hosts, each a Linux network namespace joined to the others by a
//! bridge (issue 14): `trainer` runs the zenoh router, both replay shards and the
//! learner; `actors` runs two actors; `eval` runs the evaluator, which pulls each new
//! checkpoint from the learner through the router. Every process is started the way a
//! user would start it, `deadend-fleet --host NAME` inside its host, and every address
//! is one of the namespaces' (10.231.X.0/24) or loopback.
//!
//! Asserted: transitions cross (the shards store them), weights come back to the actors
//! with rising versions, the evaluator scores a pulled checkpoint, and the actor host,
//! killed with SIGKILL, rejoins when started again: its actors act with the learner's
//! weights again and the shards store more. The test tears its namespaces down itself.
//!
//! Needs root and iproute2; it skips with a message otherwise, and fails instead of
//! skipping when `CI=true`.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// target/debug (or release): where `cargo test --workspace` put the binaries.
fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap().to_path_buf();
    for b in [
        "deadend-fleet",
        "deadend-router",
        "deadend-replay",
        "deadend-learner",
        "deadend-actor",
        "deadend-eval",
    ] {
        assert!(
            dir.join(b).exists(),
            "{} missing: run the whole workspace's tests (cargo test --workspace builds every binary)",
            dir.join(b).display()
        );
    }
    dir
}

fn sh(args: &[&str]) -> Result<(), String> {
    let out = Command::new(args[0])
        .args(&args[1..])
        .output()
        .map_err(|e| format!("{}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "{} failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// Three hosts and a switch, as network namespaces; removed on drop.
struct TestNetwork {
    tag: String,
    subnet: u32,
    hosts: Vec<String>,
}

impl TestNetwork {
    const HOSTS: [&'static str; 3] = ["trainer", "actors", "eval"];

    fn create() -> Result<Self, String> {
        let pid = std::process::id();
        let tag = format!("dd{}", pid % 100_000);
        let net = Self {
            subnet: 10 + pid % 240,
            hosts: Self::HOSTS.iter().map(|h| format!("{tag}-{h}")).collect(),
            tag,
        };
        let sw = format!("{}-sw", net.tag);
        sh(&["ip", "netns", "add", &sw])?;
        sh(&["ip", "-n", &sw, "link", "add", "br0", "type", "bridge"])?;
        sh(&["ip", "-n", &sw, "link", "set", "br0", "up"])?;
        for (i, ns) in net.hosts.iter().enumerate() {
            sh(&["ip", "netns", "add", ns])?;
            // Both ends are created inside the switch's namespace (no interface ever
            // appears in the machine's own), then one end moves into the host.
            let (host_end, sw_end) = (format!("{}h{i}", net.tag), format!("{}s{i}", net.tag));
            sh(&[
                "ip", "-n", &sw, "link", "add", &host_end, "type", "veth", "peer", "name", &sw_end,
            ])?;
            sh(&["ip", "-n", &sw, "link", "set", &host_end, "netns", ns])?;
            sh(&["ip", "-n", &sw, "link", "set", &sw_end, "master", "br0"])?;
            sh(&["ip", "-n", &sw, "link", "set", &sw_end, "up"])?;
            sh(&["ip", "-n", ns, "link", "set", "lo", "up"])?;
            sh(&["ip", "-n", ns, "link", "set", &host_end, "name", "eth0"])?;
            let addr = format!("{}/24", net.address(i));
            sh(&["ip", "-n", ns, "addr", "add", &addr, "dev", "eth0"])?;
            sh(&["ip", "-n", ns, "link", "set", "eth0", "up"])?;
        }
        Ok(net)
    }

    /// The address of host `i` (0: trainer, 1: actors, 2: eval).
    fn address(&self, i: usize) -> String {
        format!("10.231.{}.{}", self.subnet, i + 1)
    }

    /// `deadend-fleet --host NAME` inside host `i`, in its own process group.
    fn start_fleet(&self, i: usize, config: &Path, run_dir: &Path, log: &Path) -> Child {
        use std::os::unix::process::CommandExt;
        let bins = bin_dir();
        let log = std::fs::File::create(log).unwrap();
        Command::new("ip")
            .args(["netns", "exec", &self.hosts[i]])
            .arg(bins.join("deadend-fleet"))
            .arg("--config")
            .arg(config)
            .args(["--host", Self::HOSTS[i], "--no-progress"])
            .arg("--run-dir")
            .arg(run_dir)
            .arg("--bin-dir")
            .arg(&bins)
            .stdout(Stdio::from(log.try_clone().unwrap()))
            .stderr(Stdio::from(log))
            .process_group(0)
            .spawn()
            .expect("ip netns exec deadend-fleet")
    }
}

impl Drop for TestNetwork {
    fn drop(&mut self) {
        // Deleting a namespace removes its interfaces, and the veth peers with them.
        for ns in self.hosts.iter().chain([&format!("{}-sw", self.tag)]) {
            let _ = sh(&["ip", "netns", "delete", ns]);
        }
    }
}

/// The newest line of a run folder's progress.jsonl.
fn last_progress(run_dir: &Path) -> serde_json::Value {
    std::fs::read_to_string(run_dir.join("progress.jsonl"))
        .ok()
        .and_then(|t| t.lines().last().map(str::to_string))
        .and_then(|l| serde_json::from_str(&l).ok())
        .unwrap_or(serde_json::Value::Null)
}

fn field(v: &serde_json::Value, k: &str) -> u64 {
    v[k].as_u64().unwrap_or(0)
}

/// Waits up to `limit` for `ok`; returns whether it held.
fn wait_for(limit: Duration, mut ok: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if ok() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(250));
    }
    ok()
}

fn kill_group(child: &mut Child, signal: libc::c_int) {
    // SAFETY: kill(2) on the process group this test started.
    unsafe { libc::kill(-(child.id() as libc::pid_t), signal) };
}

fn stop(child: &mut Child) {
    kill_group(child, libc::SIGTERM);
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(60) {
        if child.try_wait().ok().flatten().is_some() {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    kill_group(child, libc::SIGKILL);
    let _ = child.wait();
}

fn fleet_file(net: &TestNetwork, namespace: &str) -> String {
    format!(
        r#"
namespace = "{namespace}"
progress_interval_s = 0.5
[budget]
seconds = 300.0
[shards]
capacity = 50_000
min_size = 1_000
checkpoint_interval_s = 0.0
[actors]
count = 2
envs = 4
warmup_steps = 400
record_every = 0
[actors.pool]
size = 8
[learner]
device = "cpu"
checkpoint_every = 200
checkpoint_every_s = 0.0
[evaluator]
instances = 6
interval_s = 0.5
[network]
router = "tcp/{a0}:7447"
[[network.hosts]]
name = "trainer"
address = "{a0}"
roles = ["router", "shards", "learner"]
[[network.hosts]]
name = "actors"
address = "{a1}"
actors = [0, 1]
[[network.hosts]]
name = "eval"
address = "{a2}"
roles = ["evaluator"]
"#,
        a0 = net.address(0),
        a1 = net.address(1),
        a2 = net.address(2),
    )
}

#[test]
fn a_fleet_across_three_hosts_trains_over_zenoh_and_an_actor_host_rejoins() {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    let net = match (root, TestNetwork::create()) {
        (true, Ok(n)) => n,
        (root, r) => {
            let why = match r {
                Err(e) => e,
                Ok(_) => String::new(),
            };
            let msg =
                format!("skipped: network namespaces need root and iproute2 (root: {root}; {why})");
            assert!(!ci, "CI=true, so this must run: {msg}");
            eprintln!("{msg}");
            return;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("fleet.toml");
    std::fs::write(
        &config,
        fleet_file(&net, &format!("hosts-{}", std::process::id())),
    )
    .unwrap();
    let run = |h: &str| dir.path().join(h);
    let log = |h: &str, k: u32| dir.path().join(format!("{h}-{k}.log"));
    let logs = || {
        ["trainer", "actors", "eval"]
            .iter()
            .map(|h| {
                let text = std::fs::read_to_string(log(h, 0)).unwrap_or_default();
                format!("--- {h}:\n{}", &text[text.len().saturating_sub(3000)..])
            })
            .collect::<Vec<_>>()
            .join("\n")
    };

    let mut trainer = net.start_fleet(0, &config, &run("trainer"), &log("trainer", 0));
    // The trainer's fleet writes progress once the router, shards and learner are up.
    assert!(
        wait_for(Duration::from_secs(90), || run("trainer")
            .join("progress.jsonl")
            .exists()),
        "the trainer host did not come up\n{}",
        logs()
    );
    let mut actors = net.start_fleet(1, &config, &run("actors"), &log("actors", 0));
    let mut eval = net.start_fleet(2, &config, &run("eval"), &log("eval", 0));

    // Transitions cross to the shards, and the learner trains on them.
    assert!(
        wait_for(Duration::from_secs(90), || {
            let p = last_progress(&run("trainer"));
            field(&p, "stored") >= 2_000 && field(&p, "updates") >= 100
        }),
        "no transitions stored or no updates on the trainer\n{}",
        logs()
    );
    // Weights come back to the actors, with rising versions.
    let mut first_version = 0;
    assert!(
        wait_for(Duration::from_secs(60), || {
            first_version = field(&last_progress(&run("actors")), "actor_version_min");
            first_version >= 1
        }),
        "the actors never received weights\n{}",
        logs()
    );
    assert!(
        wait_for(Duration::from_secs(60), || field(
            &last_progress(&run("actors")),
            "actor_version_min"
        ) > first_version),
        "the actors' policy version did not rise past {first_version}\n{}",
        logs()
    );
    // The evaluator pulled a checkpoint from the learner and scored it.
    assert!(
        wait_for(Duration::from_secs(60), || field(
            &last_progress(&run("eval")),
            "evaluated"
        ) >= 1),
        "the evaluator scored no pulled checkpoint\n{}",
        logs()
    );
    let history = std::fs::read_to_string(run("eval").join("eval/history.jsonl")).unwrap();
    assert!(history.contains("learner-pulled"), "{history}");

    // The actor host dies the hard way, comes back, and rejoins.
    kill_group(&mut actors, libc::SIGKILL);
    let _ = actors.wait();
    let stored_before = field(&last_progress(&run("trainer")), "stored");
    let mut actors = net.start_fleet(1, &config, &run("actors"), &log("actors", 1));
    let version_now = field(&last_progress(&run("trainer")), "policy_version");
    assert!(
        wait_for(Duration::from_secs(90), || {
            let a = last_progress(&run("actors"));
            let t = last_progress(&run("trainer"));
            // The restarted fleet appends to progress.jsonl: a line with a version
            // the learner reached after the kill means its actors have new weights.
            field(&a, "actor_version_min") > version_now
                && field(&t, "stored") > stored_before + 2_000
        }),
        "the restarted actor host did not rejoin (versions after {version_now}, stored \
         after {stored_before})\n{}",
        logs()
    );

    let (t, a, e) = (
        last_progress(&run("trainer")),
        last_progress(&run("actors")),
        last_progress(&run("eval")),
    );
    eprintln!(
        "trainer: {} stored, {} updates, version {}; actors (after the rejoin): {} env \
         steps, versions {}..{}; evaluator: {} checkpoints scored",
        field(&t, "stored"),
        field(&t, "updates"),
        field(&t, "policy_version"),
        field(&a, "env_steps"),
        field(&a, "actor_version_min"),
        field(&a, "actor_version_max"),
        field(&e, "evaluated")
    );
    for c in [&mut actors, &mut eval, &mut trainer] {
        stop(c);
    }
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(run("trainer").join("summary.json")).expect("trainer summary"),
    )
    .unwrap();
    assert!(
        summary["clean_shutdown"].as_bool().unwrap_or(false),
        "{summary}"
    );
    // Over zenoh the actors follow the shards' acknowledgements: what the shards lose
    // on the way stays under 5 % of what reaches them.
    let (mut batches, mut dropped) = (0, 0);
    for i in 0..2 {
        let text =
            std::fs::read_to_string(run("trainer").join(format!("logs/shard-{i}.log"))).unwrap();
        let s: deadend_common::net::lifecycle::ShardStopped =
            deadend_common::net::lifecycle::stopped_in(&text).expect("shard stopped line");
        batches += s.batches;
        dropped += s.dropped_batches;
    }
    eprintln!("shards: {batches} batches in, {dropped} lost on the way");
    assert!(batches > 0);
    assert!(
        dropped * 20 <= batches + dropped,
        "{dropped} of {} batches lost",
        batches + dropped
    );
    drop(net);
}
