//! Generator guarantees: every instance is escapable by its own seed controls, the
//! robot fits the virtual car with margin, curvature stays within the virtual car's
//! limit, cylinder gaps block the robot everywhere but the exit, exactly one opening,
//! determinism, and disjoint training/benchmark streams.

use deadend_common::sim::env::EnvConfig;
use deadend_common::sim::kinematics::Command;
use deadend_common::world::generator::{
    BENCHMARK_GENERATIONS, GeneratorConfig, GeneratorError, InstanceSpec, benchmark_specs,
    benchmark_specs_of, containment_margin, generate_all, generate_all_counted, generate_detailed,
    instance_specs, seed_path::SeedPath, seed_path::densify, virtual_footprint,
};
use deadend_common::world::scenario::{ExitDirection, Realization, Scenario, Style, Tier};
use deadend_common::world::scenario_io;
use deadend_common::world::seeds::BENCHMARK_SEED;
use deadend_common::world::seeds::Stream;
use deadend_common::world::tier_report::{Drawn, TierReport};
use deadend_common::world::verify::replay;
use sha2::{Digest, Sha256};
use std::collections::HashSet;

fn training(count: usize, master: u64) -> Vec<Scenario> {
    let cfg = GeneratorConfig::default();
    generate_all(
        &instance_specs(Stream::Training, master, 0, count, None, None, &cfg),
        &cfg,
    )
    .unwrap()
}

fn seed_path_of(s: &Scenario) -> SeedPath {
    SeedPath {
        poses: s.seed_trajectory.iter().map(|p| p.pose()).collect(),
        commands: s
            .controls
            .iter()
            .map(|c| Command::new(c.v, c.steer))
            .collect(),
    }
}

/// 300 training instances (all tiers, realizations, styles, exits): each replays to its
/// goal with no collision, and the replayed poses equal the stored seed poses exactly.
#[test]
fn training_instances_are_all_escapable() {
    let scenarios = training(300, 2024);
    let mut cells = HashSet::new();
    for s in &scenarios {
        cells.insert((s.tier, s.realization, s.style, s.exit_direction));
        let r = replay(s, &EnvConfig::default());
        assert!(r.feasible(), "{}: {r:?}", s.id);
        assert_eq!(r.max_deviation, 0.0, "{}: replay left the seed path", s.id);
    }
    assert_eq!(
        cells.len(),
        24,
        "every tier × realization × style × exit appears"
    );
}

#[test]
fn robot_fits_virtual_car_with_stated_margin_and_clearance() {
    let cfg = GeneratorConfig::default();
    // Stated margins (docs/generator.md): containment 0.025 m for hard, 0.05 medium,
    // 0.075 easy (the longitudinal one binds), plus `inflation` to the envelope.
    let expect = [
        (Tier::Easy, 0.075),
        (Tier::Medium, 0.05),
        (Tier::Hard, 0.025),
    ];
    for (tier, m) in expect {
        let got = containment_margin(&cfg.robot, &tier.virtual_car());
        assert!((got - m).abs() < 1e-12, "{tier:?}: {got}");
    }
    for s in training(90, 77) {
        let car = s.virtual_car;
        for p in densify(&s.robot, &seed_path_of(&s), 0.01) {
            let robot_box = s.robot.footprint(&p);
            let car_box = virtual_footprint(&s.robot, &car, &p, 0.0);
            // Every robot corner lies inside the virtual car with the stated margin.
            for c in robot_box.corners() {
                let inset = car_box.inflated(-containment_margin(&s.robot, &car) + 1e-9);
                assert!(
                    inset.contains_point(c),
                    "{}: corner outside the virtual car",
                    s.id
                );
            }
        }
        assert!(
            s.seed_clearance >= cfg.min_clearance,
            "{}: {}",
            s.id,
            s.seed_clearance
        );
    }
}

#[test]
fn seed_curvature_within_virtual_car_limit_and_commands_in_range() {
    for s in training(120, 5) {
        let kmax = s.virtual_car.max_curvature();
        for c in &s.controls {
            assert!(c.v.abs() <= 1.0 && c.steer.abs() <= 1.0);
            let kappa = s.robot.curvature(c.steer);
            assert!(
                kappa.abs() <= kmax * (1.0 + 1e-6),
                "{}: κ {kappa} > {kmax}",
                s.id
            );
        }
        // The exit run drives in the instance's exit direction.
        let exit = &s.controls[s.exit_control_index..];
        assert!(!exit.is_empty());
        let sign = s.exit_direction.sign();
        assert!(
            exit.iter().all(|c| c.v * sign > 0.0 && c.steer == 0.0),
            "{}",
            s.id
        );
        // Styles: turning changes direction at least twice; corridor at most twice.
        let switches = s
            .controls
            .windows(2)
            .filter(|w| w[0].v.signum() != w[1].v.signum())
            .count();
        match s.style {
            Style::Turning => assert!(switches >= 2, "{}: {switches}", s.id),
            Style::Corridor => assert!(switches <= 2, "{}: {switches}", s.id),
        }
    }
}

/// Cylinder realizations: every gap between neighbouring posts along the boundary is
/// narrower than the robot, except across the exit, which is wider than the exit strip.
#[test]
fn cylinder_gaps_block_the_robot_except_the_exit() {
    let cfg = GeneratorConfig::default();
    let specs = instance_specs(
        Stream::Training,
        31,
        0,
        150,
        None,
        Some(Realization::Cylinder),
        &cfg,
    );
    for spec in specs {
        let (s, detail) = generate_detailed(&spec, &cfg).unwrap();
        assert!(s.obstacles.walls.is_empty());
        let width = s.robot.width;
        let mut wide = 0;
        for run in &detail.cylinder_runs {
            for w in run.windows(2) {
                let gap = (w[0].center() - w[1].center()).norm() - w[0].radius - w[1].radius;
                assert!(gap < width, "{}: gap {gap} between posts", s.id);
                assert!(gap <= cfg.cylinder.spacing_max - 2.0 * cfg.cylinder.radius + 1e-9);
            }
        }
        // The outer ring is split once, at the exit: its run's two ends face each other
        // across the opening, and that opening is at least the exit strip's width.
        let outer = &detail.cylinder_runs[0];
        let (a, b) = (outer.first().unwrap(), outer.last().unwrap());
        let opening = (a.center() - b.center()).norm() - a.radius - b.radius;
        if opening >= width {
            wide += 1;
        }
        assert_eq!(wide, 1, "{}: exit opening {opening}", s.id);
        assert!(
            opening >= s.exit.width - 0.02,
            "{}: opening {opening} < strip {}",
            s.id,
            s.exit.width
        );
    }
}

/// Walls: the boundary is continuous except at the exit. Every wall endpoint is shared
/// with a neighbour but for the two that bound the exit.
#[test]
fn walls_leave_exactly_one_opening() {
    let cfg = GeneratorConfig::default();
    let specs = instance_specs(
        Stream::Training,
        32,
        0,
        150,
        None,
        Some(Realization::Wall),
        &cfg,
    );
    for s in generate_all(&specs, &cfg).unwrap() {
        let ends: Vec<_> = s
            .obstacles
            .walls
            .iter()
            .flat_map(|w| {
                let b = w.as_box();
                let ax = deadend_common::Vec2::from_angle(w.yaw)
                    .scale(w.length / 2.0 - w.thickness / 2.0);
                [b.center - ax, b.center + ax]
            })
            .collect();
        let lonely = ends
            .iter()
            .enumerate()
            .filter(|(i, p)| {
                !ends
                    .iter()
                    .enumerate()
                    .any(|(j, q)| j != *i && (**p - *q).norm() < 1e-6)
            })
            .count();
        assert_eq!(lonely, 2, "{}: {lonely} free wall ends", s.id);
    }
}

#[test]
fn same_seed_gives_byte_identical_scenarios() {
    let a = scenario_io::to_json(training(40, 99));
    let b = scenario_io::to_json(training(40, 99));
    assert_eq!(a, b);
    assert_ne!(a, scenario_io::to_json(training(40, 100)));
}

#[test]
fn training_and_benchmark_streams_are_disjoint() {
    // The same numbers in the two streams give different instances.
    let cfg = GeneratorConfig::default();
    let bench = benchmark_specs(7, 0);
    let mut as_training: Vec<InstanceSpec> = bench.clone();
    for s in &mut as_training {
        s.stream = Stream::Training;
    }
    let b = generate_all(&bench[..12], &cfg).unwrap();
    let t = generate_all(&as_training[..12], &cfg).unwrap();
    for (x, y) in b.iter().zip(&t) {
        assert_ne!(x.start, y.start);
        assert_ne!(x.controls, y.controls);
        assert!(x.id.starts_with("benchmark-") && y.id.starts_with("training-"));
    }
}

#[test]
fn benchmark_design_is_balanced() {
    let specs = benchmark_specs(20251213, 3);
    assert_eq!(specs.len(), 180);
    for tier in Tier::PAPER {
        for real in Realization::ALL {
            let cell: Vec<_> = specs
                .iter()
                .filter(|s| s.tier == tier && s.realization == real)
                .collect();
            assert_eq!(cell.len(), 30);
            let turning = cell.iter().filter(|s| s.style == Style::Turning).count();
            let reverse = cell
                .iter()
                .filter(|s| s.exit == ExitDirection::Reverse)
                .count();
            assert_eq!(turning, 15);
            assert_eq!(reverse, 14);
        }
    }
    let idx: HashSet<u64> = specs.iter().map(|s| s.index).collect();
    assert_eq!(idx.len(), 180);
}

/// Output does not depend on how many threads generate it.
#[test]
fn output_is_independent_of_thread_count() {
    let cfg = GeneratorConfig::default();
    let specs = instance_specs(Stream::Training, 404, 0, 24, None, None, &cfg);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| scenario_io::to_json(generate_all(&specs, &cfg).unwrap()))
    };
    assert_eq!(run(1), run(3));
}

/// The default benchmark is byte for byte what every table in docs/results.md was measured
/// on: the SHA-256 of its five generations' scenarios.json, concatenated.
#[test]
fn the_default_benchmark_is_pinned() {
    let cfg = GeneratorConfig::default();
    let mut hash = Sha256::new();
    for g in 0..BENCHMARK_GENERATIONS {
        let specs = benchmark_specs(BENCHMARK_SEED, g);
        hash.update(scenario_io::to_json(generate_all(&specs, &cfg).unwrap()));
    }
    let hex: String = hash.finalize().iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(
        hex,
        "41d59efc1c77152405a58954028f2491f08b4737777d5983915cc808fd5164ac"
    );
}

/// The sweep's generation starts with the default one's 180 specs and adds 60 of each
/// new tier in the same design; the training stream never draws the new tiers.
#[test]
fn the_sweep_extends_the_benchmark_and_training_stays_on_the_paper_tiers() {
    let default = benchmark_specs(BENCHMARK_SEED, 2);
    let sweep = benchmark_specs_of(BENCHMARK_SEED, 2, &Tier::ALL);
    assert_eq!(sweep.len(), 300);
    assert_eq!(&sweep[..180], &default[..]);
    for tier in [Tier::Tight, Tier::Extreme] {
        for real in Realization::ALL {
            let cell: Vec<_> = sweep
                .iter()
                .filter(|s| s.tier == tier && s.realization == real)
                .collect();
            assert_eq!(cell.len(), 30, "{tier:?} {real:?}");
            assert_eq!(
                cell.iter().filter(|s| s.style == Style::Turning).count(),
                15
            );
            assert_eq!(
                cell.iter()
                    .filter(|s| s.exit == ExitDirection::Reverse)
                    .count(),
                14
            );
        }
    }
    let cfg = GeneratorConfig::default();
    let drawn = instance_specs(Stream::Training, 9, 0, 3000, None, None, &cfg);
    assert!(drawn.iter().all(|s| Tier::PAPER.contains(&s.tier)));
}

/// Tight and extreme instances keep the guarantee: every seed replays to the goal on
/// the real footprint with LiDAR and collisions on, its clearance at or above the
/// tier's floor, the robot inside the virtual car; and the tiers leave the clearance
/// they state (4 and 2 cm per side).
#[test]
fn tight_and_extreme_instances_are_escapable_at_their_floor() {
    let cfg = GeneratorConfig::default();
    let (side, end) = cfg.tier_clearance(Tier::Hard);
    assert!((side - 0.08).abs() < 1e-12 && (end - 0.065).abs() < 1e-12);
    let (side, end) = cfg.tier_clearance(Tier::Tight);
    assert!((side - 0.04).abs() < 1e-12 && (end - 0.025).abs() < 1e-12);
    let (side, end) = cfg.tier_clearance(Tier::Extreme);
    assert!((side - 0.02).abs() < 1e-12 && (end - 0.02).abs() < 1e-12);
    let specs: Vec<InstanceSpec> = benchmark_specs_of(BENCHMARK_SEED, 0, &Tier::ALL)
        .into_iter()
        .filter(|s| s.tier >= Tier::Tight)
        .step_by(5)
        .collect();
    let counted = generate_all_counted(&specs, &cfg).unwrap();
    for (s, _) in &counted {
        let r = replay(s, &EnvConfig::default());
        assert!(r.feasible(), "{}: {r:?}", s.id);
        assert_eq!(r.max_deviation, 0.0, "{}", s.id);
        assert!(
            s.seed_clearance >= cfg.margins(s.tier).min_clearance,
            "{}: {}",
            s.id,
            s.seed_clearance
        );
        assert!(containment_margin(&s.robot, &s.virtual_car) > 0.0);
    }
    let drawn: Vec<Drawn> = counted.iter().map(|(s, d)| Drawn::of(s, *d)).collect();
    let report = TierReport::of(&cfg, &drawn);
    assert_eq!(report.tiers.len(), 2);
    for line in &report.tiers {
        assert_eq!(line.instances, 12);
        assert_eq!(line.corridor + line.turning, 12);
        assert!(line.redraw_rate >= 0.0 && line.redraw_rate < 1.0);
        assert!(line.seed_clearance_min >= line.min_clearance_floor);
    }
    assert!(
        report
            .table()
            .contains("| extreme | 0.020 | 0.020 | 0.005 | 12 |")
    );
}

/// A tier whose virtual car turns tighter than the robot can is refused up front, by
/// name, not after 500 futile draws.
#[test]
fn a_virtual_car_the_robot_cannot_follow_is_refused() {
    let mut cfg = GeneratorConfig::default();
    cfg.robot.wheelbase = 0.3;
    let spec = benchmark_specs_of(BENCHMARK_SEED, 0, &Tier::ALL)
        .into_iter()
        .find(|s| s.tier == Tier::Extreme)
        .unwrap();
    let err = generate_detailed(&spec, &cfg).unwrap_err();
    assert!(
        matches!(
            err,
            GeneratorError::CurvatureBeyondRobot {
                tier: "extreme",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("wheelbase"), "{err}");
}
