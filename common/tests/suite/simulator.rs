//! Simulator behaviour: kinematics, LiDAR against analytic cases, collisions, rewards,
//! episode ends, observation contents, determinism, vectorised auto-reset.

use deadend_common::geometry::{OrientedBox, Pose, Vec2};
use deadend_common::sim::env::{DeadEndEnv, EnvConfig, Task};
use deadend_common::sim::kinematics::{Command, RobotSpec, integrate_arc};
use deadend_common::sim::lidar::{Lidar, LidarSpec};
use deadend_common::sim::observation::{
    GOAL_COS, GOAL_DISTANCE, GOAL_SIN, OBS_DIM, PREV_OMEGA, PREV_V,
};
use deadend_common::sim::obstacles::{Cylinder, ObstacleField, Obstacles, Wall};
use deadend_common::sim::reward::{RewardConfig, RewardKind};
use deadend_common::sim::vec_env::VecEnv;
use proptest::prelude::*;
use std::f64::consts::{PI, TAU};
use std::sync::Arc;

fn test_rng() -> rand_xoshiro::Xoshiro256PlusPlus {
    use rand::SeedableRng;
    rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(42)
}

fn noiseless() -> LidarSpec {
    LidarSpec {
        noise_std: 0.0,
        ..LidarSpec::default()
    }
}

fn wall(a: Vec2, b: Vec2, thickness: f64) -> Wall {
    let d = b - a;
    let m = a + d.scale(0.5);
    Wall {
        x: m.x,
        y: m.y,
        yaw: d.y.atan2(d.x),
        length: d.norm(),
        thickness,
        height: 0.6,
    }
}

fn task(obstacles: Obstacles, start: Pose, goal: Vec2) -> Arc<Task> {
    Arc::new(Task {
        start,
        goal,
        field: ObstacleField::new(&obstacles),
        conditions_scale: 1.0,
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// ẏ cos θ − ẋ sin θ = 0 along every arc: the velocity at any point of a step,
    /// by central differences, has no component across the heading.
    #[test]
    fn no_lateral_slip(v in -1.0f64..1.0, steer in -1.0f64..1.0, theta in -PI..PI, frac in 0.05f64..0.95) {
        let robot = RobotSpec::default();
        let tw = robot.twist(Command::new(v, steer));
        let p0 = Pose::new(0.3, -0.2, theta);
        let h = 1e-6;
        let t = frac * robot.dt;
        let a = integrate_arc(&p0, tw.v, tw.omega, t - h);
        let b = integrate_arc(&p0, tw.v, tw.omega, t + h);
        let mid = integrate_arc(&p0, tw.v, tw.omega, t);
        let (xd, yd) = ((b.x - a.x) / (2.0 * h), (b.y - a.y) / (2.0 * h));
        let lateral = yd * mid.theta.cos() - xd * mid.theta.sin();
        prop_assert!(lateral.abs() < 1e-6, "lateral speed {lateral}");
        // and the speed along the heading is v
        let along = xd * mid.theta.cos() + yd * mid.theta.sin();
        prop_assert!((along - tw.v).abs() < 1e-6);
    }

    /// The simulator's footprint-vs-wall queries (parry2d-f64 underneath) and its own
    /// footprint-vs-disc code agree with parry's distance on the same shapes: for the
    /// discs an independent check of our code, for the walls of how the field places
    /// and sizes them.
    #[test]
    fn collision_tests_agree_with_parry(
        x in -1.0f64..1.0, y in -1.0f64..1.0, yaw in -PI..PI,
        ox in -1.0f64..1.0, oy in -1.0f64..1.0, oyaw in -PI..PI,
        hl in 0.005f64..0.6, hw in 0.005f64..0.3, r in 0.01f64..0.3,
    ) {
        use parry2d_f64::math::{Isometry, Vector};
        use parry2d_f64::shape::{Ball, Cuboid};
        let robot = RobotSpec::default();
        let fp = robot.footprint(&Pose::new(x, y, yaw));
        let other = OrientedBox { center: Vec2::new(ox, oy), yaw: oyaw, half_length: hl, half_width: hw };
        let iso = |b: &OrientedBox| Isometry::new(Vector::new(b.center.x, b.center.y), b.yaw);
        let c1 = Cuboid::new(Vector::new(fp.half_length, fp.half_width));
        let c2 = Cuboid::new(Vector::new(hl, hw));
        let d = parry2d_f64::query::distance(&iso(&fp), &c1, &iso(&other), &c2).unwrap();
        let wall = Wall { x: ox, y: oy, yaw: oyaw, length: 2.0 * hl, thickness: 2.0 * hw, height: 0.6 };
        let field = ObstacleField::new(&Obstacles { walls: vec![wall], cylinders: vec![] });
        let ours = field.clearance(&fp);
        prop_assert!((d - ours).abs() < 1e-4, "parry {d} ours {ours}");
        if d > 1e-4 { prop_assert!(!field.collides(&fp)); }
        if d == 0.0 { prop_assert!(field.collides(&fp)); }
        let ball = Ball::new(r);
        let bi = Isometry::new(Vector::new(ox, oy), 0.0);
        let db = parry2d_f64::query::distance(&iso(&fp), &c1, &bi, &ball).unwrap();
        let ours_b = (fp.distance_to_point(Vec2::new(ox, oy)) - r).max(0.0);
        prop_assert!((db - ours_b).abs() < 1e-4, "parry {db} ours {ours_b}");
    }
}

/// Path curvature never exceeds tan(δ_max)/H, whatever the command.
#[test]
fn curvature_bounded_by_steering_limit() {
    let robot = RobotSpec::default();
    let bound = robot.max_steer.tan() / robot.wheelbase;
    for i in -100..=100 {
        let steer = i as f64 / 50.0; // includes out-of-range commands, which are clamped
        for v in [-1.0, -0.3, 0.4, 1.0] {
            let tw = robot.twist(Command::new(v, steer).sanitized());
            assert!((tw.omega / tw.v).abs() <= bound + 1e-12);
        }
    }
}

/// From the centre of a circular room of radius R (720 thin wall boxes), every beam
/// reads R − t/2 (the inner face), up to the polygon's chord error.
#[test]
fn lidar_in_circular_room() {
    let (radius, n, t) = (2.0, 720, 0.01);
    let walls: Vec<Wall> = (0..n)
        .map(|k| {
            let a = Vec2::from_angle(k as f64 * TAU / n as f64).scale(radius);
            let b = Vec2::from_angle((k + 1) as f64 * TAU / n as f64).scale(radius);
            wall(a, b, t)
        })
        .collect();
    let field = ObstacleField::new(&Obstacles {
        walls,
        cylinders: vec![],
    });
    let spec = noiseless();
    let mut lidar = Lidar::new(spec);
    // The sensor sits mount_x ahead of the rear axle: put the sensor at the origin.
    let pose = Pose::new(-spec.mount_x, 0.0, 0.0);
    let scan = lidar.scan(&field, &pose, &mut test_rng());
    assert_eq!(scan.ranges.len(), 360);
    let chord_err = radius * (1.0 - (PI / n as f64).cos());
    for (i, r) in scan.ranges.iter().enumerate() {
        let expect = radius - t / 2.0;
        assert!(
            (*r as f64 - expect).abs() <= chord_err + 1e-5,
            "beam {i}: {r} vs {expect}"
        );
    }
}

/// A single wall perpendicular to the +x axis at distance D, seen from a robot rotated
/// by φ: beam k looks at world angle φ + k°, so the beam pointing along +x is k = −φ,
/// and beam k reads (D − t/2)/cos(angle off the normal) while it still hits the wall.
#[test]
fn lidar_single_wall_known_distance_and_angle() {
    let (d, t, half) = (1.5, 0.02, 3.0);
    let field = ObstacleField::new(&Obstacles {
        walls: vec![wall(Vec2::new(d, -half), Vec2::new(d, half), t)],
        cylinders: vec![],
    });
    let spec = noiseless();
    let mut lidar = Lidar::new(spec);
    let phi_deg = 30.0f64;
    let phi = phi_deg.to_radians();
    // Sensor at the origin with heading φ.
    let pose = Pose::new(-spec.mount_x * phi.cos(), -spec.mount_x * phi.sin(), phi);
    let scan = lidar.scan(&field, &pose, &mut test_rng());
    let face = d - t / 2.0;
    for (k, r) in scan.ranges.iter().enumerate() {
        let world = phi + (k as f64).to_radians();
        let off = deadend_common::geometry::wrap_angle(world);
        let hit_y = face * off.tan();
        if off.abs() < PI / 2.0 - 1e-6 && hit_y.abs() < half - 0.05 {
            let expect = face / off.cos();
            assert!(
                (*r as f64 - expect).abs() < 1e-4,
                "beam {k}: {r} vs {expect}"
            );
        } else if off.abs() > PI / 2.0 + 0.01 {
            assert!(
                r.is_infinite(),
                "beam {k} looks away from the wall but read {r}"
            );
        }
    }
    // The beam straight at the wall (world angle 0) is beam 360 − 30 = 330.
    assert!((scan.ranges[330] as f64 - face).abs() < 1e-6);
}

/// A post seen head-on reads centre distance − radius; noise has the configured spread.
#[test]
fn lidar_cylinder_and_noise() {
    let field = ObstacleField::new(&Obstacles {
        walls: vec![],
        cylinders: vec![Cylinder {
            x: 2.0,
            y: 0.0,
            radius: 0.1,
            height: 0.6,
        }],
    });
    let spec = noiseless();
    let mut lidar = Lidar::new(spec);
    let pose = Pose::new(-spec.mount_x, 0.0, 0.0);
    let scan = lidar.scan(&field, &pose, &mut test_rng());
    assert!((scan.ranges[0] as f64 - 1.9).abs() < 1e-6);
    assert!(scan.ranges[180].is_infinite());
    let noisy = LidarSpec {
        noise_std: 0.01,
        ..spec
    };
    let mut lidar = Lidar::new(noisy);
    let mut rng = test_rng();
    let samples: Vec<f64> = (0..4000)
        .map(|_| lidar.scan(&field, &pose, &mut rng).ranges[0] as f64 - 1.9)
        .collect();
    let mean = samples.iter().sum::<f64>() / samples.len() as f64;
    let sd =
        (samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / samples.len() as f64).sqrt();
    assert!(mean.abs() < 1e-3, "noise mean {mean}");
    assert!((sd - 0.01).abs() < 1e-3, "noise sd {sd}");
}

fn boxed_in_front(gap: f64) -> Obstacles {
    // A wall across the robot's path `gap` metres ahead of its front bumper.
    let robot = RobotSpec::default();
    let front = robot.length - robot.rear_overhang;
    let x = front + gap + 0.005;
    Obstacles {
        walls: vec![wall(Vec2::new(x, -1.0), Vec2::new(x, 1.0), 0.01)],
        cylinders: vec![],
    }
}

/// At the origin facing +x, a wall 0.05 m ahead of the bumper, the goal behind; reset.
fn facing_a_wall(cfg: EnvConfig) -> DeadEndEnv {
    let t = task(
        boxed_in_front(0.05),
        Pose::new(0.0, 0.0, 0.0),
        Vec2::new(-5.0, 0.0),
    );
    let mut env = DeadEndEnv::new(t, cfg);
    env.reset(0);
    env
}

#[test]
fn blocked_step_keeps_pose_counts_and_pays() {
    let mut env = facing_a_wall(EnvConfig {
        lidar: noiseless(),
        reward: RewardConfig::paper(),
        ..EnvConfig::default()
    });
    // 0.1 m forward would pass through the wall 0.05 m ahead: blocked.
    let r = env.step([1.0, 0.0]);
    assert!(r.info.collided);
    assert_eq!(r.info.collisions, 1);
    assert_eq!(env.pose(), Pose::new(0.0, 0.0, 0.0));
    // paper reward: −100 + |v| + |ω| + v cos θ, goal behind (θ = π)
    assert!(
        (r.reward - (-100.0 + 1.0 + 0.0 - 1.0)).abs() < 1e-9,
        "{}",
        r.reward
    );
    assert!(!r.terminated);
    // Reversing is free.
    let r = env.step([-1.0, 0.0]);
    assert!(!r.info.collided);
    assert!((env.pose().x + 0.1).abs() < 1e-12);
    // Nine more blocked steps: the 10th collision is a crash that pays −500.
    env.reset(0);
    for k in 1..=10 {
        let r = env.step([1.0, 0.0]);
        assert_eq!(r.info.collisions, k);
        if k < 10 {
            assert!(!r.terminated && !r.info.crashed);
        } else {
            assert!(r.terminated && r.info.crashed && !r.truncated);
            assert!(
                (r.reward - (-500.0 + 1.0 - 1.0)).abs() < 1e-9,
                "{}",
                r.reward
            );
        }
    }
}

#[test]
fn the_odometry_observation_reads_no_motion_after_a_blocked_step() {
    use deadend_common::sim::observation::Variant;
    let run = |observation: Variant| {
        let mut env = facing_a_wall(EnvConfig {
            lidar: noiseless(),
            observation,
            ..EnvConfig::default()
        });
        let moved = env.step([-0.5, 0.0]);
        let blocked = env.step([1.0, 0.0]);
        assert!(!moved.info.collided && blocked.info.collided);
        (moved, blocked)
    };
    let (paper_moved, paper_blocked) = run(Variant::Paper);
    let (odo_moved, odo_blocked) = run(Variant::Odometry);
    // A free step: both read the command that was executed.
    assert_eq!(paper_moved, odo_moved);
    assert!(paper_moved.obs[PREV_V] < 0.0);
    // A blocked step: the paper's repeats the command, odometry measured nothing.
    assert!(paper_blocked.obs[PREV_V] > 0.0);
    assert_eq!(
        (odo_blocked.obs[PREV_V], odo_blocked.obs[PREV_OMEGA]),
        (0.0, 0.0)
    );
    // Nothing else differs: same pose, scan, reward and counts.
    assert_eq!(paper_blocked.obs[..PREV_V], odo_blocked.obs[..PREV_V]);
    assert_eq!(paper_blocked.info, odo_blocked.info);
    assert_eq!(paper_blocked.reward, odo_blocked.reward);
}

/// The minima variant reads the same scan as odometry's (same noise draws, same
/// dynamics): each pair of its 9-beam minima holds the 18-beam bin's minimum, and the
/// goal and motion slots are odometry's.
#[test]
fn the_minima_observation_splits_each_bin_and_keeps_the_rest() {
    use deadend_common::sim::observation::{GOAL_DISTANCE, LIDAR_BINS, OBS_DIM, Variant};
    let run = |observation: Variant| {
        let mut env = facing_a_wall(EnvConfig {
            observation,
            ..EnvConfig::default()
        });
        let mut seen = vec![env.reset(3)];
        seen.extend([[-0.5, 0.2], [1.0, 0.0], [0.3, -1.0]].map(|a| env.step(a).obs));
        seen
    };
    let (odo, fine) = (run(Variant::Odometry), run(Variant::Minima));
    for (o, f) in odo.iter().zip(&fine) {
        for b in 0..LIDAR_BINS {
            assert_eq!(o[b], f[2 * b].min(f[2 * b + 1]), "bin {b}");
            assert!(o[LIDAR_BINS + b] >= f[2 * b].max(f[2 * b + 1]));
        }
        assert_eq!(o[GOAL_DISTANCE..OBS_DIM], f[GOAL_DISTANCE..OBS_DIM]);
    }
    // Not the paper's layout: somewhere a 9-beam minimum differs from its neighbour's.
    assert!(
        fine.iter()
            .any(|f| (0..LIDAR_BINS).any(|b| f[2 * b] != f[2 * b + 1]))
    );
}

#[test]
fn the_contact_observation_counts_blocked_steps_where_odometry_repeats_itself() {
    use deadend_common::sim::observation::{CONTACTS, PAPER_DIM, Variant};
    let run = |observation: Variant| {
        let mut env = facing_a_wall(EnvConfig {
            lidar: noiseless(),
            observation,
            ..EnvConfig::default()
        });
        let first = env.reset(0);
        let blocked: Vec<_> = (0..3).map(|_| env.step([1.0, 0.0]).obs).collect();
        (first, blocked)
    };
    let (odo_first, odo) = run(Variant::Odometry);
    let (contact_first, contact) = run(Variant::Contact);
    // With 45 numbers a blocked step from rest looks like the start: a deterministic
    // policy answers it with the command that was blocked, again and again.
    assert_eq!(odo_first, odo[0]);
    assert_eq!(odo[0], odo[1]);
    assert_eq!(
        odo_first[CONTACTS], 0.0,
        "narrower layouts leave the slot zero"
    );
    // The contact variant's 46th number is k / K after the k-th blocked step.
    assert_eq!(contact_first[CONTACTS], 0.0);
    for (k, obs) in contact.iter().enumerate() {
        assert_eq!(obs[CONTACTS], (k + 1) as f32 / 10.0);
        assert_eq!(obs[..PAPER_DIM], odo[k][..PAPER_DIM]);
    }
    assert_eq!(Variant::Contact.dim(), PAPER_DIM + 1);
}

/// The clearance variant bins each range less the body's own extent along its beam:
/// 5 cm from the bumper reads 0.05 straight ahead where the minima variant reads the
/// sensor's 0.21, and planners still get the raw scan.
#[test]
fn the_clearance_observation_measures_from_the_body_not_the_sensor() {
    use deadend_common::sim::observation::{
        GOAL_DISTANCE, MINIMA_BINS, PAPER_DIM, RANGE_CLIP, Variant, body_ranges,
    };
    let run = |observation: Variant| {
        let mut env = facing_a_wall(EnvConfig {
            lidar: noiseless(),
            observation,
            ..EnvConfig::default()
        });
        let mut seen = vec![(env.reset(2), env.ranges().to_vec())];
        for a in [[-0.5, 0.3], [0.4, -1.0]] {
            let obs = env.step(a).obs;
            seen.push((obs, env.ranges().to_vec()));
        }
        seen
    };
    let (fine, clear) = (run(Variant::Minima), run(Variant::Clearance));
    let cfg = EnvConfig::default();
    let body = body_ranges(&cfg.robot, cfg.lidar.mount_x, cfg.lidar.beams);
    assert!((fine[0].0[0] - 0.21).abs() < 1e-5, "{}", fine[0].0[0]);
    assert!((clear[0].0[0] - 0.05).abs() < 1e-5, "{}", clear[0].0[0]);
    for ((f, f_ranges), (c, ranges)) in fine.iter().zip(&clear) {
        assert_eq!(f_ranges, ranges, "the raw scan is the same for both");
        for bin in 0..MINIMA_BINS {
            let want = (9 * bin..9 * bin + 9)
                .map(|i| (ranges[i] - body[i]).clamp(0.0, RANGE_CLIP))
                .fold(RANGE_CLIP, f32::min);
            assert_eq!(c[bin], want, "bin {bin}");
            assert!(
                c[bin] <= f[bin],
                "bin {bin}: a clearance is never above its range"
            );
        }
        assert_eq!(c[GOAL_DISTANCE..PAPER_DIM], f[GOAL_DISTANCE..PAPER_DIM]);
    }
}

/// The minima-contact and clearance-contact variants are the minima and clearance
/// variants' 45 numbers and the contact variant's count, on the same blocked steps.
#[test]
fn the_contact_counting_scans_are_their_scans_with_the_count() {
    use deadend_common::sim::observation::{CONTACTS, PAPER_DIM, Variant};
    let run = |observation: Variant| {
        let mut env = facing_a_wall(EnvConfig {
            observation,
            ..EnvConfig::default()
        });
        let mut seen = vec![env.reset(5)];
        seen.extend((0..3).map(|_| env.step([1.0, 0.0]).obs));
        seen
    };
    let contact = run(Variant::Contact);
    for (scan, counting) in [
        (Variant::Minima, Variant::MinimaContact),
        (Variant::Clearance, Variant::ClearanceContact),
    ] {
        let (alone, both) = (run(scan), run(counting));
        for k in 0..both.len() {
            assert_eq!(
                both[k][..PAPER_DIM],
                alone[k][..PAPER_DIM],
                "{counting:?} step {k}"
            );
            assert_eq!(
                both[k][CONTACTS], contact[k][CONTACTS],
                "{counting:?} step {k}"
            );
        }
        assert_eq!(both[3][CONTACTS], 0.3, "three blocked steps of ten");
        assert_eq!(counting.dim(), PAPER_DIM + 1);
    }
    // The two scans differ, so the comparison above tells them apart.
    assert_ne!(
        run(Variant::Minima)[0][..40],
        run(Variant::Clearance)[0][..40]
    );
}

#[test]
fn corner_clipping_mid_step_is_a_collision() {
    // A thin post that the footprint passes over during the step but clears at both the
    // start and end poses: only the sub-step check catches it.
    let robot = RobotSpec::default();
    let front = robot.length - robot.rear_overhang;
    let post = Cylinder {
        x: front + 0.05,
        y: robot.width / 2.0 - 0.01,
        radius: 0.005,
        height: 0.6,
    };
    // End pose: moved 0.1 m forward; the post then lies inside the footprint's x range.
    let end = Pose::new(0.1, 0.0, 0.0);
    let fp_end = robot.footprint(&end);
    assert!(fp_end.intersects_circle(Vec2::new(post.x, post.y), post.radius));
    let t = task(
        Obstacles {
            walls: vec![],
            cylinders: vec![post],
        },
        Pose::default(),
        Vec2::new(5.0, 0.0),
    );
    let mut env = DeadEndEnv::new(t, EnvConfig::default());
    env.reset(0);
    assert!(env.step([1.0, 0.0]).info.collided);
}

#[test]
fn goal_terminates_and_step_limit_truncates() {
    let cfg = EnvConfig {
        lidar: noiseless(),
        reward: RewardConfig::paper(),
        ..EnvConfig::default()
    };
    // Goal 0.45 m straight ahead: after 3 steps of 0.1 m the distance is 0.15 ≤ 0.2.
    let t = task(Obstacles::default(), Pose::default(), Vec2::new(0.45, 0.0));
    // (reward config, per-step reward, reward of the step that reaches the goal)
    let cases = [
        (RewardConfig::paper(), 2.0, 502.0),    // |v| + v cos 0; + 500
        (RewardConfig::default(), 0.95, 10.95), // 10·0.1 − 0.05; + 10
    ];
    for (reward, per_step, last) in cases {
        let mut env = DeadEndEnv::new(t.clone(), EnvConfig { reward, ..cfg });
        env.reset(0);
        for _ in 0..2 {
            let r = env.step([1.0, 0.0]);
            assert!(!r.terminated && !r.truncated && !r.info.reached_goal);
            assert!((r.reward - per_step).abs() < 1e-9, "{}", r.reward);
        }
        let r = env.step([1.0, 0.0]);
        assert!(r.terminated && r.info.reached_goal && !r.truncated);
        assert!((r.reward - last).abs() < 1e-9, "{}", r.reward);
    }

    // Standing still never reaches the goal: truncated at exactly 500 steps.
    let mut env = DeadEndEnv::new(t, cfg);
    env.reset(0);
    for k in 1..=500 {
        let r = env.step([0.0, 0.3]);
        assert!(!r.terminated);
        assert_eq!(r.truncated, k == 500);
    }
}

#[test]
fn observation_contents_follow_the_state() {
    let cfg = EnvConfig {
        lidar: noiseless(),
        ..EnvConfig::default()
    };
    let t = task(boxed_in_front(0.5), Pose::default(), Vec2::new(0.0, 2.0));
    let mut env = DeadEndEnv::new(t, cfg);
    let obs = env.reset(0);
    assert_eq!(obs.len(), OBS_DIM);
    // Bin 0 (beams 0–17, ahead): the wall's inner face is 0.5 + (front − mount) ahead.
    let robot = RobotSpec::default();
    let face = robot.length - robot.rear_overhang + 0.5 - cfg.lidar.mount_x;
    assert!((obs[0] as f64 - face).abs() < 1e-5, "{}", obs[0]);
    // Bin 10 looks backwards at nothing: clipped to 4.
    assert_eq!(obs[10], 4.0);
    assert_eq!(obs[30], 4.0);
    assert!((obs[GOAL_DISTANCE] - 2.0).abs() < 1e-6);
    assert!(obs[GOAL_COS].abs() < 1e-6 && (obs[GOAL_SIN] - 1.0).abs() < 1e-6);
    assert_eq!((obs[PREV_V], obs[PREV_OMEGA]), (0.0, 0.0));
    let r = env.step([-0.5, 1.0]);
    let tw = robot.twist(Command::new(-0.5, 1.0));
    assert_eq!(r.obs[PREV_V], tw.v as f32);
    assert_eq!(r.obs[PREV_OMEGA], tw.omega as f32);
}

#[test]
fn progress_reward_cannot_be_farmed_by_circling() {
    let mk = |kind| EnvConfig {
        lidar: noiseless(),
        reward: RewardConfig {
            kind,
            ..RewardConfig::default()
        },
        ..EnvConfig::default()
    };
    let t = task(Obstacles::default(), Pose::default(), Vec2::new(6.0, 0.0));
    let mut returns = Vec::new();
    for kind in [RewardKind::Paper, RewardKind::Progress] {
        let mut env = DeadEndEnv::new(t.clone(), mk(kind));
        env.reset(0);
        let mut ret = 0.0;
        for _ in 0..500 {
            let r = env.step([1.0, 1.0]); // full-lock circles, radius ≈ 0.28 m
            assert!(!r.info.collided && !r.info.reached_goal);
            ret += r.reward;
        }
        returns.push(ret);
    }
    // The paper's shaping pays for circling more than the goal is worth; progress does not.
    assert!(returns[0] > 500.0, "paper return {}", returns[0]);
    assert!(returns[1] < 0.0, "progress return {}", returns[1]);
}

#[test]
fn episodes_are_deterministic_given_seed() {
    let obstacles = boxed_in_front(0.3);
    let t = task(obstacles, Pose::new(0.0, 0.0, 0.2), Vec2::new(-2.0, 1.0));
    let run = |seed| {
        let mut env = DeadEndEnv::new(t.clone(), EnvConfig::default());
        let mut trace = vec![env.reset(seed).to_vec()];
        for k in 0..200 {
            let a = k as f32 * 0.37;
            let r = env.step([a.sin(), a.cos()]);
            trace.push(r.obs.to_vec());
            trace.push(vec![
                r.reward as f32,
                r.info.pose.x as f32,
                r.info.pose.y as f32,
            ]);
            if r.terminated || r.truncated {
                break;
            }
        }
        trace
    };
    let bits = |t: Vec<Vec<f32>>| {
        t.into_iter()
            .flatten()
            .map(f32::to_bits)
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(run(5)), bits(run(5)));
    assert_ne!(bits(run(5)), bits(run(6)), "noise must depend on the seed");
}

#[test]
fn vec_env_auto_resets_with_final_observation() {
    let cfg = EnvConfig {
        lidar: noiseless(),
        max_steps: 3,
        ..EnvConfig::default()
    };
    let a = task(Obstacles::default(), Pose::default(), Vec2::new(5.0, 0.0));
    let b = task(
        Obstacles::default(),
        Pose::new(1.0, 1.0, 0.0),
        Vec2::new(5.0, 0.0),
    );
    let mut venv = VecEnv::new(vec![a, b], 2, cfg, 9);
    let first = venv.reset().to_vec();
    assert_eq!(first.len(), 2 * OBS_DIM);
    for step in 1..=3 {
        let out = venv.step(&[[1.0, 0.0], [1.0, 0.0]]);
        if step < 3 {
            assert!(out.final_obs.iter().all(Option::is_none));
            assert!(out.finished.is_empty());
        } else {
            assert_eq!(out.truncated, vec![true, true]);
            assert_eq!(out.finished.len(), 2);
            // Env 0's final observation: 0.3 m travelled, goal 4.7 m away.
            let fin = out.final_obs[0].expect("final obs");
            assert!((fin[GOAL_DISTANCE] - 4.7).abs() < 1e-5);
            // …while its new observation starts the next episode (task (0+1·2) mod 2 = 0).
            assert!((out.obs[GOAL_DISTANCE] - 5.0).abs() < 1e-5);
        }
    }
}

/// The buffer-writing step (the Python package's) plays the same episodes as the
/// owning one, over generated dead ends under the `robot` profile, through endings,
/// resets from a new seed and an abandoned episode; rows narrower than OBS_DIM hold
/// the first `dim()` numbers.
#[test]
fn vec_env_step_into_plays_what_step_plays() {
    use deadend_common::sim::conditions::RobotConditions;
    use deadend_common::sim::env::Task;
    use deadend_common::sim::observation::Variant;
    use deadend_common::sim::vec_env::StepBuffers;
    use deadend_common::world::generator::{GeneratorConfig, generate_all, instance_specs};
    use deadend_common::world::seeds::Stream;
    let specs = instance_specs(
        Stream::Training,
        3,
        0,
        3,
        None,
        None,
        &GeneratorConfig::default(),
    );
    let tasks: Vec<_> = generate_all(&specs, &GeneratorConfig::default())
        .unwrap()
        .iter()
        .map(|s| std::sync::Arc::new(Task::from_scenario(s)))
        .collect();
    let cfg = EnvConfig {
        max_steps: 7,
        observation: Variant::Odometry,
        conditions: RobotConditions::robot(),
        ..EnvConfig::default()
    };
    let (n, width) = (4, Variant::Odometry.dim());
    let mut owning = VecEnv::new(tasks.clone(), n, cfg, 11);
    let mut writing = VecEnv::new(tasks, n, cfg, 0);
    let mut obs = vec![0.0f32; n * width];
    let (mut rewards, mut fin) = (vec![0.0f32; n], vec![f32::NAN; n * width]);
    let (mut term, mut trunc, mut ended) = (vec![false; n], vec![false; n], vec![false; n]);
    let rows = |all: &[f32]| -> Vec<f32> {
        all.chunks(OBS_DIM)
            .flat_map(|r| r[..width].to_vec())
            .collect()
    };
    assert_eq!(rows(owning.reset()), {
        writing.reset_into(11, &mut obs);
        obs.clone()
    });
    let mut endings = 0;
    for t in 0..20u32 {
        if t == 9 {
            // Env 2 abandons its episode in both.
            let a = owning.next_episode(2);
            let b = writing.next_episode(2);
            assert_eq!(a, b);
            obs[2 * width..3 * width].copy_from_slice(&b[..width]);
        }
        let actions: Vec<[f32; 2]> = (0..n)
            .map(|i| [((t + i as u32) % 3) as f32 - 1.0, 0.5 - (t % 2) as f32])
            .collect();
        let flat: Vec<f32> = actions.iter().flatten().copied().collect();
        let want = owning.step(&actions).clone();
        let finished = writing
            .step_into(
                &flat,
                StepBuffers {
                    obs: &mut obs,
                    rewards: &mut rewards,
                    terminated: &mut term,
                    truncated: &mut trunc,
                    final_obs: &mut fin,
                    ended: &mut ended,
                },
            )
            .to_vec();
        assert_eq!(obs, rows(&want.obs), "step {t}");
        assert_eq!(rewards, want.rewards);
        assert_eq!(term, want.terminated);
        assert_eq!(trunc, want.truncated);
        assert_eq!(finished, want.finished);
        for i in 0..n {
            assert_eq!(ended[i], want.final_obs[i].is_some());
            if let Some(f) = want.final_obs[i] {
                assert_eq!(&fin[i * width..(i + 1) * width], &f[..width]);
                endings += 1;
            }
        }
    }
    assert!(endings >= 8, "episodes of 7 steps end within 20: {endings}");
}

/// Brute force: every beam against every face of every box and every post.
fn reference_scan(obstacles: &Obstacles, pose: &Pose, spec: &LidarSpec) -> Vec<f64> {
    let origin = pose.transform(Vec2::new(spec.mount_x, 0.0));
    (0..spec.beams)
        .map(|i| {
            let d = Vec2::from_angle(pose.theta + i as f64 * TAU / spec.beams as f64);
            let mut best = f64::INFINITY;
            for w in &obstacles.walls {
                let c = w.as_box().corners();
                for k in 0..4 {
                    let (a, b) = (c[k] - origin, c[(k + 1) % 4] - origin);
                    let e = b - a;
                    let den = d.cross(e);
                    if den.abs() < 1e-15 {
                        continue;
                    }
                    let (t, u) = (a.cross(e) / den, a.cross(d) / den);
                    if t > 0.0 && (0.0..=1.0).contains(&u) {
                        best = best.min(t);
                    }
                }
            }
            for p in &obstacles.cylinders {
                let c = p.center() - origin;
                let along = d.dot(c);
                let disc = along * along - (c.norm_sq() - p.radius * p.radius);
                if along > 0.0 && disc >= 0.0 {
                    best = best.min(along - disc.sqrt());
                }
            }
            if best > spec.range_max {
                f64::INFINITY
            } else {
                best.max(spec.range_min)
            }
        })
        .collect()
}

/// The optimised caster (culling, arcs of beams, vectorised kernels) matches brute
/// force on generated instances, at every seed pose, for walls and posts.
#[test]
fn lidar_matches_brute_force_on_generated_instances() {
    use deadend_common::world::generator::{GeneratorConfig, generate_all, instance_specs};
    use deadend_common::world::seeds::Stream;
    let cfg = GeneratorConfig::default();
    let specs = instance_specs(Stream::Training, 13, 0, 24, None, None, &cfg);
    let spec = noiseless();
    let mut lidar = Lidar::new(spec);
    let mut checked = 0;
    for s in generate_all(&specs, &cfg).unwrap() {
        let field = ObstacleField::new(&s.obstacles);
        for (k, tp) in s.seed_trajectory.iter().enumerate().step_by(3) {
            // Also turn the robot on the spot, to vary which faces are seen.
            let pose = Pose::new(tp.x, tp.y, tp.theta + k as f64 * 0.61);
            let got = lidar.scan(&field, &pose, &mut test_rng()).ranges;
            let want = reference_scan(&s.obstacles, &pose, &spec);
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                let ok = (g.is_infinite() && w.is_infinite()) || (*g as f64 - w).abs() < 1e-5;
                assert!(ok, "{} pose {k} beam {i}: {g} vs {w}", s.id);
            }
            checked += 1;
        }
    }
    assert!(checked > 200);
}

/// A 10 m square room, so every beam has a return, with the goal 3 m ahead of the start.
pub(crate) fn square_room_task() -> Arc<Task> {
    let c = [(-5.0, -5.0), (5.0, -5.0), (5.0, 5.0), (-5.0, 5.0)].map(|(x, y)| Vec2::new(x, y));
    let room = Obstacles {
        walls: (0..4).map(|i| wall(c[i], c[(i + 1) % 4], 0.05)).collect(),
        cylinders: vec![],
    };
    task(room, Pose::default(), Vec2::new(3.0, 0.0))
}

#[test]
fn a_real_robots_conditions_change_what_is_sensed_and_when_it_moves_not_the_truth() {
    use deadend_common::sim::conditions::RobotConditions;
    let t = square_room_task();
    let with = |conditions| {
        let mut env = DeadEndEnv::new(
            t.clone(),
            EnvConfig {
                conditions,
                ..EnvConfig::default()
            },
        );
        env.reset(3);
        env
    };
    let ideal = with(RobotConditions::default());
    // The conditions draw from a stream of their own: the scan's noise is unchanged.
    let drifting = with(RobotConditions {
        odometry_drift: 0.03,
        ..Default::default()
    });
    assert_eq!(ideal.ranges(), drifting.ranges());

    // Delay 2: the first two steps execute the zero command queued at the start.
    let mut env = with(RobotConditions {
        actuation_delay: 2,
        ..Default::default()
    });
    for _ in 0..2 {
        assert_eq!(env.step([1.0, 0.0]).info.pose, Pose::default());
    }
    assert!(env.step([1.0, 0.0]).info.pose.x > 0.05);

    // Drift 3 %: after 1 m straight the odometry is about 3 cm off, and the policy's goal
    // distance is the odometry's, while the reward and the goal use the true pose.
    let (mut ideal, mut env) = (ideal, drifting);
    let (mut a, mut b) = (None, None);
    for _ in 0..10 {
        a = Some(ideal.step([1.0, 0.0]));
        b = Some(env.step([1.0, 0.0]));
    }
    let (a, b) = (a.unwrap(), b.unwrap());
    assert_eq!(a.info.pose, b.info.pose);
    assert_eq!(a.reward, b.reward);
    assert_eq!(ideal.odometry(), ideal.pose());
    let off = (env.odometry().position() - env.pose().position()).norm();
    assert!((off - 0.03).abs() < 2e-3, "{off} m off after 1 m");
    let goal_distance = (Vec2::new(3.0, 0.0) - env.odometry().position()).norm();
    assert!((b.obs[GOAL_DISTANCE] as f64 - goal_distance).abs() < 1e-5);
    assert_ne!(a.obs[GOAL_DISTANCE], b.obs[GOAL_DISTANCE]);

    // Dropout 20 %: about a fifth of the beams read as no return.
    let env = with(RobotConditions {
        beam_dropout: 0.2,
        ..Default::default()
    });
    let dropped = env.ranges().iter().filter(|r| r.is_infinite()).count();
    assert!((40..=105).contains(&dropped), "{dropped} of 360 dropped");
    assert_eq!(ideal.ranges().iter().filter(|r| r.is_infinite()).count(), 0);
}

#[test]
fn a_randomised_delay_varies_by_episode_and_repeats_with_the_seed() {
    use deadend_common::sim::conditions::RobotConditions;
    let mut env = DeadEndEnv::new(
        square_room_task(),
        EnvConfig {
            conditions: RobotConditions {
                actuation_delay_max: 3,
                ..Default::default()
            },
            ..EnvConfig::default()
        },
    );
    // The delay of an episode: the steps a full-speed command waits before it moves.
    let mut delay_of = |seed: u64| {
        env.reset(seed);
        (0..10)
            .position(|_| env.step([1.0, 0.0]).info.pose.x > 0.0)
            .expect("moves within 10 steps")
    };
    let delays: Vec<usize> = (0..60).map(&mut delay_of).collect();
    for d in 0..=3 {
        assert!(delays.contains(&d), "delay {d} never drawn: {delays:?}");
    }
    assert!(delays.iter().all(|&d| d <= 3), "{delays:?}");
    let again: Vec<usize> = (0..60).map(&mut delay_of).collect();
    assert_eq!(delays, again, "the same seed gives the same delay");
}
