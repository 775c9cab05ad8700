//! A fleet across three hosts, each a Linux network namespace joined to the others by a
//! bridge (issue 14): `trainer` runs the zenoh router, both replay shards and the
//! learner; `actors` runs two actors; `eval` runs the evaluator, which pulls each new
//! checkpoint from the learner through the router. Every process is started the way a
//! user would start it, `deadend-fleet --host NAME` inside its host, and every address
//! is one of the namespaces' (10.231.X.0/24) or loopback.
//!
//! Asserted: transitions cross (the shards store them), weights come back to the actors
//! with rising versions, the evaluator scores a pulled checkpoint and its score reaches
//! the learner's own checkpoint (issue 39, remote scores), and the actor host,
//! killed with SIGKILL, rejoins when started again: its actors act with the learner's
//! weights again and the shards store more. Then two network faults (issue 39): the
//! actor host's link goes down for 20 s and comes back, and the router is killed with
//! SIGKILL (its host's fleet starts it again on the same endpoint); after each the
//! actors reconnect on their own, weights reach them again and the shards store more.
//! The test tears its namespaces down itself.
//!
//! Needs root and iproute2; it skips with a message otherwise, and fails instead of
//! skipping when `CI=true`.

use std::time::Duration;

use crate::netns::*;

fn fleet_file(net: &TestNetwork, namespace: &str) -> String {
    small_fleet_head(namespace, 200)
        + &format!(
            r#"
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
    let Some(net) = network_or_skip(&["trainer", "actors", "eval"]) else {
        return;
    };
    let dir = TestFolder::new(module_path!());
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
    // Its score came home: the learner wrote it into its own checkpoint, on the run's
    // slice, so the trainer host's `best` sees it.
    let home_scored = || {
        use deadend_common::net::checkpoint_store::{eval_score, list, read_meta};
        list(&run("trainer").join("learner"))
            .unwrap_or_default()
            .iter()
            .any(|c| {
                eval_score(c).ok().flatten().is_some()
                    && read_meta(c).is_ok_and(|m| m["eval_slice"]["validation_seed"].is_u64())
            })
    };
    assert!(
        wait_for(Duration::from_secs(30), home_scored),
        "no remote score reached the learner's checkpoints\n{}",
        logs()
    );

    // The actor host dies the hard way, comes back, and rejoins.
    kill_group(&mut actors.0, libc::SIGKILL);
    let _ = actors.0.wait();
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

    // A partition: the actor host's cable out for 20 s (the fault itself, not a wait for
    // an event), then back; the actors find the router again by themselves.
    let rejoined = |what: &str, logs: &dyn Fn() -> String| {
        let version = field(&last_progress(&run("trainer")), "policy_version");
        let stored = field(&last_progress(&run("trainer")), "stored");
        assert!(
            wait_for(Duration::from_secs(90), || {
                field(&last_progress(&run("actors")), "actor_version_min") > version
                    && field(&last_progress(&run("trainer")), "stored") > stored + 2_000
            }),
            "after {what}, the actors did not get weights past {version} or the shards \
             stored no more than {stored}\n{}",
            logs()
        );
        eprintln!(
            "after {what}: weights past version {version} reached the actors, stored past {stored}"
        );
    };
    // Seconds the actors were cut off from a shard, for the losses' bound below.
    let mut faults_s = 0.0;
    let fault = std::time::Instant::now();
    net.set_link(1, false).unwrap();
    std::thread::sleep(Duration::from_secs(20));
    net.set_link(1, true).unwrap();
    rejoined("a 20 s partition of the actor host", &logs);
    faults_s += fault.elapsed().as_secs_f64();
    // The router killed: the trainer's fleet restarts it; every session reconnects.
    let router = |pids: &mut Vec<i32>| {
        *pids = crate::support::role_pids(&run("trainer"), "router");
        !pids.is_empty()
    };
    let mut before = Vec::new();
    assert!(router(&mut before), "no router process\n{}", logs());
    let fault = std::time::Instant::now();
    // SAFETY: kill(2) on the router's pid, read from /proc a moment ago.
    assert_eq!(unsafe { libc::kill(before[0], libc::SIGKILL) }, 0);
    let mut after = Vec::new();
    assert!(
        wait_for(Duration::from_secs(60), || router(&mut after)
            && after != before),
        "the router was not started again\n{}",
        logs()
    );
    rejoined("the router's kill -9 and restart", &logs);
    faults_s += fault.elapsed().as_secs_f64();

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
        stop(&mut c.0);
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
    // on the way stays under 5 % of what reaches them, but for the faults: cut off, an
    // actor has at most `ack_window` (4) batches in flight and then sends one a second
    // to find its shard again (sender.rs ACK_SILENCE), each lost until the link is back.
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
    let allowance = 2 * (2 * 4 + faults_s.ceil() as u64);
    eprintln!("faults: {faults_s:.1} s cut off, so up to {allowance} batches may be lost to them");
    assert!(
        dropped * 20 <= batches + dropped + 20 * allowance,
        "{dropped} of {} batches lost, {allowance} of them allowed for the faults",
        batches + dropped
    );
    drop(net);
}
