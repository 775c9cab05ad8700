//! How the supervisor itself is restarted in production, checked without systemd or a
//! cluster: the systemd unit (`deploy/systemd/deadend-fleet.service`) restarts the fleet
//! on failure into the same run folder, stops it with SIGTERM to the supervisor alone
//! and waits long enough for the ordered stop; every pod of the Kubernetes base is
//! restarted when its process exits and given a grace period for SIGTERM.

use deadend_fleet::cli::{Cli, Command};
use deadend_fleet::config::SuperviseConfig;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A unit file's `[Section]` → key → value (the last one where a key repeats).
fn unit_sections(text: &str) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut out: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    let mut section = String::new();
    for line in text.lines().map(str::trim) {
        if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
            continue;
        }
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = name.to_string();
        } else if let Some((k, v)) = line.split_once('=') {
            out.entry(section.clone())
                .or_default()
                .insert(k.trim().to_string(), v.trim().to_string());
        } else {
            panic!("not a unit file line: {line}");
        }
    }
    out
}

#[test]
fn the_systemd_unit_restarts_the_supervisor_on_failure_into_the_same_run() {
    let text = std::fs::read_to_string(repo().join("deploy/systemd/deadend-fleet.service"))
        .expect("the unit file");
    let unit = unit_sections(&text);
    let service = &unit["Service"];
    assert_eq!(
        service["Restart"], "on-failure",
        "a finished run is not restarted"
    );
    assert_eq!(
        service["KillMode"], "mixed",
        "SIGTERM to the supervisor alone"
    );
    assert_eq!(service["KillSignal"], "SIGTERM");
    let burst: u32 = unit["Unit"]["StartLimitBurst"].parse().unwrap();
    let interval: u32 = unit["Unit"]["StartLimitIntervalSec"].parse().unwrap();
    assert!(
        burst >= 2 && interval >= 60,
        "a crash loop stops: {burst} in {interval} s"
    );
    // The stop waits for the final score and then a role's stop.
    let d = SuperviseConfig::default();
    let timeout: f64 = service["TimeoutStopSec"].parse().unwrap();
    assert!(
        timeout > d.final_score_timeout_s + d.stop_timeout_s,
        "TimeoutStopSec {timeout}"
    );
    // ExecStart is a command line deadend-fleet takes: a run, into a fixed folder, of a
    // fleet file the repository has.
    let words: Vec<&str> = service["ExecStart"].split_whitespace().collect();
    assert!(words[0].ends_with("/deadend-fleet"), "{words:?}");
    let cli = <Cli as clap::Parser>::try_parse_from(&words).expect("deadend-fleet parses it");
    let Command::Run(run) = cli.command else {
        panic!("not `run`: {words:?}")
    };
    assert!(
        run.fleet.run_dir.is_some(),
        "a restart resumes the same run folder"
    );
    assert!(run.no_progress, "a service logs lines, not a progress bar");
    for f in &run.fleet.config {
        assert!(
            repo().join(f).is_file(),
            "{} is not in the repository",
            f.display()
        );
    }
}

#[test]
fn every_pod_of_the_kubernetes_base_restarts_and_has_a_grace_period() {
    let base = repo().join("deploy/k8s/base");
    let mut workloads = 0;
    for entry in std::fs::read_dir(&base).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "yaml") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for doc in serde_yaml_ng::Deserializer::from_str(&text) {
            let v: serde_yaml_ng::Value = serde::Deserialize::deserialize(doc).unwrap();
            let kind = v["kind"].as_str().unwrap_or_default();
            if !matches!(kind, "StatefulSet" | "Deployment") {
                continue;
            }
            workloads += 1;
            let pod = &v["spec"]["template"]["spec"];
            let name = path.file_name().unwrap().to_string_lossy();
            assert_eq!(pod["restartPolicy"].as_str(), Some("Always"), "{name}");
            let grace = pod["terminationGracePeriodSeconds"].as_u64();
            assert!(grace.is_some_and(|g| g >= 2), "{name}: grace {grace:?}");
        }
    }
    assert_eq!(
        workloads, 6,
        "router, shards, learner, coordinator, actors, evaluator"
    );
}
