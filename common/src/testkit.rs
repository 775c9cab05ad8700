//! What tests and benches of every crate share (feature `testkit`, a dev-dependency
//! feature, so it never reaches a release binary): loopback endpoints on free ports,
//! namespaces no other test run uses, role binaries started and awaited through their
//! ready line, a transition record, a small deterministic policy, and [`wait_until`].

use crate::policy::{Dense, PolicyWeights};
use crate::wire::TransitionRecord;
use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStdout, Command, Stdio};

/// A TCP port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free loopback port")
        .port()
}

/// A zenoh endpoint on loopback at a free port, `tcp/127.0.0.1:PORT`.
pub fn free_endpoint() -> String {
    format!("tcp/127.0.0.1:{}", free_port())
}

/// One side of a two-session zenoh test: listening on `endpoint`, or connecting to it.
pub fn zenoh_side(listen: bool, endpoint: &str) -> crate::config::transport::ZenohConfig {
    let here = vec![endpoint.to_owned()];
    let (listen, connect) = if listen {
        (here, vec![])
    } else {
        (vec![], here)
    };
    crate::config::transport::ZenohConfig {
        listen,
        connect,
        ..Default::default()
    }
}

/// Polls `done` every `every` until it holds or `timeout` has passed, and says whether
/// it held: the one way a test waits for an event (never a fixed sleep), with its bound
/// in time so that a test stops by itself.
pub fn wait_until(
    timeout: std::time::Duration,
    every: std::time::Duration,
    mut done: impl FnMut() -> bool,
) -> bool {
    let deadline = std::time::Instant::now() + timeout;
    loop {
        if done() {
            return true;
        }
        if std::time::Instant::now() >= deadline {
            return false;
        }
        std::thread::sleep(every);
    }
}

/// Env i's action at step t of a scripted rollout, (((7t + 3i) mod 11)/5 − 1,
/// ((5t + i) mod 9)/4 − 1) computed in f32, as N rows of (v̂, δ̂): bounded, varied, and
/// the same as the Python package's tests compute it (common/python/tests/test_env.py).
pub fn scripted_actions(t: u32, n: usize) -> Vec<[f32; 2]> {
    (0..n as u32)
        .map(|i| {
            [
                ((7 * t + 3 * i) % 11) as f32 / 5.0 - 1.0,
                ((5 * t + i) % 9) as f32 / 4.0 - 1.0,
            ]
        })
        .collect()
}

/// A topic namespace unique to this process and moment, so concurrent test runs on one
/// host never hear each other.
pub fn unique_namespace(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("test-{tag}-{}-{nanos}", std::process::id())
}

/// A small actor network for the 45-D observation, `obs → hidden… → 2 + 2`, with
/// weights from a fixed pattern (`mix` varies it) scaled by `scale` (the log σ head by a
/// quarter of it): deterministic, finite, and far from the zero network.
pub fn small_policy(
    incarnation: u64,
    version: u64,
    hidden: &[usize],
    mix: usize,
    scale: f32,
) -> PolicyWeights {
    let dense = |i: usize, o: usize, s: f32| Dense {
        inputs: i,
        outputs: o,
        weight: (0..i * o)
            .map(|k| ((k * mix % 97) as f32 / 97.0 - 0.5) * s)
            .collect(),
        bias: (0..o).map(|k| k as f32 * 0.01).collect(),
    };
    let obs = crate::sim::observation::PAPER_DIM;
    let mut layers = Vec::new();
    let mut width = obs;
    for &h in hidden {
        layers.push(dense(width, h, scale));
        width = h;
    }
    PolicyWeights {
        incarnation,
        version,
        obs_dim: obs,
        act_dim: 2,
        hidden: layers,
        mean: dense(width, 2, scale),
        log_std: dense(width, 2, scale / 4.0),
    }
}

/// A role binary a test started: killed (if still running) when dropped.
pub struct RoleProcess<R> {
    pub child: Child,
    /// Its ready line.
    pub ready: R,
    /// The rest of its stdout (its `stopped` line comes here), unless drained.
    pub stdout: Option<BufReader<ChildStdout>>,
}

/// Starts `cmd` (stdout piped; `RUST_LOG=warn` unless the test set it) and waits for
/// its ready line. Panics with the reason when the process ends first.
pub fn spawn_role<R: serde::de::DeserializeOwned>(cmd: &mut Command) -> RoleProcess<R> {
    if !cmd.get_envs().any(|(k, _)| k == "RUST_LOG") {
        cmd.env("RUST_LOG", "warn");
    }
    let mut child = cmd
        .stdout(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {:?}: {e}", cmd.get_program()));
    let mut out = BufReader::new(child.stdout.take().expect("piped stdout"));
    let ready: R = crate::net::lifecycle::await_ready(&mut out)
        .unwrap_or_else(|e| panic!("{:?}: no ready line: {e}", cmd.get_program()));
    RoleProcess {
        child,
        ready,
        stdout: Some(out),
    }
}

impl<R> RoleProcess<R> {
    /// Reads the rest of stdout on a thread, so that a process that prints more never
    /// blocks on a full pipe.
    pub fn drain_stdout(mut self) -> Self {
        if let Some(out) = self.stdout.take() {
            std::thread::spawn(move || for _ in out.lines() {});
        }
        self
    }
}

impl<R> Drop for RoleProcess<R> {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// A valid transition numbered `i` ([`record_index`] reads `i` back): episode `i / 50`,
/// step `i mod 50`, observation values that vary with `i` and the index within a few
/// units of 0 (inside the range a shard accepts for any `i`), next observation 0.5
/// above, action (0.5, −0.25), reward −1, actor 0, nothing terminal.
pub fn record(i: u32) -> TransitionRecord {
    let mut r = TransitionRecord::zeroed();
    r.episode_id = (i / 50) as u64;
    r.step = i % 50;
    r.obs = std::array::from_fn(|k| (i % 1000) as f32 * 0.001 + k as f32 * 0.01);
    r.next_obs = std::array::from_fn(|k| r.obs[k] + 0.5);
    r.action = [0.5, -0.25];
    r.reward = -1.0;
    r
}

/// The `i` a [`record`] was made with.
pub fn record_index(r: &TransitionRecord) -> u32 {
    r.episode_id as u32 * 50 + r.step
}

/// A disk that fills up: a tmpfs of `kib` KiB mounted on the folder `at` (which the test
/// made), unmounted on drop. `None`, after saying why, where mounting needs root and this
/// is not it; under `CI=true`, where the tests must run, a panic instead.
pub struct SmallDisk {
    at: std::path::PathBuf,
}

impl SmallDisk {
    pub fn mount(at: &std::path::Path, kib: u64) -> Option<Self> {
        let status = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={kib}k"), "tmpfs"])
            .arg(at)
            .stderr(Stdio::null())
            .status();
        if status.is_ok_and(|s| s.success()) {
            return Some(Self {
                at: at.to_path_buf(),
            });
        }
        let msg = "skipped: mounting a small tmpfs (a disk that fills up) needs root";
        assert!(
            std::env::var("CI").is_err(),
            "CI=true, so this must run: {msg}"
        );
        eprintln!("{msg}");
        None
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.at).status();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixtures_are_usable() {
        let w = small_policy(1, 7, &[16, 8], 7919, 0.3);
        w.validate().unwrap();
        assert_eq!((w.version, w.hidden.len(), w.hidden[1].inputs), (7, 2, 16));
        assert_ne!(
            unique_namespace("a"),
            unique_namespace("a").replace('-', "_")
        );
        assert!(free_endpoint().starts_with("tcp/127.0.0.1:"));
        for i in [0, 123, 4_000_000] {
            let r = record(i);
            assert_eq!(record_index(&r), i);
            assert!(r.validate().is_ok(), "record({i}) is one a shard stores");
        }
        assert_ne!(record(1).obs, record(2).obs);
    }
}
