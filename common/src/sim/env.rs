//! One simulated dead-end episode, Gymnasium-style: `reset(seed)` / `step(action)`.
//!
//! A step applies the command along its exact arc unless the footprint would touch an
//! obstacle anywhere along it (checked at sub-steps of at most `collision_substep`
//! metres of corner travel); a blocked step leaves the pose unchanged, counts one
//! collision and pays the collision reward. The `max_collisions`-th collision ends the
//! episode as a crash. Reaching within `goal_radius` of the goal ends it as a success.
//! Both are *terminated*; running out of `max_steps` is *truncated*.

use crate::geometry::{Pose, Vec2, wrap_angle};
use crate::sim::actuator::{ActuationDelay, Actuator};
use crate::sim::conditions::{Odometry, RobotConditions, drop_beams};
use crate::sim::gaussian::StandardNormal32;
use crate::sim::kinematics::{Command, RobotSpec, Twist};
use crate::sim::lidar::{Lidar, LidarSpec};
use crate::sim::observation::{self, OBS_DIM, Variant};
use crate::sim::obstacles::ObstacleField;
use crate::sim::onboard::OnBoardObservation;
use crate::sim::reward::{RewardConfig, StepEvents};
use crate::world::scenario::Scenario;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Simulator settings; every default is the value shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// The robot (JetAcker defaults). Scenarios carry the robot their controls were made
    /// for; the environment uses this one.
    pub robot: RobotSpec,
    pub lidar: LidarSpec,
    pub reward: RewardConfig,
    /// Episode length limit, steps (500).
    pub max_steps: u32,
    /// Success radius around the goal, m (0.2).
    pub goal_radius: f64,
    /// The collision that ends the episode as a crash (10th).
    pub max_collisions: u32,
    /// Largest corner travel between two collision checks within a step, m (0.05).
    pub collision_substep: f64,
    /// The observation the policy sees (`paper`: the paper's 45-D; `odometry`: the same
    /// with the previous step's measured motion for its command; `contact`: odometry's
    /// and the blocked steps so far over `max_collisions`; `minima`: odometry's with 40
    /// bin minima of 9° for the paper's 20 minima and 20 maxima of 18°). Evaluators take
    /// it from the checkpoint; it changes no dynamics.
    pub observation: Variant,
    /// A real robot's conditions (all off; see [`RobotConditions`]). `robot` above is
    /// the robot assumed, which the observation and the planners are built for; these
    /// make the true one. The policy and the planners see the drifting odometry and the
    /// scan from the true mount; reward, collisions and the goal use the true pose and
    /// body. Its keys, or a profile's name (`conditions = "ideal"`).
    #[serde(deserialize_with = "crate::sim::conditions::keys_or_profile")]
    pub conditions: RobotConditions,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            robot: RobotSpec::default(),
            lidar: LidarSpec::default(),
            reward: RewardConfig::default(),
            max_steps: 500,
            goal_radius: 0.2,
            max_collisions: 10,
            collision_substep: 0.05,
            observation: Variant::Paper,
            conditions: RobotConditions::default(),
        }
    }
}

/// The parts of a scenario the simulator needs, compiled once and shared.
#[derive(Debug, Clone)]
pub struct Task {
    pub start: Pose,
    pub goal: Vec2,
    pub field: ObstacleField,
    /// How much of the randomised conditions' ranges this task's episodes draw from, in
    /// [0, 1], on top of the ramp (1; 0: the ideal robot): a training pool can keep its
    /// tightest tiers on the ideal robot (`[actors.pool] conditions_last_tier`).
    pub conditions_scale: f64,
}

impl Task {
    pub fn from_scenario(s: &Scenario) -> Self {
        Self {
            start: s.start,
            goal: s.goal,
            field: ObstacleField::new(&s.obstacles),
            conditions_scale: 1.0,
        }
    }

    /// This task with its episodes' randomised ranges scaled by `scale` (kept in [0, 1]).
    pub fn with_conditions_scale(mut self, scale: f64) -> Self {
        self.conditions_scale = scale.clamp(0.0, 1.0);
        self
    }
}

/// Per-step facts beside the observation and reward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// This step's move was blocked.
    pub collided: bool,
    /// Collisions so far in the episode.
    pub collisions: u32,
    pub reached_goal: bool,
    pub crashed: bool,
    /// Steps taken so far in the episode.
    pub steps: u32,
    pub pose: Pose,
}

/// Result of one step.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutcome {
    pub obs: [f32; OBS_DIM],
    pub reward: f64,
    /// Goal reached or crashed.
    pub terminated: bool,
    /// Step limit reached without termination.
    pub truncated: bool,
    pub info: StepInfo,
}

/// A single dead-end environment.
#[derive(Debug, Clone)]
pub struct DeadEndEnv {
    cfg: EnvConfig,
    task: Arc<Task>,
    lidar: Lidar,
    rng: Xoshiro256PlusPlus,
    /// Draws dropped beams and the odometry error: a stream of its own, so the LiDAR
    /// noise of an episode is the same with conditions on or off.
    conditions_rng: Xoshiro256PlusPlus,
    /// Draws each control period's length under `dt_jitter`: a stream of its own, so
    /// jitter leaves the dropped beams and the odometry error as they were.
    dynamics_rng: Xoshiro256PlusPlus,
    normal: StandardNormal32,
    /// This episode's conditions (a draw of `cfg.conditions` when they randomise).
    episode: RobotConditions,
    /// `episode` as the critic's privileged bytes.
    privileged: [u8; crate::sim::privileged::PRIVILEGED_BYTES],
    /// The randomised ranges' scale for the next draws ([`RobotConditions::ramp_scale`]).
    randomise_scale: f64,
    /// The robot the simulator moves: the assumed `cfg.robot` unless the body mismatches.
    true_robot: RobotSpec,
    actuator: Actuator,
    ranges: Vec<f32>,
    /// Builds each observation from the scan, odometry and commands, as a robot would.
    onboard: OnBoardObservation,
    pose: Pose,
    odometry: Odometry,
    delay: ActuationDelay,
    prev: Twist,
    collisions: u32,
    steps: u32,
    done: bool,
}

impl DeadEndEnv {
    pub fn new(task: Arc<Task>, cfg: EnvConfig) -> Self {
        Self {
            lidar: Lidar::new(cfg.lidar),
            rng: Xoshiro256PlusPlus::seed_from_u64(0),
            conditions_rng: Xoshiro256PlusPlus::seed_from_u64(0),
            dynamics_rng: Xoshiro256PlusPlus::seed_from_u64(0),
            normal: StandardNormal32::default(),
            episode: cfg.conditions,
            privileged: crate::sim::privileged::encode(&cfg.conditions, &cfg.robot),
            randomise_scale: 1.0,
            true_robot: cfg.conditions.true_robot(&cfg.robot),
            actuator: Actuator::new(cfg.conditions.true_robot(&cfg.robot), &cfg.conditions),
            ranges: Vec::with_capacity(cfg.lidar.beams),
            onboard: OnBoardObservation::new(&cfg),
            pose: task.start,
            odometry: Odometry::new(task.start, 0.0, &mut Xoshiro256PlusPlus::seed_from_u64(0)),
            delay: ActuationDelay::new(cfg.conditions.actuation_delay),
            prev: Twist::default(),
            collisions: 0,
            steps: 0,
            done: false,
            cfg,
            task,
        }
    }

    pub fn from_scenario(s: &Scenario, cfg: EnvConfig) -> Self {
        Self::new(Arc::new(Task::from_scenario(s)), cfg)
    }

    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }
    /// The true pose.
    pub fn pose(&self) -> Pose {
        self.pose
    }
    /// The pose odometry measures (the true pose unless `conditions.odometry_drift`).
    pub fn odometry(&self) -> Pose {
        self.odometry.pose()
    }
    pub fn task(&self) -> &Arc<Task> {
        &self.task
    }
    /// The last LiDAR scan (ranges, m).
    pub fn ranges(&self) -> &[f32] {
        &self.ranges
    }
    /// The motion odometry measured over the last period (zero after a blocked one):
    /// what the observation's (v, ω) holds, except the paper's layout's commanded one.
    pub fn measured_twist(&self) -> Twist {
        self.prev
    }
    /// The episode's blocked steps so far.
    pub fn blocked_steps(&self) -> u32 {
        self.collisions
    }
    /// The conditions this episode runs under (its draw when they randomise).
    pub fn episode_conditions(&self) -> &RobotConditions {
        &self.episode
    }

    /// The episode's conditions as the critic's privileged bytes (`sim::privileged`):
    /// training-only, never part of an observation.
    pub fn privileged_conditions(&self) -> [u8; crate::sim::privileged::PRIVILEGED_BYTES] {
        self.privileged
    }

    /// Scales the ranges randomised conditions draw from, from the next episode on.
    pub fn set_randomise_scale(&mut self, scale: f64) {
        self.randomise_scale = scale;
    }

    /// Swaps in another task; the next `reset` starts it.
    pub fn set_task(&mut self, task: Arc<Task>) {
        self.task = task;
        self.done = true;
    }

    /// Starts an episode at the task's start pose; `seed` fixes the LiDAR noise.
    pub fn reset(&mut self, seed: u64) -> [f32; OBS_DIM] {
        self.rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        self.conditions_rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0xC0D1_7105);
        self.dynamics_rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0xD7_1177E4);
        self.pose = self.task.start;
        // Draws nothing unless the conditions randomise, so fixed ones keep the stream.
        let scale = self.randomise_scale * self.task.conditions_scale;
        let c = self
            .cfg
            .conditions
            .draw_scaled(&mut self.conditions_rng, scale);
        self.episode = c;
        self.odometry = Odometry::new(self.pose, c.odometry_drift, &mut self.conditions_rng);
        // Drawn after the odometry error, so randomising the delay leaves that unchanged.
        let delay = c.draw_actuation_delay(&mut self.conditions_rng);
        self.delay = ActuationDelay::new(delay);
        // The episode's record holds the delay it runs, also where only the delay is drawn.
        self.episode.actuation_delay = delay;
        self.episode.actuation_delay_max = 0;
        // Encoded once an episode: actors read it every step.
        self.privileged = crate::sim::privileged::encode(&self.episode, &self.cfg.robot);
        self.true_robot = c.true_robot(&self.cfg.robot);
        self.actuator = Actuator::new(self.true_robot, &c);
        let own = self.cfg.lidar.noise_std;
        let sigma = match c.lidar_noise {
            // A randomised σ ranges from the LiDAR's own up to the value set.
            Some(s) if self.cfg.conditions.randomise => s.max(own),
            Some(s) => s,
            None => own,
        };
        self.lidar.set_noise_std(sigma);
        self.prev = Twist::default();
        self.onboard.reset();
        self.collisions = 0;
        self.steps = 0;
        self.done = false;
        self.observe()
    }

    fn observe(&mut self) -> [f32; OBS_DIM] {
        let sensor = self.sensor_pose();
        self.lidar
            .scan_into(&self.task.field, &sensor, &mut self.rng, &mut self.ranges);
        drop_beams(
            &mut self.ranges,
            self.episode.beam_dropout,
            &mut self.conditions_rng,
        );
        self.onboard.build(
            &self.ranges,
            &self.odometry.pose(),
            self.task.goal,
            self.prev,
            self.collisions,
        )
    }

    /// Where the scan is cast from: a pose whose LiDAR, mounted `lidar.mount_x` ahead as
    /// assumed, sits where the true one does (turned by the mount's yaw, shifted by its
    /// offset); the robot's own pose when the mount is as assumed.
    fn sensor_pose(&self) -> Pose {
        let c = &self.episode;
        if c.lidar_mount_yaw_deg == 0.0 && c.lidar_mount_offset == 0.0 {
            return self.pose;
        }
        let mx = self.cfg.lidar.mount_x;
        let at = self.pose.transform(Vec2::new(mx, c.lidar_mount_offset));
        let theta = self.pose.theta + c.lidar_mount_yaw_deg.to_radians();
        Pose::new(
            at.x - mx * theta.cos(),
            at.y - mx * theta.sin(),
            wrap_angle(theta),
        )
    }

    /// This control period's length: dt, or under jitter a draw of dt + σ·N(0, 1) kept
    /// within [dt/2, 3dt/2].
    fn period(&mut self) -> f64 {
        let dt = self.true_robot.dt;
        let sigma = self.episode.dt_jitter;
        if sigma > 0.0 {
            let z = f64::from(self.normal.sample(&mut self.dynamics_rng));
            (dt + sigma * z).clamp(0.5 * dt, 1.5 * dt)
        } else {
            dt
        }
    }

    /// Whether the true body moving from `from` under `twist` for `dt` s touches an
    /// obstacle.
    fn blocked(&self, from: &Pose, twist: Twist, dt: f64) -> bool {
        let robot = &self.true_robot;
        let reach = (robot.length - robot.rear_overhang).hypot(robot.width / 2.0);
        let travel = (twist.v.abs() + twist.omega.abs() * reach) * dt;
        let n = ((travel / self.cfg.collision_substep).ceil() as usize).max(1);
        (1..=n).any(|j| {
            let p = robot.integrate(from, twist, dt * j as f64 / n as f64);
            self.task.field.collides(&robot.footprint(&p))
        })
    }

    /// Advances one control period. `action` is (v̂, δ̂); values outside [−1, 1] are
    /// clamped and non-finite ones read as 0. Stepping a finished episode panics in debug
    /// builds and returns a zero-reward terminal outcome otherwise.
    pub fn step(&mut self, action: [f32; 2]) -> StepOutcome {
        debug_assert!(!self.done, "step() on a finished episode: call reset()");
        self.onboard.sent(action);
        let action = self.delay.push(action);
        let cmd = Command::new(action[0] as f64, action[1] as f64).sanitized();
        let dt = self.period();
        let twist = self.actuator.act(cmd, dt);
        let (d_before, _) = observation::goal_bearing(&self.pose, self.task.goal);
        let collided = if self.done {
            false
        } else if self.blocked(&self.pose, twist, dt) {
            self.collisions += 1;
            self.actuator.stopped();
            true
        } else {
            let before = self.pose;
            self.pose = self.true_robot.integrate(&self.pose, twist, dt);
            self.odometry.advance(&before, &self.pose);
            false
        };
        self.steps += 1;
        let (d_after, theta) = observation::goal_bearing(&self.pose, self.task.goal);
        let crashed = collided && self.collisions >= self.cfg.max_collisions;
        let reached_goal = !collided && d_after <= self.cfg.goal_radius;
        let reward = if self.done {
            0.0
        } else {
            self.cfg.reward.reward(&StepEvents {
                v: twist.v,
                omega: twist.omega,
                theta,
                distance_before: d_before,
                distance_after: d_after,
                collided,
                crashed,
                reached_goal,
            })
        };
        self.prev = self.cfg.observation.previous_twist(twist, collided);
        let terminated = self.done || crashed || reached_goal;
        let truncated = !terminated && self.steps >= self.cfg.max_steps;
        self.done = terminated || truncated;
        let obs = self.observe();
        StepOutcome {
            obs,
            reward,
            terminated,
            truncated,
            info: StepInfo {
                collided,
                collisions: self.collisions,
                reached_goal,
                crashed,
                steps: self.steps,
                pose: self.pose,
            },
        }
    }
}
