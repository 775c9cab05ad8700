//! The conditions that split the true robot from the assumed one (actuators, body,
//! LiDAR mount, control timing, randomisation): each changes what it says and nothing
//! else.

use super::simulator::square_room_task;
use deadend_common::geometry::Pose;
use deadend_common::sim::conditions::RobotConditions;
use deadend_common::sim::env::{DeadEndEnv, EnvConfig, StepOutcome};
use deadend_common::sim::kinematics::RobotSpec;

fn env_with(conditions: RobotConditions) -> DeadEndEnv {
    let mut env = DeadEndEnv::new(
        square_room_task(),
        EnvConfig {
            conditions,
            ..EnvConfig::default()
        },
    );
    env.reset(3);
    env
}

fn drive(env: &mut DeadEndEnv, action: [f32; 2], steps: usize) -> Vec<StepOutcome> {
    (0..steps).map(|_| env.step(action)).collect()
}

fn poses(outs: &[StepOutcome]) -> Vec<Pose> {
    outs.iter().map(|o| o.info.pose).collect()
}

#[test]
fn with_every_condition_off_the_episode_is_the_ideal_one_bit_for_bit() {
    // The default struct and one built key by key with zeros are the same conditions.
    let zeros = RobotConditions {
        steering_slew: 0.0,
        accel_limit: 0.0,
        body_mismatch: 0.0,
        dt_jitter: 0.0,
        ..Default::default()
    };
    let (mut a, mut b) = (env_with(RobotConditions::default()), env_with(zeros));
    for k in 0..30 {
        let act = [((k % 7) as f32 - 3.0) / 3.0, ((k % 5) as f32 - 2.0) / 2.0];
        assert_eq!(a.step(act), b.step(act), "step {k}");
    }
}

#[test]
fn the_actuators_slow_the_motion_but_leave_the_sensing() {
    let ideal = poses(&drive(
        &mut env_with(RobotConditions::default()),
        [1.0, 1.0],
        8,
    ));
    let slow = RobotConditions {
        steering_slew: 2.15,
        ..Default::default()
    };
    let mut env = env_with(slow);
    // Nothing has moved yet, so the first scan is the ideal robot's, noise and all.
    assert_eq!(env.ranges(), env_with(RobotConditions::default()).ranges());
    let slewed = poses(&drive(&mut env, [1.0, 1.0], 8));
    // Same speed, so the same distance; less heading, as the servo turns in 0.3 s.
    assert!(slewed[0].theta < ideal[0].theta && slewed[0].theta > 0.0);
    let lagged = poses(&drive(
        &mut env_with(RobotConditions {
            steering_lag: 1,
            ..Default::default()
        }),
        [1.0, 1.0],
        3,
    ));
    assert_eq!(lagged[0].theta, 0.0, "the first step drives straight");
    assert!((lagged[0].x - 0.1).abs() < 1e-12, "at full speed");
    let accel = poses(&drive(
        &mut env_with(RobotConditions {
            accel_limit: 1.0,
            ..Default::default()
        }),
        [1.0, 0.0],
        4,
    ));
    // 0.1, 0.2, 0.3, 0.4 m/s over 0.1 s each: 1, 3, 6, 10 cm from the start.
    for (p, want) in accel.iter().zip([0.01, 0.03, 0.06, 0.10]) {
        assert!((p.x - want).abs() < 1e-12, "{accel:?}");
    }
}

#[test]
fn a_mismatched_body_turns_wider_and_the_observation_keeps_the_assumed_one() {
    let m = 0.03;
    let mut env = env_with(RobotConditions {
        body_mismatch: m,
        ..Default::default()
    });
    let mut ideal = env_with(RobotConditions::default());
    let (a, b) = (ideal.step([0.5, 1.0]), env.step([0.5, 1.0]));
    // ω = v/H·tan δ with H ×(1 + m) and δ ×(1 − m).
    let r = RobotSpec::default();
    let want = ((r.max_steer * (1.0 - m)).tan() / (1.0 + m)) / r.max_steer.tan();
    let got = b.info.pose.theta / a.info.pose.theta;
    assert!((got - want).abs() < 1e-9, "{got} vs {want}");
    assert_eq!(env.config().robot, r, "the assumed robot is unchanged");
    let wide = RobotConditions {
        body_mismatch: m,
        ..Default::default()
    }
    .true_robot(&r);
    assert!((wide.width - r.width * 1.03).abs() < 1e-12 && wide.length == r.length);
}

#[test]
fn a_turned_lidar_sees_the_room_turned_and_an_offset_one_from_elsewhere() {
    let spec = deadend_common::sim::lidar::LidarSpec {
        noise_std: 0.0,
        ..Default::default()
    };
    let quiet = |conditions| {
        let mut env = DeadEndEnv::new(
            square_room_task(),
            EnvConfig {
                conditions,
                lidar: spec,
                ..EnvConfig::default()
            },
        );
        env.reset(1);
        env
    };
    let ideal = quiet(RobotConditions::default());
    let turned = quiet(RobotConditions {
        lidar_mount_yaw_deg: 2.0,
        ..Default::default()
    });
    // 360 beams: 2° is two beams; beam i of the turned sensor looks along ideal beam i + 2.
    for i in 0..360 {
        let (t, w) = (turned.ranges()[i], ideal.ranges()[(i + 2) % 360]);
        assert!((t - w).abs() < 1e-4, "beam {i}: {t} vs {w}");
    }
    let shifted = quiet(RobotConditions {
        lidar_mount_offset: 0.01,
        ..Default::default()
    });
    // Left (beam 90) is 1 cm nearer the wall, right (beam 270) 1 cm farther.
    let d = |e: &DeadEndEnv, i: usize| e.ranges()[i] - ideal.ranges()[i];
    assert!((d(&shifted, 90) + 0.01).abs() < 1e-4, "{}", d(&shifted, 90));
    assert!(
        (d(&shifted, 270) - 0.01).abs() < 1e-4,
        "{}",
        d(&shifted, 270)
    );
    assert_eq!(shifted.pose(), ideal.pose(), "the robot is where it was");
}

#[test]
fn jitter_varies_each_periods_length_within_its_bounds_and_repeats_with_the_seed() {
    let c = RobotConditions {
        dt_jitter: 0.01,
        ..Default::default()
    };
    let run = || {
        let mut env = env_with(c);
        drive(&mut env, [1.0, 0.0], 20)
            .iter()
            .map(|o| o.info.pose.x)
            .collect::<Vec<f64>>()
    };
    let xs = run();
    let steps: Vec<f64> = std::iter::once(xs[0])
        .chain(xs.windows(2).map(|w| w[1] - w[0]))
        .collect();
    // At 1 m/s a step's length in metres is its period in seconds.
    assert!(steps.iter().all(|s| (0.05..=0.15).contains(s)), "{steps:?}");
    let mean = steps.iter().sum::<f64>() / steps.len() as f64;
    let sd = (steps.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / steps.len() as f64).sqrt();
    assert!(
        (mean - 0.1).abs() < 0.006 && (0.005..0.02).contains(&sd),
        "{mean} ± {sd}"
    );
    assert_eq!(xs, run(), "the same seed gives the same periods");
    // Jitter draws from its own stream: the scans' noise and dropouts are unchanged.
    assert_eq!(
        env_with(c).ranges(),
        env_with(RobotConditions::default()).ranges()
    );
}

#[test]
fn the_robot_profile_validates_and_randomising_it_covers_ideal_and_harsh_episodes() {
    let robot = RobotConditions::robot();
    robot.validate().unwrap();
    assert_eq!(RobotConditions::profile("robot"), Some(robot));
    assert!(RobotConditions::profile("ideal").unwrap().is_ideal());
    assert_eq!(RobotConditions::profile("jetson"), None);
    let random = RobotConditions {
        randomise: true,
        ideal_share: 0.25,
        ..robot
    };
    use rand::SeedableRng;
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(9);
    let draws: Vec<RobotConditions> = (0..2000).map(|_| random.draw(&mut rng)).collect();
    let ideal = draws.iter().filter(|d| d.is_ideal()).count();
    assert!((400..600).contains(&ideal), "{ideal} of 2000 ideal");
    for d in &draws {
        d.validate().unwrap();
        assert!(!d.randomise);
        assert!(d.actuation_delay <= 2 && d.steering_lag <= 1);
        assert!(d.body_mismatch <= 0.03 && d.dt_jitter <= 0.01);
        assert!(d.steering_slew == 0.0 || d.steering_slew >= 2.15);
    }
    assert!(draws.iter().any(|d| d.actuation_delay == 2));
    // Without randomise nothing is drawn: the stream stays where it was.
    let before = rng.clone();
    assert_eq!(robot.draw(&mut rng), robot);
    assert_eq!(rng, before);
}

#[test]
fn a_solo_share_trains_each_condition_alone() {
    use deadend_common::sim::conditions::SOLO_CONDITIONS;
    use rand::SeedableRng;
    let random = RobotConditions {
        randomise: true,
        ideal_share: 0.25,
        ..RobotConditions::robot()
    };
    let draws = |c: RobotConditions| -> Vec<RobotConditions> {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(9);
        (0..3000).map(|_| c.draw(&mut rng)).collect()
    };
    let on = |d: &RobotConditions| {
        SOLO_CONDITIONS
            .iter()
            .filter(|k| !d.only(k).is_ideal())
            .count()
    };
    let solo = draws(RobotConditions {
        solo_share: 0.5,
        ..random
    });
    // A quarter ideal; of the rest, half with one condition alone (less those whose
    // own draw is off: a lag or delay of 0 periods, a slew too fast to matter).
    let alone = |key: &str| {
        solo.iter()
            .filter(|d| on(d) == 1 && !d.only(key).is_ideal())
            .count()
    };
    let singles: usize = SOLO_CONDITIONS.iter().map(|k| alone(k)).sum();
    assert!((900..1300).contains(&singles), "{singles} of 3000 alone");
    for k in SOLO_CONDITIONS {
        assert!(alone(k) > 25, "{k} alone in {} of 3000", alone(k));
    }
    // Drawn independently, the lag is never alone: with no delay in 1 of 6 non-ideal
    // draws, but always beside a slew, a body or a mount that the sweep's "lag 1" lacks.
    let lag_alone = |ds: &[RobotConditions]| {
        ds.iter()
            .filter(|d| d.steering_lag == 1 && on(d) == 1)
            .count()
    };
    let plain = draws(random);
    assert_eq!(lag_alone(&plain), 0);
    assert!(lag_alone(&solo) > 25, "{}", lag_alone(&solo));
    for d in &solo {
        d.validate().unwrap();
        assert!(d.actuation_delay <= 2 && d.steering_lag <= 1);
    }
    let e = RobotConditions {
        solo_share: 1.5,
        ..random
    }
    .validate()
    .unwrap_err();
    assert!(e.contains("solo_share"), "{e}");
}

#[test]
fn conditions_past_a_robots_range_are_refused_by_name() {
    for (c, key) in [
        (
            RobotConditions {
                steering_slew: -1.0,
                ..Default::default()
            },
            "steering_slew",
        ),
        (
            RobotConditions {
                body_mismatch: 0.5,
                ..Default::default()
            },
            "body_mismatch",
        ),
        (
            RobotConditions {
                dt_jitter: f64::NAN,
                ..Default::default()
            },
            "dt_jitter",
        ),
        (
            RobotConditions {
                steering_lag: 99,
                ..Default::default()
            },
            "steering_lag",
        ),
        (
            RobotConditions {
                lidar_noise: Some(3.0),
                ..Default::default()
            },
            "lidar_noise",
        ),
    ] {
        let e = c.validate().unwrap_err();
        assert!(e.contains(key), "{key}: {e}");
    }
}

#[test]
fn the_commands_observation_recalls_the_last_two_commands_sent_even_when_delayed() {
    use deadend_common::sim::observation::{COMMANDS, GOAL_DISTANCE, OBS_DIM, Variant};
    let cfg = |observation, actuation_delay| EnvConfig {
        observation,
        conditions: RobotConditions {
            actuation_delay,
            ..Default::default()
        },
        ..EnvConfig::default()
    };
    let mut env = DeadEndEnv::new(square_room_task(), cfg(Variant::ClearanceCommands, 2));
    let first = env.reset(4);
    assert_eq!(
        first[COMMANDS], [0.0; 4],
        "nothing sent before the first step"
    );
    env.step([0.5, -0.25]);
    // Out-of-range commands are recalled as they acted: clamped.
    let o = env.step([2.0, 0.75]).obs;
    assert_eq!(o[COMMANDS], [1.0, 0.75, 0.5, -0.25]);
    assert_eq!(env.pose(), Pose::default(), "the delay holds them back");
    // The goal, motion and contact slots are clearance-contact's.
    let mut other = DeadEndEnv::new(square_room_task(), cfg(Variant::ClearanceContact, 2));
    other.reset(4);
    other.step([0.5, -0.25]);
    let p = other.step([2.0, 0.75]).obs;
    assert_eq!(o[GOAL_DISTANCE..OBS_DIM], p[GOAL_DISTANCE..OBS_DIM]);
    assert!(o[..36].iter().all(|r| (0.0..=4.0).contains(r)));
}

#[test]
fn a_ramp_starts_at_the_ideal_robot_and_reaches_the_full_ranges() {
    let c = RobotConditions {
        randomise: true,
        ramp_start_steps: 100,
        ramp_steps: 200,
        ..RobotConditions::robot()
    };
    assert_eq!(c.ramp_scale(0), 0.0);
    assert_eq!(c.ramp_scale(200), 0.5);
    assert_eq!(c.ramp_scale(10_000), 1.0);
    use rand::SeedableRng;
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(2);
    for _ in 0..200 {
        assert!(
            c.draw_scaled(&mut rng, 0.0).is_ideal() || {
                let d = c.draw_scaled(&mut rng, 0.0);
                d.actuation_delay == 0 && d.steering_lag == 0 && d.body_mismatch == 0.0
            }
        );
        let half = c.draw_scaled(&mut rng, 0.5);
        assert!(half.actuation_delay <= 1 && half.body_mismatch <= 0.015);
    }
    let full: Vec<u32> = (0..400)
        .map(|_| c.draw_scaled(&mut rng, 1.0).actuation_delay)
        .collect();
    assert!(full.contains(&2));
}

#[test]
fn a_task_scaled_to_zero_trains_the_ideal_robot_and_one_scaled_to_one_the_draws() {
    let c = RobotConditions {
        randomise: true,
        ..RobotConditions::robot()
    };
    let cfg = EnvConfig {
        conditions: c,
        ..EnvConfig::default()
    };
    let room = square_room_task();
    let ideal = std::sync::Arc::new((*room).clone().with_conditions_scale(0.0));
    let mut off = DeadEndEnv::new(ideal, cfg);
    let mut on = DeadEndEnv::new(room, cfg);
    let mut drawn = 0;
    for seed in 0..50 {
        off.reset(seed);
        assert!(off.episode_conditions().is_ideal(), "seed {seed}");
        on.reset(seed);
        drawn += !on.episode_conditions().is_ideal() as usize;
    }
    // The same env's draws with the task's scale at 1 are the conditions' own.
    assert!(drawn > 25, "{drawn} of 50 episodes drew a real robot");
    // The scale multiplies the ramp's, and is kept in [0, 1].
    assert_eq!(
        square_room_task()
            .as_ref()
            .clone()
            .with_conditions_scale(3.0)
            .conditions_scale,
        1.0
    );
}

#[test]
fn a_seed_path_stops_proving_an_extreme_instance_for_a_much_wider_true_body() {
    use deadend_common::world::generator::{GeneratorConfig, benchmark_specs_of, generate_all};
    use deadend_common::world::scenario::Tier;
    use deadend_common::world::verify::seed_path_fits;
    let specs: Vec<_> = benchmark_specs_of(20_251_213, 0, &Tier::ALL)
        .into_iter()
        .filter(|s| s.tier == Tier::Extreme)
        .take(3)
        .collect();
    let scenarios = generate_all(&specs, &GeneratorConfig::default()).unwrap();
    let with = |m: f64| EnvConfig {
        conditions: RobotConditions {
            body_mismatch: m,
            ..Default::default()
        },
        ..EnvConfig::default()
    };
    for s in &scenarios {
        assert!(seed_path_fits(s, &with(0.0)), "{}", s.id);
        // 20 % wider is 5.6 cm, more than the 2 cm a side an extreme dead end leaves.
        assert!(!seed_path_fits(s, &with(0.2)), "{}", s.id);
    }
}

#[test]
fn an_episode_reports_the_conditions_it_runs_as_the_critics_privileged_bytes() {
    // The delay-randomised variant draws only the delay, apart from the other draws:
    // the bytes hold the drawn delay, which is what the robot runs.
    let mut env = env_with(RobotConditions {
        actuation_delay: 0,
        actuation_delay_max: 3,
        steering_lag: 1,
        ..RobotConditions::default()
    });
    let mut delays = std::collections::BTreeSet::new();
    for seed in 0..40 {
        env.reset(seed);
        let b = env.privileged_conditions();
        assert_eq!(b[0], 1, "known");
        assert_eq!(b[2], 1, "the lag");
        assert_eq!(u32::from(b[1]), env.episode_conditions().actuation_delay);
        delays.insert(b[1]);
    }
    assert_eq!(delays.into_iter().collect::<Vec<_>>(), [0, 1, 2, 3]);
    // The ideal robot: known, every condition zero.
    let mut ideal = env_with(RobotConditions::default());
    ideal.reset(0);
    assert_eq!(ideal.privileged_conditions(), [1, 0, 0, 0, 0, 0]);
}
