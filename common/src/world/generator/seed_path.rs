//! Seed trajectories: multi-phase forward/reverse driving under the virtual car's
//! kinematics, expressed as robot commands and integrated with the robot's own model so
//! that replaying the commands reproduces the path bit for bit.
//!
//! The paper's code drew a fresh (v, δ) every 0.1 s, which makes 0.1 s back-and-forth
//! jitter that no car drives. Here a trajectory is a few *phases*: each keeps one
//! direction of travel and one speed, and ramps the steering linearly, as a driver does.

use crate::geometry::Pose;
use crate::sim::kinematics::{Command, RobotSpec};
use crate::world::scenario::{ExitDirection, Style, VirtualCar};
use rand::Rng;

/// One phase: constant direction and speed, steering ramped from `steer_from` to
/// `steer_to` (virtual-car steering angles, rad) over `length` metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase {
    pub direction: f64,
    pub speed: f64,
    pub steer_from: f64,
    pub steer_to: f64,
    pub length: f64,
}

/// Draws the phases of a seed trajectory of the given style whose last phase drives in
/// the exit direction.
pub fn sample_phases<R: Rng>(
    rng: &mut R,
    style: Style,
    exit: ExitDirection,
    car: &VirtualCar,
) -> Vec<Phase> {
    let dmax = car.max_steer;
    let gentle = |rng: &mut R| rng.random_range(-0.3..=0.3) * dmax;
    let mut phases = Vec::new();
    match style {
        Style::Corridor => {
            // Optionally: a gentle run and a moderate repositioning move in the opposite
            // direction, then the long translation out.
            let extra = rng.random_range(0..=2usize);
            let mut dir = if extra % 2 == 0 {
                exit.sign()
            } else {
                -exit.sign()
            };
            for k in 0..extra {
                let moderate = rng.random_range(0.3..=0.7) * dmax * pm(rng);
                let (len, steer) = if k + 1 == extra {
                    (rng.random_range(0.3..=0.8), moderate)
                } else {
                    (rng.random_range(0.5..=1.0), gentle(rng))
                };
                phases.push(Phase {
                    direction: dir,
                    speed: rng.random_range(0.4..=1.0),
                    steer_from: steer,
                    steer_to: steer * rng.random_range(0.5..=1.0),
                    length: len,
                });
                dir = -dir;
            }
            phases.push(Phase {
                direction: exit.sign(),
                speed: rng.random_range(0.5..=1.0),
                steer_from: gentle(rng),
                steer_to: gentle(rng),
                length: rng.random_range(1.0..=2.0),
            });
        }
        Style::Turning => {
            // A K-point turn: alternate direction with near-full steering whose sign
            // follows the direction, so the heading keeps rotating one way.
            let turns = rng.random_range(2..=5usize);
            let rotation = pm(rng);
            let mut dir = if turns % 2 == 0 {
                exit.sign()
            } else {
                -exit.sign()
            };
            for _ in 0..turns {
                let s = rng.random_range(0.7..=1.0) * dmax * rotation * dir;
                phases.push(Phase {
                    direction: dir,
                    speed: rng.random_range(0.25..=0.75),
                    steer_from: s * rng.random_range(0.8..=1.0),
                    steer_to: s,
                    length: rng.random_range(0.2..=0.5),
                });
                dir = -dir;
            }
            debug_assert_eq!(dir, exit.sign());
            phases.push(Phase {
                direction: exit.sign(),
                speed: rng.random_range(0.25..=0.75),
                steer_from: gentle(rng),
                steer_to: gentle(rng),
                length: rng.random_range(0.4..=0.8),
            });
        }
    }
    phases
}

fn pm<R: Rng>(rng: &mut R) -> f64 {
    if rng.random_bool(0.5) { 1.0 } else { -1.0 }
}

/// A seed path: `poses[k+1] = robot.step(poses[k], commands[k])`.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedPath {
    pub poses: Vec<Pose>,
    pub commands: Vec<Command>,
}

impl SeedPath {
    pub fn new(start: Pose) -> Self {
        Self {
            poses: vec![start],
            commands: Vec::new(),
        }
    }

    pub fn last(&self) -> Pose {
        *self.poses.last().expect("a seed path has a start pose")
    }

    /// Appends one control period under `cmd` (quantised to f32, as actions travel),
    /// integrated by the robot's model.
    pub fn push(&mut self, robot: &RobotSpec, cmd: Command) {
        let cmd = cmd.quantized();
        let next = robot.step(&self.last(), cmd);
        self.commands.push(cmd);
        self.poses.push(next);
    }
}

/// Why a phase list cannot be driven by the robot.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SeedPathError {
    #[error("virtual-car curvature {kappa:.3} 1/m exceeds what the robot can steer")]
    CurvatureBeyondRobot { kappa: f64 },
    #[error("phase speed {speed} m/s exceeds the robot's {max} m/s")]
    SpeedBeyondRobot { speed: f64, max: f64 },
}

/// Turns phases into robot commands: the virtual car's curvature κ = tan δ / L_v is
/// realised by the robot's δ̂ = atan(κ·H/k_p)/max_rad, so both follow the same path.
pub fn drive_phases(
    robot: &RobotSpec,
    car: &VirtualCar,
    start: Pose,
    phases: &[Phase],
) -> Result<SeedPath, SeedPathError> {
    let mut path = SeedPath::new(start);
    for ph in phases {
        if ph.speed > robot.max_speed {
            return Err(SeedPathError::SpeedBeyondRobot {
                speed: ph.speed,
                max: robot.max_speed,
            });
        }
        let steps = ((ph.length / (ph.speed * robot.dt)).ceil() as usize).max(2);
        for k in 0..steps {
            let f = k as f64 / (steps - 1) as f64;
            let delta = ph.steer_from + (ph.steer_to - ph.steer_from) * f;
            let kappa = delta.tan() / car.wheelbase;
            let steer = robot
                .steer_for_curvature(kappa)
                .ok_or(SeedPathError::CurvatureBeyondRobot { kappa })?;
            path.push(
                robot,
                Command::new(ph.direction * ph.speed / robot.max_speed, steer),
            );
        }
    }
    Ok(path)
}

/// Poses along the path every `ds` metres or closer (each control period subdivided
/// along its exact arc), including every step's end pose.
pub fn densify(robot: &RobotSpec, path: &SeedPath, ds: f64) -> Vec<Pose> {
    let mut out = vec![path.poses[0]];
    for (k, cmd) in path.commands.iter().enumerate() {
        let twist = robot.twist(cmd.sanitized());
        let travel = twist.v.abs() * robot.dt;
        let n = ((travel / ds).ceil() as usize).max(1);
        let from = path.poses[k];
        for j in 1..n {
            out.push(robot.integrate(&from, twist, robot.dt * j as f64 / n as f64));
        }
        out.push(path.poses[k + 1]);
    }
    out
}
