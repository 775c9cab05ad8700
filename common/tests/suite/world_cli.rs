//! The `deadend-world` command-line contract: files written, byte-identical reruns,
//! verification output and exit codes, errors that name the problem.

use deadend_common::world::export::tiling::tile;
use deadend_common::world::scenario_io;
use std::path::Path;
use std::process::Command;

fn world(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_deadend-world"))
        .args(args)
        .output()
        .expect("run deadend-world");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn write_json(path: &Path, v: &serde_json::Value) {
    std::fs::write(path, serde_json::to_vec(v).unwrap()).unwrap();
}

/// `verify PATH` → (exit code, whether stdout has the line `expect`, stdout, stderr).
fn verify(path: &Path, expect: &str) -> (i32, bool, String, String) {
    let (code, out, err) = world(&["verify", s(path)]);
    let has = out.lines().any(|l| l == expect);
    (code, has, out, err)
}

#[test]
fn generate_writes_json_svg_sdf_and_reruns_identically() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a");
    let b = dir.path().join("b");
    for out in [&a, &b] {
        let (code, stdout, stderr) = world(&[
            "generate",
            "--seed",
            "3",
            "--count",
            "12",
            "--tier",
            "hard",
            "--realization",
            "cylinder",
            "--out",
            s(out),
            "--sdf",
            "--svg",
        ]);
        assert_eq!(code, 0, "{stdout}{stderr}");
    }
    let ja = std::fs::read(a.join("scenarios.json")).unwrap();
    assert_eq!(ja, std::fs::read(b.join("scenarios.json")).unwrap());
    assert_eq!(
        std::fs::read(a.join("world.sdf")).unwrap(),
        std::fs::read(b.join("world.sdf")).unwrap()
    );
    let set = scenario_io::load(&a.join("scenarios.json")).unwrap();
    assert_eq!(set.scenarios.len(), 12);
    assert!(
        set.scenarios
            .iter()
            .all(|s| s.tier.name() == "hard" && s.realization.name() == "cylinder")
    );
    let svgs = std::fs::read_dir(a.join("svg")).unwrap().count();
    assert_eq!(svgs, 12);
    let one = std::fs::read_to_string(a.join("svg").join(format!("{}.svg", set.scenarios[0].id)))
        .unwrap();
    assert!(
        one.starts_with("<svg")
            && one.contains("<circle")
            && one.contains("#2ca02c")
            && one.contains("#d62728")
    );
    let sdf = std::fs::read_to_string(a.join("world.sdf")).unwrap();
    assert_eq!(
        sdf.matches("<model ").count(),
        13,
        "12 instances + ground plane"
    );
    let posts: usize = set
        .scenarios
        .iter()
        .map(|s| s.obstacles.cylinders.len())
        .sum();
    assert_eq!(
        sdf.matches("<cylinder>").count(),
        2 * posts,
        "collision + visual per post"
    );

    // Every pose is in the JSON: start, goal, seed poses, wall/post positions.
    let v: serde_json::Value = serde_json::from_slice(&ja).unwrap();
    let first = &v["scenarios"][0];
    for key in [
        "start",
        "goal",
        "seed_trajectory",
        "controls",
        "obstacles",
        "exit",
    ] {
        assert!(!first[key].is_null(), "missing {key}");
    }

    let (code, has, stdout, _) = verify(&a, "verified 12/12 feasible");
    assert_eq!(code, 0);
    assert!(has, "{stdout}");
}

#[test]
fn tiling_puts_instances_in_disjoint_cells() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, err) = world(&[
        "generate",
        "--seed",
        "4",
        "--count",
        "10",
        "--out",
        s(dir.path()),
    ]);
    assert_eq!(code, 0, "{err}");
    let set = scenario_io::load(&dir.path().join("scenarios.json")).unwrap();
    let t = tile(&set.scenarios, 1.0);
    for (i, (sc, p)) in set.scenarios.iter().zip(&t.placements).enumerate() {
        let b = sc.bounds;
        let moved = [
            b[0] + p.offset.x,
            b[1] + p.offset.y,
            b[2] + p.offset.x,
            b[3] + p.offset.y,
        ];
        assert!(
            moved[0] >= p.cell[0] && moved[1] >= p.cell[1],
            "instance {i} leaves its cell"
        );
        assert!(
            moved[2] <= p.cell[2] && moved[3] <= p.cell[3],
            "instance {i} leaves its cell"
        );
        for q in &t.placements[i + 1..] {
            let overlap = p.cell[0] < q.cell[2]
                && q.cell[0] < p.cell[2]
                && p.cell[1] < q.cell[3]
                && q.cell[1] < p.cell[3];
            assert!(!overlap, "cells overlap");
        }
    }
}

/// The held-out benchmark: 5 folders of 180, all 900 verified by replay.
#[test]
fn benchmark_has_five_generations_of_180_all_feasible() {
    let dir = tempfile::tempdir().unwrap();
    let (code, stdout, err) = world(&[
        "benchmark",
        "--out",
        s(dir.path()),
        "--svg",
        "--svg-limit",
        "2",
    ]);
    assert_eq!(code, 0, "{stdout}{err}");
    for g in 0..5 {
        let gen_dir = dir.path().join(format!("generation-{g}"));
        let set = scenario_io::load(&gen_dir.join("scenarios.json")).unwrap();
        assert_eq!(set.scenarios.len(), 180);
        assert!(
            set.scenarios
                .iter()
                .all(|s| s.id.starts_with("benchmark-20251213-"))
        );
        assert_eq!(std::fs::read_dir(gen_dir.join("svg")).unwrap().count(), 2);
    }
    let (code, has, stdout, err) = verify(dir.path(), "verified 900/900 feasible");
    assert_eq!(code, 0, "{err}");
    assert!(has, "{stdout}");
}

#[test]
fn verify_fails_on_an_infeasible_instance() {
    let dir = tempfile::tempdir().unwrap();
    let (code, _, _) = world(&[
        "generate",
        "--seed",
        "8",
        "--count",
        "3",
        "--realization",
        "wall",
        "--out",
        s(dir.path()),
    ]);
    assert_eq!(code, 0);
    let path = dir.path().join("scenarios.json");
    let mut v = read_json(&path);
    // Turn the last instance's exit run around: it now drives into its own dead end.
    let sc = &mut v["scenarios"][2];
    let from = sc["exit_control_index"].as_u64().unwrap() as usize;
    for c in sc["controls"].as_array_mut().unwrap()[from..].iter_mut() {
        let vv = c["v"].as_f64().unwrap();
        c["v"] = serde_json::json!(-vv);
    }
    write_json(&path, &v);
    let (code, has, stdout, stderr) = verify(dir.path(), "verified 2/3 feasible");
    assert_eq!(code, 1, "{stdout}{stderr}");
    assert!(has, "{stdout}");
    assert!(stderr.contains("infeasible:"), "{stderr}");
}

#[test]
fn bad_input_is_named_and_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    // Bad flags.
    let (code, _, err) = world(&[
        "generate",
        "--seed",
        "x",
        "--count",
        "1",
        "--out",
        s(dir.path()),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--seed"), "{err}");
    let (code, _, err) = world(&[
        "generate",
        "--seed",
        "1",
        "--count",
        "1",
        "--tier",
        "impossible",
        "--out",
        s(dir.path()),
    ]);
    assert_eq!(code, 2);
    // The bad value is named, and so are the accepted ones, the tight tiers included.
    assert!(
        err.contains("impossible") && err.contains("tight") && err.contains("extreme"),
        "{err}"
    );
    // Nothing was written by the failed calls.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);

    // Malformed JSON: the message names the file.
    let bad = dir.path().join("scenarios.json");
    std::fs::write(&bad, b"{ not json").unwrap();
    let (code, _, err) = world(&["verify", s(&bad)]);
    assert_eq!(code, 2);
    assert!(
        err.contains("scenarios.json") && err.contains("malformed"),
        "{err}"
    );

    // A missing field is named.
    std::fs::write(&bad, br#"{"schema": "deadend-scenarios/1"}"#).unwrap();
    let (code, _, err) = world(&["verify", s(&bad)]);
    assert_eq!(code, 2);
    assert!(err.contains("missing field `scenarios`"), "{err}");

    // A field with a bad value is named with its instance.
    let good = dir.path().join("good");
    assert_eq!(
        world(&["generate", "--seed", "2", "--count", "2", "--out", s(&good)]).0,
        0
    );
    let path = good.join("scenarios.json");
    let mut v = read_json(&path);
    v["scenarios"][1]["controls"][4]["steer"] = serde_json::json!(3.5);
    write_json(&path, &v);
    let (code, _, err) = world(&["verify", s(&path)]);
    assert_eq!(code, 2);
    assert!(
        err.contains("controls[4]") && err.contains("scenario 1"),
        "{err}"
    );

    // A wrong schema tag is refused.
    v["schema"] = serde_json::json!("other/9");
    write_json(&path, &v);
    let (code, _, err) = world(&["verify", s(&path)]);
    assert_eq!(code, 2);
    assert!(err.contains("schema"), "{err}");

    // A missing folder, and a bad generator config.
    let (code, _, err) = world(&["verify", s(&dir.path().join("nope"))]);
    assert_eq!(code, 2);
    assert!(err.contains("nope"), "{err}");
    let cfg = dir.path().join("gen.toml");
    std::fs::write(&cfg, "inflation = \"wide\"\n").unwrap();
    let out = dir.path().join("never");
    let (code, _, err) = world(&[
        "generate",
        "--seed",
        "1",
        "--count",
        "1",
        "--out",
        s(&out),
        "--config",
        s(&cfg),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("gen.toml") && err.contains("inflation"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written after a config error");
}

#[test]
fn help_explains_flags() {
    let (code, out, _) = world(&["generate", "--help"]);
    assert_eq!(code, 0);
    for flag in [
        "--seed",
        "--count",
        "--tier",
        "--realization",
        "--out",
        "--sdf",
        "--svg",
        "--config",
    ] {
        assert!(out.contains(flag), "help lacks {flag}");
    }
}
