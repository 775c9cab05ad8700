//! Hosts as Linux network namespaces joined by a bridge, for the tests of fleets across
//! hosts (`hosts.rs`, `access.rs`), and the helpers they share. Only the namespaces'
//! own addresses (10.231.S.0/24) and loopback are used; the namespaces are removed on
//! drop.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// target/debug (or release): where `cargo test --workspace` put the binaries.
pub fn bin_dir() -> PathBuf {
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

pub fn sh(args: &[&str]) -> Result<(), String> {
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
pub struct TestNetwork {
    tag: String,
    subnet: u32,
    names: Vec<String>,
    /// The namespaces, one per host name.
    pub hosts: Vec<String>,
}

impl TestNetwork {
    /// One namespace per name (host `i` at 10.231.S.(i+1)), all on one bridge.
    pub fn create(names: &[&str]) -> Result<Self, String> {
        let pid = std::process::id();
        let tag = format!("dd{}", pid % 100_000);
        let net = Self {
            subnet: 10 + pid % 240,
            names: names.iter().map(|h| h.to_string()).collect(),
            hosts: names.iter().map(|h| format!("{tag}-{h}")).collect(),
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

    /// Pulls host `i`'s cable out of the switch (`up` false) or plugs it back in: its
    /// processes keep running, but nothing reaches it or leaves it meanwhile.
    pub fn set_link(&self, i: usize, up: bool) -> Result<(), String> {
        let (sw, port) = (format!("{}-sw", self.tag), format!("{}s{i}", self.tag));
        let state = if up { "up" } else { "down" };
        sh(&["ip", "-n", &sw, "link", "set", &port, state])
    }

    /// The address of host `i`.
    pub fn address(&self, i: usize) -> String {
        format!("10.231.{}.{}", self.subnet, i + 1)
    }

    /// `deadend-fleet --host NAME` inside host `i`, in its own process group.
    pub fn start_fleet(&self, i: usize, config: &Path, run_dir: &Path, log: &Path) -> HostFleet {
        use std::os::unix::process::CommandExt;
        let bins = bin_dir();
        let log = std::fs::File::create(log).unwrap();
        let child = Command::new("ip")
            .args(["netns", "exec", &self.hosts[i]])
            .arg(bins.join("deadend-fleet"))
            .arg("--config")
            .arg(config)
            .args(["--host", &self.names[i], "--no-progress"])
            .arg("--run-dir")
            .arg(run_dir)
            .arg("--bin-dir")
            .arg(&bins)
            .stdout(Stdio::from(log.try_clone().unwrap()))
            .stderr(Stdio::from(log))
            .process_group(0)
            .spawn()
            .expect("ip netns exec deadend-fleet");
        HostFleet(child)
    }
}

/// A host's `deadend-fleet`, stopped (SIGTERM, then SIGKILL) when dropped: a failed
/// assertion leaves no fleet running in a namespace that is about to go.
pub struct HostFleet(pub Child);

impl Drop for HostFleet {
    fn drop(&mut self) {
        if self.0.try_wait().ok().flatten().is_none() {
            stop(&mut self.0);
        }
    }
}

/// A test's folder under the target directory, deleted when the test passes and kept
/// when it fails (the path is printed), so the fleet's logs outlive the panic.
pub struct TestFolder(Option<tempfile::TempDir>);

impl TestFolder {
    pub fn new(prefix: &str) -> Self {
        let dir = tempfile::Builder::new()
            .prefix(prefix)
            .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
            .unwrap();
        Self(Some(dir))
    }

    pub fn path(&self) -> &Path {
        self.0.as_ref().unwrap().path()
    }
}

impl Drop for TestFolder {
    fn drop(&mut self) {
        if std::thread::panicking() {
            let kept = self.0.take().unwrap().keep();
            eprintln!("the test failed: its folder is kept at {}", kept.display());
        }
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

/// The start of a small fleet file shared by the multi-host tests: two shards of 50,000,
/// two actors of 4 envs on 8 instances, a CPU learner checkpointing every
/// `checkpoint_every` updates. The caller adds `[evaluator]` and `[network]`.
pub fn small_fleet_head(namespace: &str, checkpoint_every: u64) -> String {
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
checkpoint_every = {checkpoint_every}
checkpoint_every_s = 0.0
"#
    )
}

/// The newest line of a run folder's progress.jsonl.
pub fn last_progress(run_dir: &Path) -> serde_json::Value {
    std::fs::read_to_string(run_dir.join("progress.jsonl"))
        .ok()
        .and_then(|t| t.lines().last().map(str::to_string))
        .and_then(|l| serde_json::from_str(&l).ok())
        .unwrap_or(serde_json::Value::Null)
}

pub fn field(v: &serde_json::Value, k: &str) -> u64 {
    v[k].as_u64().unwrap_or(0)
}

/// Waits up to `limit` for `ok`; returns whether it held.
pub fn wait_for(limit: Duration, mut ok: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while t0.elapsed() < limit {
        if ok() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(250));
    }
    ok()
}

pub fn kill_group(child: &mut Child, signal: libc::c_int) {
    // SAFETY: kill(2) on the process group this test started.
    unsafe { libc::kill(-(child.id() as libc::pid_t), signal) };
}

pub fn stop(child: &mut Child) {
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

/// The network, or `None` after saying why it cannot be built here (no root, no
/// iproute2); under `CI=true` that is a failure instead, as the test must run there.
pub fn network_or_skip(names: &[&str]) -> Option<TestNetwork> {
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    let why = if root {
        match TestNetwork::create(names) {
            Ok(n) => return Some(n),
            Err(e) => e,
        }
    } else {
        "not root".to_string()
    };
    let msg = format!("skipped: network namespaces need root and iproute2 ({why})");
    assert!(!ci, "CI=true, so this must run: {msg}");
    eprintln!("{msg}");
    None
}
