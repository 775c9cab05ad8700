//! How a command becomes motion on the true robot: some control periods late
//! ([`ActuationDelay`]), the steering a further `steering_lag` periods behind the speed,
//! the steering angle turning at most `steering_slew` rad/s and the speed changing at
//! most `accel_limit` m/s². With none of these set the twist is the action map's at once,
//! [`RobotSpec::twist`], computed the same way.

use crate::sim::conditions::RobotConditions;
use crate::sim::kinematics::{Command, RobotSpec, Twist};
use std::collections::VecDeque;

/// Commands waiting to take effect: `delay` periods late, zero before the first.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ActuationDelay {
    pending: VecDeque<[f32; 2]>,
    delay: usize,
}

impl ActuationDelay {
    pub fn new(delay: u32) -> Self {
        let delay = delay as usize;
        Self {
            pending: std::iter::repeat_n([0.0; 2], delay).collect(),
            delay,
        }
    }

    /// Queues `command` and returns the one that acts now.
    pub fn push(&mut self, command: [f32; 2]) -> [f32; 2] {
        if self.delay == 0 {
            return command;
        }
        self.pending.push_back(command);
        self.pending.pop_front().expect("delay ≥ 1 commands queued")
    }
}

/// The true robot's drive and steering, with their state: the speed and the steering
/// angle they have reached.
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator {
    robot: RobotSpec,
    /// rad/s (0: instant).
    slew: f64,
    /// m/s² (0: none).
    accel: f64,
    /// Steering commands waiting behind the speed's, zero (straight) at the start.
    lagging: VecDeque<f64>,
    speed: f64,
    steer: f64,
    instant: bool,
}

impl Actuator {
    /// At rest, steering straight, on the true robot `robot`.
    pub fn new(robot: RobotSpec, c: &RobotConditions) -> Self {
        Self {
            robot,
            slew: c.steering_slew,
            accel: c.accel_limit,
            lagging: std::iter::repeat_n(0.0, c.steering_lag as usize).collect(),
            speed: 0.0,
            steer: 0.0,
            instant: c.instant_actuators(),
        }
    }

    /// The twist over a period of `dt` s under the (sanitised) command acting now.
    pub fn act(&mut self, cmd: Command, dt: f64) -> Twist {
        if self.instant {
            return self.robot.twist(cmd);
        }
        let r = &self.robot;
        let steer_cmd = if self.lagging.is_empty() {
            cmd.steer
        } else {
            self.lagging.push_back(cmd.steer);
            self.lagging.pop_front().expect("lag ≥ 1 commands queued")
        };
        // Each actuator moves toward its target by at most its limit × dt.
        let toward = |now: f64, target: f64, limit: f64| {
            if limit > 0.0 {
                now + (target - now).clamp(-limit * dt, limit * dt)
            } else {
                target
            }
        };
        self.speed = toward(self.speed, cmd.v * r.max_speed, self.accel);
        self.steer = toward(self.steer, steer_cmd * r.max_steer, self.slew);
        // ω = k_p·(v/H)·tan δ, with the angle δ the servo has reached.
        let omega = r.yaw_gain * self.speed / r.wheelbase * self.steer.tan();
        Twist {
            v: self.speed,
            omega,
        }
    }

    /// The move was blocked: the body stopped against the obstacle.
    pub fn stopped(&mut self) {
        self.speed = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_delayed_command_acts_that_many_periods_late() {
        let mut d = ActuationDelay::new(2);
        let out: Vec<_> = (1..=4).map(|i| d.push([i as f32, 0.0])[0]).collect();
        assert_eq!(out, [0.0, 0.0, 1.0, 2.0]);
        let mut none = ActuationDelay::new(0);
        assert_eq!(none.push([0.5, -0.5]), [0.5, -0.5]);
    }

    #[test]
    fn instant_actuators_give_the_action_maps_twist_bit_for_bit() {
        let robot = RobotSpec::default();
        let mut a = Actuator::new(robot, &RobotConditions::default());
        for (v, s) in [(1.0, 0.3), (-0.7, -1.0), (0.123, 0.987)] {
            let cmd = Command::new(v, s);
            assert_eq!(a.act(cmd, 0.1), robot.twist(cmd));
        }
    }

    #[test]
    fn the_steering_turns_at_its_slew_rate_and_the_speed_at_its_limit() {
        let robot = RobotSpec::default();
        let c = RobotConditions {
            steering_slew: 2.15,
            accel_limit: 1.0,
            ..Default::default()
        };
        let mut a = Actuator::new(robot, &c);
        // Full speed and full lock from rest: 0.1 m/s and 0.215 rad more each period.
        let mut speeds = Vec::new();
        for _ in 0..4 {
            speeds.push(a.act(Command::new(1.0, 1.0), 0.1).v);
        }
        for (k, v) in speeds.iter().enumerate() {
            assert!((v - 0.1 * (k + 1) as f64).abs() < 1e-12, "{speeds:?}");
        }
        // The angle reached full lock (0.645 rad) after three periods: ω = v/H·tan δ.
        let t = a.act(Command::new(1.0, 1.0), 0.1);
        let want = 0.5 / robot.wheelbase * robot.max_steer.tan();
        assert!((t.omega - want).abs() < 1e-9, "{} vs {want}", t.omega);
        a.stopped();
        assert!((a.act(Command::new(1.0, 1.0), 0.1).v - 0.1).abs() < 1e-12);
    }

    #[test]
    fn a_lagging_steering_takes_its_command_after_the_speed() {
        let robot = RobotSpec::default();
        let c = RobotConditions {
            steering_lag: 1,
            ..Default::default()
        };
        let mut a = Actuator::new(robot, &c);
        let first = a.act(Command::new(1.0, 1.0), 0.1);
        assert_eq!(first.v, 1.0, "the speed acts at once");
        assert_eq!(first.omega, 0.0, "the steering is still straight");
        let second = a.act(Command::new(1.0, 0.0), 0.1);
        assert_eq!(second, robot.twist(Command::new(1.0, 1.0)));
    }
}
