//! The robot: an Ackermann (kinematic bicycle) model about the rear axle, the paper's
//! action map, and exact arc integration over one control period.

use crate::geometry::{OrientedBox, Pose, Vec2, wrap_angle};
use serde::{Deserialize, Serialize};

/// Physical description of the robot (JetAcker defaults from the paper and its code).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotSpec {
    /// Wheelbase H used by the action map, m (paper: 0.21).
    pub wheelbase: f64,
    /// Steering angle at δ̂ = 1, rad (paper's `max_rad`: 0.645).
    pub max_steer: f64,
    /// Proportional gain k_p on the yaw rate (paper: 1).
    pub yaw_gain: f64,
    /// Speed at v̂ = 1, m/s (paper: 1.0).
    pub max_speed: f64,
    /// Footprint length along the heading, m (JetAcker: 0.32).
    pub length: f64,
    /// Footprint width, m (JetAcker: 0.28).
    pub width: f64,
    /// Distance from the rear axle (the pose's reference point) back to the rear
    /// bumper, m. Default: the footprint centred on the wheelbase, (0.32 − 0.21)/2.
    pub rear_overhang: f64,
    /// Control period, s (paper: 0.1).
    pub dt: f64,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            wheelbase: 0.21,
            max_steer: 0.645,
            yaw_gain: 1.0,
            max_speed: 1.0,
            length: 0.32,
            width: 0.28,
            rear_overhang: 0.055,
            dt: 0.1,
        }
    }
}

/// A robot command in the policy's normalised units: (v̂, δ̂) ∈ [−1, 1]².
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Command {
    pub v: f64,
    pub steer: f64,
}

impl Command {
    pub const fn new(v: f64, steer: f64) -> Self {
        Self { v, steer }
    }
    /// Rounded to the nearest f32 values: a command stored or sent as f32 then means
    /// exactly what it meant when it was computed.
    pub fn quantized(self) -> Self {
        Self::new(self.v as f32 as f64, self.steer as f32 as f64)
    }

    /// Clamped into [−1, 1]²; a non-finite component becomes 0.
    pub fn sanitized(self) -> Self {
        let f = |x: f64| {
            if x.is_finite() {
                x.clamp(-1.0, 1.0)
            } else {
                0.0
            }
        };
        Self::new(f(self.v), f(self.steer))
    }
}

/// Linear and angular velocity that a command produces.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    pub v: f64,
    pub omega: f64,
}

impl RobotSpec {
    /// v = v̂·v_max; ω = k_p·(v/H)·tan(δ̂·max_rad).
    pub fn twist(&self, cmd: Command) -> Twist {
        let v = cmd.v * self.max_speed;
        let omega = self.yaw_gain * v / self.wheelbase * (cmd.steer * self.max_steer).tan();
        Twist { v, omega }
    }

    /// Path curvature of a command, κ = k_p·tan(δ̂·max_rad)/H (independent of speed).
    pub fn curvature(&self, steer: f64) -> f64 {
        self.yaw_gain * (steer * self.max_steer).tan() / self.wheelbase
    }

    /// The steering command that gives curvature κ, or `None` beyond the steering limit.
    pub fn steer_for_curvature(&self, kappa: f64) -> Option<f64> {
        let steer = (kappa * self.wheelbase / self.yaw_gain).atan() / self.max_steer;
        (steer.abs() <= 1.0).then_some(steer)
    }

    /// The footprint at a pose: a box offset forward from the rear axle.
    pub fn footprint(&self, pose: &Pose) -> OrientedBox {
        let centre_offset = self.length / 2.0 - self.rear_overhang;
        OrientedBox {
            center: pose.transform(Vec2::new(centre_offset, 0.0)),
            yaw: pose.theta,
            half_length: self.length / 2.0,
            half_width: self.width / 2.0,
        }
    }

    /// Pose after driving `twist` for `dt` seconds along an exact circular arc.
    pub fn integrate(&self, pose: &Pose, twist: Twist, dt: f64) -> Pose {
        integrate_arc(pose, twist.v, twist.omega, dt)
    }

    /// One control period under a (sanitised) command.
    pub fn step(&self, pose: &Pose, cmd: Command) -> Pose {
        self.integrate(pose, self.twist(cmd.sanitized()), self.dt)
    }
}

/// Exact integration of ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω over `dt`: the chord of the arc
/// has length v·dt·sinc(ω·dt/2) and points along the mid-arc heading θ + ω·dt/2.
pub fn integrate_arc(pose: &Pose, v: f64, omega: f64, dt: f64) -> Pose {
    let half = 0.5 * omega * dt;
    let chord = v * dt * sinc(half);
    let mid = pose.theta + half;
    Pose {
        x: pose.x + chord * mid.cos(),
        y: pose.y + chord * mid.sin(),
        theta: wrap_angle(pose.theta + omega * dt),
    }
}

/// sin(z)/z with its limit 1 at 0 (Taylor series below 1e-4, exact to f64 rounding there).
fn sinc(z: f64) -> f64 {
    if z.abs() < 1e-4 {
        1.0 - z * z / 6.0
    } else {
        z.sin() / z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn action_map_matches_paper() {
        let r = RobotSpec::default();
        let t = r.twist(Command::new(1.0, 1.0));
        assert_eq!(t.v, 1.0);
        assert!((t.omega - 0.645f64.tan() / 0.21).abs() < 1e-12);
        let t = r.twist(Command::new(-0.5, 0.5));
        assert!((t.omega - (-0.5 / 0.21) * (0.5f64 * 0.645).tan()).abs() < 1e-12);
    }

    #[test]
    fn quarter_circle_is_exact() {
        // ω·T = π/2 at radius R: the pose ends at (R, R) facing +y.
        let r = 0.5;
        let v = 1.0;
        let omega = v / r;
        let mut p = Pose::default();
        let steps = 100;
        let dt = (std::f64::consts::FRAC_PI_2 / omega) / steps as f64;
        for _ in 0..steps {
            p = integrate_arc(&p, v, omega, dt);
        }
        assert!((p.x - r).abs() < 1e-12, "{p:?}");
        assert!((p.y - r).abs() < 1e-12, "{p:?}");
        assert!((p.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn steer_inverse() {
        let r = RobotSpec::default();
        for s in [-1.0, -0.3, 0.0, 0.42, 1.0] {
            let k = r.curvature(s);
            assert!((r.steer_for_curvature(k).unwrap() - s).abs() < 1e-12);
        }
        assert!(r.steer_for_curvature(10.0).is_none());
    }

    #[test]
    fn footprint_placement() {
        let r = RobotSpec::default();
        let f = r.footprint(&Pose::new(1.0, 2.0, 0.0));
        assert!((f.center.x - (1.0 + 0.105)).abs() < 1e-12);
        assert_eq!(f.center.y, 2.0);
    }
}
