//! The evaluator: seed replay must reach every goal, the tables come out of the binary
//! with the paper's columns, a learner-format checkpoint becomes the same policy in
//! pure Rust, the watcher's score lands in the checkpoint, and bad requests are refused.

use deadend_common::policy::{Dense, Policy, PolicyScratch, PolicyWeights};
use deadend_common::sim::env::EnvConfig;
use deadend_common::world::generator::{GeneratorConfig, benchmark_specs, generate_all};
use deadend_eval::methods::Method;
use deadend_eval::methods::learned::load_policy;
use deadend_eval::methods::seed_replay::SeedReplay;
use deadend_eval::{run_all, watch};
use std::process::Command;

/// The first `per_cell` instances of each tier × realization cell of one benchmark
/// generation.
fn benchmark_slice(
    generation: u32,
    per_cell: usize,
) -> Vec<deadend_common::world::scenario::Scenario> {
    let specs: Vec<_> = benchmark_specs(20_251_213, generation)
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % 30 < per_cell)
        .map(|(_, s)| s)
        .collect();
    generate_all(&specs, &GeneratorConfig::default()).unwrap()
}

/// Runs `cmd`, asserts that it succeeded (showing both outputs if not) and returns its
/// stdout.
fn run_ok(cmd: &mut Command) -> String {
    let o = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    stdout
}

fn eval_bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_deadend-eval"))
}

#[test]
fn seed_replay_reaches_every_goal_of_a_benchmark_slice() {
    let scenarios = benchmark_slice(1, 2);
    let make = || -> Box<dyn Method> { Box::new(SeedReplay::default()) };
    let trials = run_all(
        "seed-replay",
        &make,
        &scenarios,
        &EnvConfig::default(),
        &|| {},
    );
    assert_eq!(trials.len(), 12);
    // The goal is the end of the seed's straight extension at exit_speed, so the replay
    // enters the goal radius at most this many steps before its controls run out.
    let (generator, env) = (GeneratorConfig::default(), EnvConfig::default());
    let early = (env.goal_radius / (generator.exit_speed * env.robot.dt)).ceil() as usize;
    for (t, s) in trials.iter().zip(&scenarios) {
        assert!(t.success && t.collisions == 0, "{t:?}");
        assert_eq!(t.generation, 1);
        assert_eq!(
            (t.scenario.as_str(), t.tier.as_str()),
            (s.id.as_str(), s.tier.name())
        );
        assert!(
            t.steps as usize <= s.controls.len() && t.steps as usize + early >= s.controls.len(),
            "{} steps for {} controls",
            t.steps,
            s.controls.len()
        );
    }
}

/// Hybrid A* escapes dead ends that need reversing: from its own scans, and (the
/// upper bound) given the true map. A slice of 36 benchmark instances, every tier,
/// realization and exit direction; thresholds well below the full benchmark's
/// figures (docs/results.md) so only a broken planner or tracker fails them.
#[test]
fn hybrid_astar_escapes_most_of_a_benchmark_slice() {
    use deadend_eval::methods::hybrid_astar::{HybridAStarMethod, HybridAStarMethodConfig};
    let scenarios = benchmark_slice(2, 6);
    assert!(
        scenarios
            .iter()
            .any(|s| s.exit_direction.name() == "reverse")
    );
    let cfg = EnvConfig::default();
    for (name, oracle, least) in [
        ("hybrid-astar-oracle", true, 0.9),
        ("hybrid-astar", false, 0.8),
    ] {
        let make = || -> Box<dyn Method> {
            Box::new(HybridAStarMethod::new(
                HybridAStarMethodConfig {
                    oracle_map: oracle,
                    ..HybridAStarMethodConfig::default()
                },
                cfg.robot,
                cfg.lidar,
            ))
        };
        let trials = run_all(name, &make, &scenarios, &cfg, &|| {});
        let ok = trials.iter().filter(|t| t.success).count();
        let reverse_ok = trials
            .iter()
            .filter(|t| t.success && t.exit == "reverse")
            .count();
        assert!(
            ok as f64 >= least * trials.len() as f64,
            "{name}: {ok}/{} escaped",
            trials.len()
        );
        assert!(reverse_ok > 0, "{name}: no reverse exit escaped");
        assert!(trials.iter().all(|t| t.planning_ms_mean > 0.0));
    }
}

/// TEB drives out of most dead ends of a small slice with its band, and its planning
/// time is measured.
#[test]
fn teb_escapes_most_of_a_small_slice() {
    use deadend_eval::methods::teb::{TebMethod, TebMethodConfig};
    let scenarios = benchmark_slice(3, 2);
    let cfg = EnvConfig::default();
    let make = || -> Box<dyn Method> {
        Box::new(TebMethod::new(
            TebMethodConfig::default(),
            cfg.robot,
            cfg.lidar,
        ))
    };
    let trials = run_all("teb", &make, &scenarios, &cfg, &|| {});
    let ok = trials.iter().filter(|t| t.success).count();
    assert!(
        ok * 10 >= trials.len() * 6,
        "teb: {ok}/{} escaped",
        trials.len()
    );
    assert!(trials.iter().all(|t| t.planning_ms_mean > 0.0));
}

#[test]
fn the_binary_writes_trials_and_the_table() {
    let out = tempfile::tempdir().unwrap();
    let st = eval_bin()
        .args([
            "run",
            "--method",
            "seed-replay,ftg",
            "--seed",
            "5",
            "--per-cell",
            "1",
        ])
        .args(["--compare-paper", "--no-progress", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    // 5 generations × 6 cells × 1 instance, every seed replay succeeds.
    assert!(
        md.contains("| seed-replay | 30 | 100.00 ± 0.00 (0.00) |"),
        "{md}"
    );
    assert!(md.contains("| ftg | 30 |"), "{md}");
    assert!(md.contains("over 5 generation(s)"));
    assert!(md.contains("Success % by tier") && md.contains("Success % by exit direction"));
    assert!(md.contains("ROS2 TEB"), "the paper's table beside");
    let csv = std::fs::read_to_string(out.path().join("trials.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 60);
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.path().join("trials.json")).unwrap()).unwrap();
    assert_eq!(json.as_array().unwrap().len(), 60);
}

#[test]
fn unknown_methods_and_missing_inputs_are_refused() {
    let out = tempfile::tempdir().unwrap();
    for (args, needle) in [
        (
            vec!["--method", "greedy", "--seed", "1"],
            "unknown method \"greedy\"",
        ),
        (vec!["--method", "sac", "--seed", "1"], "--checkpoint"),
        (
            vec![
                "--method",
                "sac",
                "--seed",
                "1",
                "--checkpoint",
                "/no/such/ckpt",
            ],
            "--connect",
        ),
        (vec!["--method", "ftg"], "--benchmark DIR or --seed S"),
    ] {
        let o = eval_bin()
            .arg("run")
            .args(&args)
            .arg("--out")
            .arg(out.path())
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// A checkpoint folder in the learner's layout: model.safetensors with `actor.*`
/// tensors (weights [out, in], row-major f32) and meta.json.
fn write_checkpoint(dir: &std::path::Path, w: &PolicyWeights, updates: u64) {
    std::fs::create_dir_all(dir).unwrap();
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    let mut add = |name: &str, d: &Dense| {
        let bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        tensors.push((
            format!("{name}.weight"),
            vec![d.outputs, d.inputs],
            bytes(&d.weight),
        ));
        tensors.push((format!("{name}.bias"), vec![d.outputs], bytes(&d.bias)));
    };
    for (i, l) in w.hidden.iter().enumerate() {
        add(&format!("actor.fc{i}"), l);
    }
    add("actor.mean", &w.mean);
    add("actor.log_std", &w.log_std);
    let views: Vec<(String, safetensors::tensor::TensorView)> = tensors
        .iter()
        .map(|(n, shape, data)| {
            (
                n.clone(),
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), data)
                    .unwrap(),
            )
        })
        .collect();
    let bytes = safetensors::tensor::serialize(views, &None).unwrap();
    std::fs::write(dir.join("model.safetensors"), bytes).unwrap();
    std::fs::write(
        dir.join("meta.json"),
        format!(
            "{{\"updates\": {updates}, \"policy_version\": {}}}",
            w.version
        ),
    )
    .unwrap();
}

fn small_weights() -> PolicyWeights {
    deadend_common::testkit::small_policy(0, 17, &[8, 8], 31, 0.4)
}

#[test]
fn a_learner_checkpoint_loads_as_the_same_policy_and_takes_its_score() {
    let dir = tempfile::tempdir().unwrap();
    let w = small_weights();
    let ckpt = dir.path().join("step-000000100");
    write_checkpoint(&ckpt, &w, 100);
    let loaded = load_policy(&ckpt).unwrap();
    assert_eq!(loaded.version, 17);
    assert_eq!(loaded.hidden.len(), 2);
    let obs: Vec<f32> = (0..45).map(|i| (i as f32 * 0.37).sin()).collect();
    let act = |w: &PolicyWeights| {
        let mut a = [0.0f32; 2];
        Policy::new(w.clone()).unwrap().mean_actions(
            &obs,
            1,
            &mut PolicyScratch::default(),
            &mut a,
        );
        a
    };
    assert_eq!(act(&loaded), act(&w));

    // The watcher's score goes into meta.json; `best` follows it.
    let other = dir.path().join("step-000000200");
    write_checkpoint(&other, &w, 200);
    watch::record_score(&ckpt, 0.75).unwrap();
    watch::record_score(&other, 0.25).unwrap();
    assert_eq!(
        deadend_common::net::checkpoint_store::best(dir.path()).unwrap(),
        ckpt
    );
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ckpt.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["eval_score"], 0.75);
    assert_eq!(meta["updates"], 100, "the rest of meta.json is kept");

    // The binary evaluates it (newest in the folder) as `sac`.
    let out = tempfile::tempdir().unwrap();
    let o = eval_bin()
        .args([
            "run",
            "--method",
            "sac",
            "--seed",
            "2",
            "--per-cell",
            "1",
            "--no-progress",
        ])
        .arg("--checkpoint")
        .arg(dir.path())
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(md.contains("| sac | 30 |"), "{md}");

    // A broken file is refused with its path named.
    std::fs::write(other.join("model.safetensors"), b"garbage").unwrap();
    let e = load_policy(&other).unwrap_err().to_string();
    assert!(e.contains("model.safetensors"), "{e}");
}

#[test]
fn equal_scores_go_to_fewer_collisions_then_fewer_steps_and_auto_picks_the_best() {
    use deadend_common::net::checkpoint_store::{EvalScore, best, record_eval};
    use deadend_eval::methods::learned::{Pick, checkpoint_folder};
    let dir = tempfile::tempdir().unwrap();
    let w = small_weights();
    let score = |c: f64, s: f64| EvalScore {
        success_rate: 0.99,
        mean_collisions: c,
        mean_steps: s,
    };
    let a = dir.path().join("step-000000100");
    let b = dir.path().join("step-000000200");
    let c = dir.path().join("step-000000300");
    for (p, u) in [(&a, 100), (&b, 200), (&c, 300)] {
        write_checkpoint(p, &w, u);
    }
    // Unscored: auto falls back to the newest.
    assert_eq!(checkpoint_folder(dir.path(), Pick::Auto).unwrap(), c);
    record_eval(&a, &score(0.05, 30.0)).unwrap();
    record_eval(&b, &score(0.10, 20.0)).unwrap();
    record_eval(&c, &score(0.05, 31.0)).unwrap();
    assert_eq!(
        best(dir.path()).unwrap(),
        a,
        "fewer collisions, then fewer steps"
    );
    assert_eq!(checkpoint_folder(dir.path(), Pick::Auto).unwrap(), a);
    assert_eq!(checkpoint_folder(dir.path(), Pick::Latest).unwrap(), c);
    record_eval(
        &c,
        &EvalScore {
            success_rate: 1.0,
            ..score(9.0, 400.0)
        },
    )
    .unwrap();
    assert_eq!(best(dir.path()).unwrap(), c, "success comes first");
}

#[test]
fn a_checkpoint_trained_on_another_observation_layout_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("step-000000100");
    write_checkpoint(&ckpt, &small_weights(), 100);
    let meta = |layout: &str| {
        format!(
            "{{\"updates\": 100, \"policy_version\": 17, \"trained_with\": {{\"observation\": \"{layout}\"}}}}"
        )
    };
    std::fs::write(ckpt.join("meta.json"), meta("paper-45")).unwrap();
    assert!(load_policy(&ckpt).is_ok());
    use deadend_common::sim::observation::Variant;
    use deadend_eval::methods::learned::trained_observation;
    assert_eq!(trained_observation(&ckpt).unwrap(), Variant::Paper);
    std::fs::write(ckpt.join("meta.json"), meta("odometry-45")).unwrap();
    assert_eq!(trained_observation(&ckpt).unwrap(), Variant::Odometry);
    std::fs::write(ckpt.join("meta.json"), meta("minima40-odometry-45")).unwrap();
    assert_eq!(trained_observation(&ckpt).unwrap(), Variant::Minima);
    assert!(load_policy(&ckpt).is_ok());
    std::fs::write(ckpt.join("meta.json"), meta("scan-history-90")).unwrap();
    let e = load_policy(&ckpt).unwrap_err().to_string();
    assert!(
        e.contains("scan-history-90") && e.contains("paper-45"),
        "{e}"
    );
    // A known layout, but 45 inputs where the contact layout has 46: refused by width.
    std::fs::write(ckpt.join("meta.json"), meta("contact-46")).unwrap();
    assert_eq!(trained_observation(&ckpt).unwrap(), Variant::Contact);
    let e = load_policy(&ckpt).unwrap_err().to_string();
    assert!(e.contains("45 inputs") && e.contains("contact-46"), "{e}");
}

/// Reverses at full speed: on these forward-exit instances that backs into the dead
/// end's closed end.
struct Ram;
impl Method for Ram {
    fn reset(&mut self, _: &deadend_common::world::scenario::Scenario) {}
    fn act(&mut self, _: &deadend_eval::methods::Sensing) -> [f32; 2] {
        [-1.0, 0.0]
    }
}

#[test]
fn failed_episodes_are_drawn_with_the_path_and_the_collisions() {
    let scenarios = benchmark_slice(0, 1);
    let make = || -> Box<dyn Method> { Box::new(Ram) };
    let cfg = EnvConfig::default();
    let trials = run_all("ram", &make, &scenarios, &cfg, &|| {});
    let failed = trials.iter().filter(|t| !t.success).count();
    assert!(failed >= 2, "ramming should fail: {trials:?}");
    let dir = tempfile::tempdir().unwrap();
    let files =
        deadend_eval::failures::draw(&trials, &scenarios, &mut Ram, &cfg, 2, dir.path()).unwrap();
    assert_eq!(files.len(), 2);
    let first = trials.iter().find(|t| !t.success).unwrap();
    assert!(files[0].ends_with(format!("ram-{}.svg", first.scenario)));
    let svg = std::fs::read_to_string(&files[0]).unwrap();
    assert!(svg.trim_end().ends_with("</svg>"));
    assert!(
        svg.contains("#e69f00"),
        "the path driven in reverse, orange"
    );
    let dots = svg.matches("fill=\"#d55e00\"").count();
    assert_eq!(dots as u32, first.collisions, "one dot per collided step");
}

/// The policy shipped in deploy/pretrained (docs/results.md "The shipped policy") loads without libtorch,
/// says what it was trained with, and escapes a held-out benchmark slice: the file a
/// user runs with `deploy/run.sh --pretrained` is a trained policy, not a placeholder.
#[test]
fn the_shipped_policy_loads_and_escapes_a_benchmark_slice() {
    use deadend_eval::methods::learned::LearnedPolicy;
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/pretrained");
    let w = load_policy(&dir).unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
    assert_eq!(
        meta["trained_with"]["observation"],
        "clearance36-commands2-contact-46"
    );
    assert_eq!(w.obs_dim, 46);
    assert!(meta["eval_score"].as_f64().unwrap() > 0.9, "{meta}");
    // Fed the observation it was trained on, as deadend-eval does.
    let observation = deadend_eval::methods::learned::trained_observation(&dir).unwrap();
    assert_eq!(
        observation,
        deadend_common::sim::observation::Variant::ClearanceCommands
    );
    let cfg = EnvConfig {
        observation,
        ..EnvConfig::default()
    };
    let scenarios = benchmark_slice(3, 4);
    let make = move || -> Box<dyn Method> { Box::new(LearnedPolicy::new(w.clone()).unwrap()) };
    let trials = run_all("sac", &make, &scenarios, &cfg, &|| {});
    let ok = trials.iter().filter(|t| t.success).count();
    assert!(ok >= 21, "{ok} of {} escaped", trials.len());
}

#[test]
fn corrupt_policy_files_are_refused_by_name_never_panic() {
    use rand::{Rng, SeedableRng};
    let dir = tempfile::tempdir().unwrap();
    let ckpt = dir.path().join("step-000000100");
    write_checkpoint(&ckpt, &small_weights(), 100);
    let model = std::fs::read(ckpt.join("model.safetensors")).unwrap();
    let meta = std::fs::read(ckpt.join("meta.json")).unwrap();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
    let mut refused = 0;
    for k in 0..300 {
        let (file, valid) = if k % 4 == 0 {
            ("meta.json", &meta)
        } else {
            ("model.safetensors", &model)
        };
        let mut m = valid.clone();
        // The safetensors header (its first few hundred bytes) is where a reader can be
        // misled; the tensor bytes behind it are plain floats.
        let span = m.len().min(if k % 2 == 0 { 256 } else { m.len() });
        for _ in 0..rng.random_range(1..4) {
            let at = rng.random_range(0..span);
            m[at] ^= rng.random_range(1..=255u8);
        }
        if k % 5 == 0 {
            m.truncate(rng.random_range(0..m.len()));
        }
        std::fs::write(ckpt.join(file), &m).unwrap();
        if let Err(e) = load_policy(&ckpt) {
            refused += 1;
            assert!(e.to_string().contains(&ckpt.display().to_string()), "{e}");
        }
        std::fs::write(ckpt.join(file), valid).unwrap();
    }
    assert!(refused > 100, "{refused} of 300 refused");
    assert!(load_policy(&ckpt).is_ok());
}

/// Drives straight ahead at full speed: into the dead end's far wall, every time.
struct Ahead;
impl Method for Ahead {
    fn reset(&mut self, _: &deadend_common::world::scenario::Scenario) {}
    fn act(&mut self, _: &deadend_eval::methods::Sensing) -> [f32; 2] {
        [1.0, 0.0]
    }
}

/// `--record`'s MCAP files hold the whole episode, and `deadend-world render` draws it:
/// a replay with reverse segments and a crash into the far wall.
#[test]
fn recorded_trials_render_with_their_path_reversals_and_collisions() {
    use deadend_common::world::export::episode;
    use deadend_eval::failures::{RecordWhich, record};
    let scenarios = benchmark_slice(0, 2);
    let cfg = EnvConfig::default();
    let dir = tempfile::tempdir().unwrap();
    let mut replay = SeedReplay::default();
    let make_replay = || -> Box<dyn Method> { Box::new(SeedReplay::default()) };
    let replays = run_all("seed-replay", &make_replay, &scenarios, &cfg, &|| {});
    let files = record(
        &replays,
        &scenarios,
        &mut replay,
        &cfg,
        RecordWhich::All,
        dir.path(),
    )
    .unwrap();
    assert_eq!(files.len(), scenarios.len());
    // Failures only: the replays all succeed; driving straight ahead mostly does not.
    assert!(
        record(
            &replays,
            &scenarios,
            &mut replay,
            &cfg,
            RecordWhich::Failures,
            dir.path()
        )
        .unwrap()
        .is_empty()
    );
    let make_ahead = || -> Box<dyn Method> { Box::new(Ahead) };
    let crashes = run_all("ahead", &make_ahead, &scenarios, &cfg, &|| {});
    let crashed = record(
        &crashes,
        &scenarios,
        &mut Ahead,
        &cfg,
        RecordWhich::Failures,
        dir.path(),
    )
    .unwrap();
    let failed: Vec<_> = crashes.iter().filter(|t| !t.success).collect();
    assert_eq!(crashed.len(), failed.len());
    assert!(
        failed.iter().any(|t| t.collisions > 0),
        "straight ahead hits the far wall"
    );
    for (trial, file) in replays
        .iter()
        .zip(&files)
        .chain(failed.into_iter().zip(&crashed))
    {
        let (s, ep) = episode::read_mcap(file).unwrap();
        assert_eq!(s.id, trial.scenario);
        assert_eq!(
            ep.poses.len(),
            trial.steps as usize + 1,
            "{}",
            file.display()
        );
        assert_eq!(
            ep.collided.iter().filter(|c| **c).count(),
            trial.collisions as usize
        );
        let reverses = ep.reverse.iter().filter(|r| **r).count();
        if trial.method == "seed-replay" {
            let seed: Vec<bool> = s.controls.iter().map(|c| c.v < 0.0).collect();
            assert_eq!(
                ep.reverse,
                seed[..ep.reverse.len()],
                "the replay drives the seed's directions"
            );
        } else {
            assert_eq!(reverses, 0);
        }
        let svg = episode::svg(&s, &ep, "caption");
        assert_eq!(
            svg.matches("#d55e00\"/>").count(),
            trial.collisions as usize,
            "a dot per blocked step"
        );
        assert_eq!(
            svg.contains("#e69f00"),
            reverses > 0,
            "reverse driving drawn orange"
        );
        let png = episode::png(&svg, 1.0).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    }
    // The command line writes both files and refuses what is not a recording.
    // deadend-world is common's binary: `cargo test --workspace` builds it beside ours.
    let world = env!("CARGO_BIN_EXE_deadend-eval").replace("deadend-eval", "deadend-world");
    assert!(
        std::path::Path::new(&world).exists(),
        "{world} missing: run the whole workspace's tests"
    );
    let out = dir.path().join("drawn");
    let ok = Command::new(&world)
        .args([
            "render",
            files[0].to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(out.with_extension("svg").exists() && out.with_extension("png").exists());
    // `deadend-eval --record` writes one recording per trial it was asked for.
    let eval_out = dir.path().join("eval");
    let o = eval_bin()
        .args([
            "run",
            "--method",
            "seed-replay",
            "--seed",
            "2",
            "--per-cell",
            "1",
            "--no-progress",
        ])
        .args(["--record", "all", "--out", eval_out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let recorded = std::fs::read_dir(eval_out.join("episodes"))
        .unwrap()
        .count();
    assert_eq!(recorded, 30, "one MCAP per trial");
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file").unwrap();
    let bad = Command::new(&world)
        .args(["render", junk.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("junk.mcap"));
}

/// docs/usage.md "pulling checkpoints": `deadend-eval --checkpoint latest --connect ENDPOINT
/// --namespace NS` pulls the newest checkpoint from a learner's zenoh queryable (here the
/// same `checkpoint_store::serve` the learner runs, on loopback) and evaluates it.
#[test]
fn the_evaluator_pulls_the_latest_checkpoint_from_a_learner_and_evaluates_it() {
    use deadend_common::net::transport::{Backend, Transport, TransportConfig, ZenohConfig};
    let dir = tempfile::tempdir().unwrap();
    let w = small_weights();
    write_checkpoint(&dir.path().join("step-000000100"), &w, 100);
    write_checkpoint(&dir.path().join("step-000000300"), &w, 300);
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let namespace = format!("pull-{}", std::process::id());
    let learner = Transport::open(&TransportConfig {
        backend: Backend::Zenoh,
        namespace: namespace.clone(),
        zenoh: ZenohConfig {
            listen: vec![endpoint.clone()],
            ..Default::default()
        },
        ..Default::default()
    })
    .unwrap();
    let _served =
        deadend_common::net::checkpoint_store::serve(&learner, dir.path().to_path_buf()).unwrap();
    let out = tempfile::tempdir().unwrap();
    let o = eval_bin()
        .args([
            "run",
            "--method",
            "sac",
            "--seed",
            "2",
            "--per-cell",
            "1",
            "--no-progress",
        ])
        .args([
            "--checkpoint",
            "latest",
            "--connect",
            &endpoint,
            "--namespace",
            &namespace,
        ])
        .arg("--out")
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The newest one came over the wire, and its trials were written.
    let pulled = out.path().join("checkpoint/pulled-latest/meta.json");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(pulled).unwrap()).unwrap();
    assert_eq!(meta["updates"], 300);
    let trials = std::fs::read_to_string(out.path().join("trials.csv")).unwrap();
    assert_eq!(
        trials.lines().count(),
        1 + 30,
        "one instance per cell of 5 generations"
    );
}

/// The final selection scores the best checkpoints by validation again on a slice of
/// its own, and that decides `best`: a checkpoint its validation score flattered
/// (random weights marked 0.99) loses to the shipped policy (marked 0.98), a third one
/// outside the top is not scored, and a final score left from an earlier selection is
/// cleared. Bad requests are refused by name.
#[test]
fn the_selection_scores_the_top_checkpoints_again_and_decides_best() {
    use deadend_common::net::checkpoint_store::{
        EvalScore, best, final_record, record_eval, record_final,
    };
    let dir = tempfile::tempdir().unwrap();
    let flattered = dir.path().join("step-000000100");
    write_checkpoint(&flattered, &small_weights(), 100);
    let shipped = dir.path().join("step-000000200");
    std::fs::create_dir_all(&shipped).unwrap();
    let pretrained =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/pretrained");
    for f in ["model.safetensors", "meta.json"] {
        std::fs::copy(pretrained.join(f), shipped.join(f)).unwrap();
    }
    // The shipped meta.json keeps the final score that chose it; a fresh run's
    // checkpoint has none.
    record_final(&shipped, None).unwrap();
    let third = dir.path().join("step-000000300");
    write_checkpoint(&third, &small_weights(), 300);
    let score = |success_rate| EvalScore {
        success_rate,
        mean_collisions: 0.1,
        mean_steps: 30.0,
    };
    record_eval(&flattered, &score(0.99)).unwrap();
    record_eval(&shipped, &score(0.98)).unwrap();
    record_eval(&third, &score(0.5)).unwrap();
    assert_eq!(best(dir.path()).unwrap(), flattered, "by validation alone");
    record_final(&third, Some(&score(1.0))).unwrap();
    assert_eq!(best(dir.path()).unwrap(), third, "a final score decides");

    let stdout =
        run_ok(
            eval_bin()
                .arg("select")
                .arg(dir.path())
                .args(["--top", "2", "--instances", "24"]),
        );
    assert_eq!(best(dir.path()).unwrap(), shipped, "{stdout}");
    assert_eq!(
        final_record(&third).unwrap(),
        None,
        "the stale final score stays"
    );
    let shipped_final = final_record(&shipped).unwrap().unwrap();
    let flattered_final = final_record(&flattered).unwrap().unwrap();
    assert!(
        shipped_final.success_rate > 0.8 && flattered_final.success_rate < 0.5,
        "{shipped_final:?} {flattered_final:?}"
    );
    let selection: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("selection.json")).unwrap())
            .unwrap();
    let rows = selection.as_array().unwrap();
    assert_eq!(rows.len(), 2, "{selection}");
    assert!(
        rows[0]["checkpoint"]
            .as_str()
            .unwrap()
            .ends_with("step-000000200")
    );
    assert_eq!(rows[0]["chosen"], true);
    assert_eq!(rows[1]["chosen"], false);
    assert_eq!(rows[1]["validation"]["success_rate"], 0.99);
    assert!(stdout.contains("| step-000000200 |"), "{stdout}");

    // A folder with no scored checkpoint, and the watch slice's own seed, are refused.
    let empty = tempfile::tempdir().unwrap();
    write_checkpoint(&empty.path().join("step-000000001"), &small_weights(), 1);
    for (args, needle) in [
        (vec!["--top", "1"], "has a validation score"),
        (vec!["--seed", "7777"], "validation seed"),
        (vec!["--top", "0"], "--top"),
    ] {
        let o = eval_bin()
            .arg("select")
            .arg(empty.path())
            .args(&args)
            .args(["--instances", "6"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && err.contains(needle),
            "{args:?}: {err}"
        );
    }
}

/// The ranking across runs scores checkpoints from anywhere (here random weights and
/// the shipped policy, given worst first) on a slice of its own, puts the better first,
/// writes its table into `--out` and nothing into the checkpoints. The seeds the
/// candidates were chosen on, too small a slice and a folder that is no checkpoint are
/// refused by name.
#[test]
fn the_ranking_across_runs_puts_the_better_checkpoint_first_and_writes_nothing_into_them() {
    let dir = tempfile::tempdir().unwrap();
    let random = dir.path().join("run-a/step-000000100");
    write_checkpoint(&random, &small_weights(), 100);
    let pretrained =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/pretrained");
    let metas_before: Vec<Vec<u8>> = [&random, &pretrained]
        .iter()
        .map(|p| std::fs::read(p.join("meta.json")).unwrap())
        .collect();
    let out = dir.path().join("ranking");
    let stdout = run_ok(
        eval_bin()
            .arg("rank")
            .arg(&random)
            .arg(&pretrained)
            .args(["--instances", "24", "--out"])
            .arg(&out),
    );
    let ranked: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("ranking.json")).unwrap()).unwrap();
    let rows = ranked.as_array().unwrap();
    assert_eq!(rows.len(), 2, "{ranked}");
    assert!(
        rows[0]["checkpoint"]
            .as_str()
            .unwrap()
            .ends_with("pretrained"),
        "{ranked}"
    );
    assert_eq!(rows[0]["observation"], "clearance36-commands2-contact-46");
    assert_eq!(rows[1]["observation"], "paper-45");
    let (first, second) = (
        rows[0]["score"]["success_rate"].as_f64().unwrap(),
        rows[1]["score"]["success_rate"].as_f64().unwrap(),
    );
    assert!(first > 0.8 && second < 0.5, "{ranked}");
    assert!(
        stdout.contains("| 1 |") && stdout.contains("24 instances"),
        "{stdout}"
    );
    assert!(
        std::fs::read_to_string(out.join("ranking.md"))
            .unwrap()
            .contains("clearance36-commands2-contact-46")
    );
    let metas_after: Vec<Vec<u8>> = [&random, &pretrained]
        .iter()
        .map(|p| std::fs::read(p.join("meta.json")).unwrap())
        .collect();
    assert_eq!(
        metas_before, metas_after,
        "the ranking writes nothing into a checkpoint"
    );

    let not_a_checkpoint = dir.path().join("run-b");
    std::fs::create_dir_all(&not_a_checkpoint).unwrap();
    for (args, needle) in [
        (vec!["--seed", "7777"], "validation seed".to_string()),
        (vec!["--seed", "8888"], "selection's seed".to_string()),
        (vec!["--instances", "3"], "--instances".to_string()),
        (vec![], not_a_checkpoint.display().to_string()),
    ] {
        let mut cmd = eval_bin();
        cmd.arg("rank").arg(&pretrained);
        if args.is_empty() {
            cmd.arg(&not_a_checkpoint);
        }
        let o = cmd.args(&args).args(["--instances", "6"]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            !o.status.success() && err.contains(&needle),
            "{args:?}: {err}"
        );
    }
}

/// The conditions sweep runs every method at every value of the conditions named, on
/// the same instances, and writes the tables, the CSV and a PNG per condition. Seed
/// replay drives its recorded commands without looking, so beam dropout cannot touch
/// it: it reaches every goal at every dropout, which the table and the breaking-point
/// row must show.
#[test]
fn the_conditions_sweep_writes_tables_csv_and_plots_per_condition() {
    let out = tempfile::tempdir().unwrap();
    run_ok(
        eval_bin()
            .args([
                "sweep",
                "beam-dropout,actuation-delay",
                "--method",
                "seed-replay,ftg",
                "--seed",
                "2",
                "--per-cell",
                "1",
                "--no-progress",
            ])
            .arg("--out")
            .arg(out.path()),
    );
    let csv = std::fs::read_to_string(out.path().join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    // (3 dropouts + 4 delays) × 2 methods, 30 instances each.
    assert_eq!(rows.len(), 14, "{csv}");
    for r in &rows {
        assert_eq!(r.split(',').nth(3), Some("30"), "{r}");
    }
    for r in rows
        .iter()
        .filter(|r| r.starts_with("beam-dropout,") && r.contains(",seed-replay,"))
    {
        assert_eq!(r.split(',').nth(4), Some("30"), "seed replay is blind: {r}");
    }
    let md = std::fs::read_to_string(out.path().join("sweep.md")).unwrap();
    for needle in [
        "### beam dropout, %",
        "### actuation delay, control steps",
        "| method | 0 | 5 | 20 |",
        "### Where success first falls below 50 %",
    ] {
        assert!(md.contains(needle), "{needle}: {md}");
    }
    let below = md.split("falls below 50 %").nth(1).unwrap();
    assert!(
        below.contains("| seed-replay | not within the sweep |"),
        "{below}"
    );
    for c in ["beam-dropout", "actuation-delay"] {
        let png = std::fs::read(out.path().join(format!("sweep-{c}.png"))).unwrap();
        assert!(
            png.starts_with(b"\x89PNG") && png.len() > 10_000,
            "{c}: {} bytes",
            png.len()
        );
    }
    assert!(!out.path().join("sweep-lidar-noise.png").exists());
    let trials: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.path().join("sweep-trials.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(trials.as_array().unwrap().len(), 14 * 30);
    assert_eq!(trials[0]["condition"], "beam-dropout");
}

/// `deadend-eval merge` puts a method run again alone beside the others: renamed, its rows
/// equal the first run's (the evaluation is deterministic); unrenamed, they replace
/// them; a rename of a method the sweep lacks and a file that is not a sweep are
/// refused by name.
#[test]
fn sweeps_merge_with_a_method_run_again_alone() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = |methods: &str, out: &std::path::Path| {
        run_ok(
            eval_bin()
                .args(["sweep", "beam-dropout", "--method", methods])
                .args(["--seed", "2", "--per-cell", "1", "--no-progress"])
                .arg("--out")
                .arg(out),
        )
    };
    let (both, again) = (dir.path().join("both"), dir.path().join("again"));
    sweep("seed-replay,ftg", &both);
    sweep("ftg", &again);
    let merged = dir.path().join("merged");
    run_ok(
        eval_bin()
            .arg("merge")
            .arg(&both)
            .arg(format!(
                "{}@ftg=ftg-again",
                again.join("sweep-trials.json").display()
            ))
            .arg("--out")
            .arg(&merged),
    );
    let csv = std::fs::read_to_string(merged.join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 9, "{csv}");
    let of = |m: &str| -> Vec<String> {
        rows.iter()
            .filter(|r| r.split(',').nth(2) == Some(m))
            .map(|r| r.replacen(&format!(",{m},"), ",", 1))
            .collect()
    };
    assert_eq!(of("ftg").len(), 3);
    assert_eq!(of("ftg"), of("ftg-again"), "{csv}");
    let md = std::fs::read_to_string(merged.join("sweep.md")).unwrap();
    assert!(md.contains("| ftg-again |"), "{md}");
    assert!(merged.join("sweep-beam-dropout.png").exists());
    // Without the rename the second run replaces the first's rows in place.
    let replaced = dir.path().join("replaced");
    run_ok(
        eval_bin()
            .arg("--sweep-merge") // the flat spelling of before, still read
            .arg(&both)
            .arg(&again)
            .arg("--out")
            .arg(&replaced),
    );
    assert_eq!(
        std::fs::read_to_string(replaced.join("sweep.csv")).unwrap(),
        std::fs::read_to_string(both.join("sweep.csv")).unwrap()
    );
    for (arg, needle) in [
        (format!("{}@teb=x", again.display()), "no method \"teb\""),
        (format!("{}@ftg", again.display()), "cannot read"),
        (format!("{}@ftg=", again.display()), "is not FROM=TO"),
        (
            both.join("sweep.md").display().to_string(),
            "is not a sweep's sweep-trials.json",
        ),
    ] {
        let o = eval_bin()
            .arg("merge")
            .arg(&arg)
            .arg("--out")
            .arg(dir.path().join("bad"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(needle), "{arg}: {err}");
    }
}

/// The clearance sweep runs each tier of a sweep benchmark as its own point: here one
/// instance of each tier × realization cell, so two a point. Seed replay reaches every
/// goal down to extreme's 2 cm (the generator's guarantee), and the fine Hybrid A*
/// variant is accepted by name and runs on the same instances.
#[test]
fn the_clearance_sweep_runs_each_tier_of_the_sweep_benchmark() {
    use deadend_common::world::generator::benchmark_specs_of;
    use deadend_common::world::scenario::Tier;
    let dir = tempfile::tempdir().unwrap();
    let specs: Vec<_> = benchmark_specs_of(20_251_213, 0, &Tier::ALL)
        .into_iter()
        .enumerate()
        .filter(|(k, _)| k % 30 == 0)
        .map(|(_, s)| s)
        .collect();
    let scenarios = generate_all(&specs, &GeneratorConfig::default()).unwrap();
    assert_eq!(scenarios.len(), 10);
    std::fs::write(
        dir.path().join("scenarios.json"),
        deadend_common::world::scenario_io::to_json(scenarios),
    )
    .unwrap();
    let out = dir.path().join("out");
    run_ok(
        eval_bin()
            .args([
                "sweep",
                "clearance",
                "--method",
                "seed-replay,hybrid-astar-fine",
                "--no-progress",
            ])
            .arg("--benchmark")
            .arg(dir.path())
            .arg("--out")
            .arg(&out),
    );
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 10, "{csv}");
    for r in &rows {
        assert!(r.starts_with("clearance,"), "{r}");
        assert_eq!(r.split(',').nth(3), Some("2"), "{r}");
        if r.contains(",seed-replay,") {
            assert_eq!(r.split(',').nth(4), Some("2"), "seed replay escapes: {r}");
        }
    }
    let md = std::fs::read_to_string(out.join("sweep.md")).unwrap();
    assert!(
        md.contains("0.020 (extreme)") && md.contains("0.130 (easy)"),
        "{md}"
    );
    let png = std::fs::read(out.join("sweep-clearance.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
}

/// Ranked for a robot, a checkpoint's score is the worse of the ideal robot's and the
/// robot's on the same slice, both shown; a selection for a robot records that worse
/// score as the final one.
#[test]
fn ranking_and_selecting_for_a_robot_keep_the_worse_of_ideal_and_robot() {
    let dir = tempfile::tempdir().unwrap();
    // A policy trained on the ideal robot alone, for which the profile is harder (the
    // shipped one, trained for both, can score them alike on 30 instances).
    let pretrained =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/pretrained-tight");
    let out = dir.path().join("ranking");
    let stdout = run_ok(
        eval_bin()
            .arg("rank")
            .arg(&pretrained)
            .args(["--instances", "30", "--conditions", "robot", "--out"])
            .arg(&out),
    );
    assert!(stdout.contains("ideal % | robot % |"), "{stdout}");
    let ranked: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("ranking.json")).unwrap()).unwrap();
    let row = &ranked[0];
    let rate = |k: &str| row[k]["success_rate"].as_f64().unwrap();
    assert_eq!(rate("score"), rate("ideal").min(rate("robot")), "{row}");
    assert!(
        rate("robot") < rate("ideal"),
        "the profile is harder: {row}"
    );

    // The selection, on a run folder holding a copy of the shipped policy.
    let run = dir.path().join("learner");
    let ckpt = run.join("step-000000100");
    std::fs::create_dir_all(&ckpt).unwrap();
    for f in ["model.safetensors", "meta.json"] {
        std::fs::copy(pretrained.join(f), ckpt.join(f)).unwrap();
    }
    let select = |conditions: &str| {
        let stdout = run_ok(eval_bin().arg("select").arg(&run).args([
            "--instances",
            "30",
            "--top",
            "1",
            "--conditions",
            conditions,
        ]));
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(ckpt.join("meta.json")).unwrap())
                .unwrap();
        let selection: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("selection.json")).unwrap())
                .unwrap();
        (
            meta["final_score"].as_f64().unwrap(),
            selection[0].clone(),
            stdout,
        )
    };
    let (ideal, alone, alone_out) = select("ideal");
    let (robot, both, both_out) = select("robot");
    assert!(robot < ideal, "ideal {ideal}, robot {robot}");
    // Selected for the robot, both scores are kept and shown beside the worse one.
    let rate = |row: &serde_json::Value, k: &str| row[k]["success_rate"].as_f64().unwrap();
    assert_eq!(rate(&both, "selection"), robot, "{both}");
    assert_eq!(rate(&both, "ideal"), ideal, "{both}");
    assert_eq!(
        rate(&both, "selection"),
        rate(&both, "ideal").min(rate(&both, "robot"))
    );
    assert!(
        both_out.contains("ideal % (collisions) | robot % (collisions) |"),
        "{both_out}"
    );
    assert!(
        alone.get("robot").is_none() && alone.get("ideal").is_none(),
        "{alone}"
    );
    assert!(!alone_out.contains("robot %"), "{alone_out}");
}
