//! `deadend-fleet` itself killed with SIGKILL (issue 15, "Faults"): it cannot stop its
//! children, so the kernel does (each is started with PR_SET_PDEATHSIG = SIGTERM): within
//! a bounded time no process of the run is left, and the same command started again
//! resumes the run (the learner from its newest checkpoint, the progress log appended).

use deadend_common::testkit::wait_until;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().parent().unwrap().to_path_buf()
}

/// Pids of processes whose command line mentions `needle`.
fn processes_mentioning(needle: &str) -> Vec<i32> {
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| {
            let pid: i32 = e.file_name().to_str()?.parse().ok()?;
            let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
            String::from_utf8_lossy(&cmd)
                .contains(needle)
                .then_some(pid)
        })
        .collect()
}

fn progress_lines(run: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(run.join("progress.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

fn start(config: &Path, run: &Path, log: &Path) -> std::process::Child {
    Command::new(bin_dir().join("deadend-fleet"))
        .arg("--config")
        .arg(config)
        .arg("--run-dir")
        .arg(run)
        .arg("--bin-dir")
        .arg(bin_dir())
        .arg("--no-progress")
        .stdout(Stdio::from(std::fs::File::create(log).unwrap()))
        .stderr(Stdio::from(
            std::fs::File::create(log.with_extension("err")).unwrap(),
        ))
        .spawn()
        .expect("deadend-fleet")
}

#[test]
fn a_fleet_killed_with_sigkill_leaves_no_process_and_resumes_when_started_again() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let config = dir.path().join("fleet.toml");
    std::fs::write(
        &config,
        format!(
            r#"
namespace = "kill-{}"
progress_interval_s = 0.5
[budget]
seconds = 120.0
[shards]
count = 1
capacity = 20_000
min_size = 1_000
checkpoint_interval_s = 0.0
[actors]
count = 1
envs = 4
warmup_steps = 400
record_every = 0
[actors.pool]
size = 8
[learner]
device = "cpu"
checkpoint_every = 100
checkpoint_every_s = 0.0
[evaluator]
enabled = false
"#,
            std::process::id()
        ),
    )
    .unwrap();
    let needle = run.to_string_lossy().into_owned();
    let mut fleet = start(&config, &run, &dir.path().join("first.log"));
    let learner_dir = run.join("learner");
    let has_checkpoint = || {
        std::fs::read_dir(&learner_dir).is_ok_and(|d| {
            d.flatten()
                .any(|e| e.file_name().to_string_lossy().starts_with("step-"))
        })
    };
    assert!(
        wait_until(
            Duration::from_secs(90),
            Duration::from_millis(200),
            has_checkpoint
        ),
        "no learner checkpoint within 90 s"
    );
    let children = processes_mentioning(&needle);
    assert!(
        children.len() >= 3,
        "shard, learner and actor run: {children:?}"
    );
    let before = progress_lines(&run).len();
    // SAFETY: kill(2) on the child this test started.
    unsafe { libc::kill(fleet.id() as i32, libc::SIGKILL) };
    let _ = fleet.wait();
    let t1 = Instant::now();
    let gone = || processes_mentioning(&needle).is_empty();
    wait_until(Duration::from_secs(60), Duration::from_millis(100), gone);
    let left = processes_mentioning(&needle);
    let secs = t1.elapsed().as_secs_f64();
    eprintln!("children of the killed fleet gone after {secs:.1} s");
    assert!(left.is_empty(), "orphans after 60 s: {left:?}");

    // The same command resumes: the learner from its newest checkpoint, the progress
    // log appended to.
    let mut again = start(&config, &run, &dir.path().join("second.log"));
    let resumed = || {
        std::fs::read_to_string(run.join("logs/learner.log")).is_ok_and(|l| l.contains("resumed"))
    };
    wait_until(Duration::from_secs(90), Duration::from_millis(200), || {
        resumed() && progress_lines(&run).len() > before + 2
    });
    // SAFETY: as above; SIGTERM lets it stop its children itself.
    unsafe { libc::kill(again.id() as i32, libc::SIGTERM) };
    let status = again.wait().unwrap();
    assert!(resumed(), "the learner did not resume from its checkpoint");
    assert!(
        progress_lines(&run).len() > before + 2,
        "progress.jsonl was not appended to"
    );
    assert!(
        status.success(),
        "the resumed fleet did not stop cleanly: {status}"
    );
    assert!(wait_until(
        Duration::from_secs(60),
        Duration::from_millis(100),
        gone
    ));
}
