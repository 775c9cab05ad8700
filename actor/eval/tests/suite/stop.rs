//! The evaluator role stops within 2 s of SIGTERM, also in the middle of its work: it is
//! told to stop while it scores a checkpoint, gives that score up, and exits cleanly
//! with its `stopped` line.

use deadend_common::net::lifecycle::EvaluatorReady;
use deadend_common::testkit::{spawn_role, wait_until};
use std::io::BufRead;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

#[test]
fn the_evaluator_stops_within_2_s_of_sigterm_while_it_scores() {
    let pretrained = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/pretrained");
    let learner = tempfile::tempdir().unwrap();
    copy_dir(&pretrained, &learner.path().join("step-000000001"));
    let out = tempfile::tempdir().unwrap();
    // 360 instances on one thread, on the ideal robot and under the robot profile:
    // about 8 s of scoring here, so the signal lands in it.
    let settings = out.path().join("watch.toml");
    let profile = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/conditions/robot.toml"),
    )
    .unwrap();
    std::fs::write(
        &settings,
        format!("validation_instances = 360\nthreads = 1\ninterval_s = 0.1\n[robot]\n{profile}"),
    )
    .unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_deadend-eval"));
    cmd.arg("watch")
        .arg(learner.path())
        .arg("--out")
        .arg(out.path())
        .arg("--config")
        .arg(&settings);
    let mut eval = spawn_role::<EvaluatorReady>(&mut cmd);
    assert_eq!(eval.ready.instances, 360);
    // The first look comes at once; a moment later the scoring is under way.
    std::thread::sleep(Duration::from_millis(1500));
    assert!(eval.child.try_wait().unwrap().is_none(), "still scoring");
    let sent = Instant::now();
    let kill = Command::new("kill")
        .args(["-TERM", &eval.child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let mut status = None;
    let exited = wait_until(Duration::from_secs(10), Duration::from_millis(10), || {
        status = eval.child.try_wait().unwrap();
        status.is_some()
    });
    let took = sent.elapsed();
    assert!(exited, "no exit within 10 s of SIGTERM");
    eprintln!(
        "the evaluator exited {:.2} s after SIGTERM",
        took.as_secs_f64()
    );
    assert!(took < Duration::from_secs(2), "took {took:?}");
    assert!(status.unwrap().success(), "{status:?}");
    // It gave that score up: nothing recorded, and its stopped line says so.
    assert!(
        !out.path().join("history.jsonl").exists(),
        "scored after all"
    );
    let stdout = eval.stdout.take().unwrap();
    let rest: Vec<String> = stdout.lines().map_while(Result::ok).collect();
    let stopped = rest
        .iter()
        .find(|l| l.contains("stopped"))
        .expect("a stopped line");
    assert!(stopped.contains("\"evaluated\":0"), "{stopped}");
}
