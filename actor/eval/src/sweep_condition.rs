//! The conditions a sweep runs through, one at a time, and the values each takes: a
//! real robot's (sensing, latency, actuators, body, timing), the named `robot` profile
//! as a whole, and the clearance tiers. Each sets its own key of the simulator's
//! settings and nothing else (tested).

use deadend_common::sim::conditions::RobotConditions;
use deadend_common::sim::env::EnvConfig;
use deadend_common::world::scenario::{Scenario, Tier};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// A condition of the sweep and the values it takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Condition {
    /// LiDAR range noise σ, m: 0.01 (the simulator's), 0.02, 0.03, 0.05.
    LidarNoise,
    /// Probability that a beam returns nothing: 0, 5, 20 %.
    BeamDropout,
    /// Odometry error per metre travelled: 0, 1, 3 %.
    OdometryDrift,
    /// Control periods between a command and its effect: 0, 1, 2, 3.
    ActuationDelay,
    /// Seconds the steering takes from straight to full lock: 0 (instant), 0.15, 0.3
    /// (a hobby servo), 0.6.
    SteeringSlew,
    /// Control periods the steering acts after the speed: 0, 1, 2.
    SteeringLag,
    /// Seconds from rest to full speed under the acceleration limit: 0 (instant), 0.5,
    /// 1, 2.
    AccelLimit,
    /// True wheelbase and width larger, steering smaller, than assumed: 0, 1, 3, 5 %.
    BodyMismatch,
    /// LiDAR mounted turned from where it is assumed: 0, 1, 2, 4°.
    LidarMountYaw,
    /// LiDAR mounted to the left of where it is assumed: 0, 0.5, 1, 2 cm.
    LidarMountOffset,
    /// σ of the control period's length: 0, 5, 10, 20 ms.
    DtJitter,
    /// The `robot` profile: 0 the ideal robot, 1 every condition at the profile's value.
    Robot,
    /// Room around the robot per side, m, one value per tier (easy 0.13, medium 0.105,
    /// hard 0.08, tight 0.04, extreme 0.02): each value runs that tier's instances.
    Clearance,
}

/// Clearance per side of each tier in [`Tier::ALL`] with the generator's defaults
/// (a test holds it to `GeneratorConfig::tier_clearance`).
const TIER_CLEARANCE: [f64; 5] = [0.13, 0.105, 0.08, 0.04, 0.02];

/// The tier whose clearance per side is `v`.
fn tier_at(v: f64) -> Option<Tier> {
    let k = TIER_CLEARANCE.iter().position(|c| *c == v)?;
    Some(Tier::ALL[k])
}

/// A limit that makes a change of `full` take `t` seconds (0: no limit).
fn rate_for(full: f64, t: f64) -> f64 {
    if t > 0.0 { full / t } else { 0.0 }
}

impl Condition {
    /// Every condition: the robot's one at a time ([`Self::ROBOT`]), the whole profile
    /// and the clearance tiers.
    pub const ALL: [Condition; 13] = {
        let mut all = [Condition::Robot; 13];
        let mut i = 0;
        while i < Self::ROBOT.len() {
            all[i] = Self::ROBOT[i];
            i += 1;
        }
        all[12] = Condition::Clearance;
        all
    };
    /// A real robot's conditions one at a time: what `deadend-eval sweep` runs when it
    /// names none.
    pub const ROBOT: [Condition; 11] = [
        Condition::LidarNoise,
        Condition::BeamDropout,
        Condition::OdometryDrift,
        Condition::ActuationDelay,
        Condition::SteeringSlew,
        Condition::SteeringLag,
        Condition::AccelLimit,
        Condition::BodyMismatch,
        Condition::LidarMountYaw,
        Condition::LidarMountOffset,
        Condition::DtJitter,
    ];

    /// The values swept, in the condition's own unit (the first is the default).
    pub fn values(self) -> &'static [f64] {
        match self {
            Condition::LidarNoise => &[0.01, 0.02, 0.03, 0.05],
            Condition::BeamDropout => &[0.0, 0.05, 0.20],
            Condition::OdometryDrift => &[0.0, 0.01, 0.03],
            Condition::ActuationDelay => &[0.0, 1.0, 2.0, 3.0],
            Condition::SteeringSlew => &[0.0, 0.15, 0.3, 0.6],
            Condition::SteeringLag => &[0.0, 1.0, 2.0],
            Condition::AccelLimit => &[0.0, 0.5, 1.0, 2.0],
            Condition::BodyMismatch => &[0.0, 0.01, 0.03, 0.05],
            Condition::LidarMountYaw => &[0.0, 1.0, 2.0, 4.0],
            Condition::LidarMountOffset => &[0.0, 0.005, 0.01, 0.02],
            Condition::DtJitter => &[0.0, 0.005, 0.01, 0.02],
            Condition::Robot => &[0.0, 1.0],
            Condition::Clearance => &TIER_CLEARANCE,
        }
    }

    /// The instances a value runs on: a tier's for clearance, all of them otherwise
    /// (borrowed: the robot conditions copy nothing).
    pub fn instances(self, v: f64, scenarios: &[Scenario]) -> Cow<'_, [Scenario]> {
        match self {
            Condition::Clearance => {
                let tier = tier_at(v);
                Cow::Owned(
                    scenarios
                        .iter()
                        .filter(|s| Some(s.tier) == tier)
                        .cloned()
                        .collect(),
                )
            }
            _ => Cow::Borrowed(scenarios),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Condition::LidarNoise => "lidar-noise",
            Condition::BeamDropout => "beam-dropout",
            Condition::OdometryDrift => "odometry-drift",
            Condition::ActuationDelay => "actuation-delay",
            Condition::SteeringSlew => "steering-slew",
            Condition::SteeringLag => "steering-lag",
            Condition::AccelLimit => "accel-limit",
            Condition::BodyMismatch => "body-mismatch",
            Condition::LidarMountYaw => "lidar-mount-yaw",
            Condition::LidarMountOffset => "lidar-mount-offset",
            Condition::DtJitter => "dt-jitter",
            Condition::Robot => "robot",
            Condition::Clearance => "clearance",
        }
    }

    /// The axis label of the plots and tables.
    pub fn label(self) -> &'static str {
        match self {
            Condition::LidarNoise => "LiDAR noise σ, m",
            Condition::BeamDropout => "beam dropout, %",
            Condition::OdometryDrift => "odometry drift, % of distance",
            Condition::ActuationDelay => "actuation delay, control steps",
            Condition::SteeringSlew => "steering time to full lock, s",
            Condition::SteeringLag => "steering lag, control steps",
            Condition::AccelLimit => "time from rest to full speed, s",
            Condition::BodyMismatch => "body mismatch, %",
            Condition::LidarMountYaw => "LiDAR mount yaw, °",
            Condition::LidarMountOffset => "LiDAR mount offset, cm",
            Condition::DtJitter => "control-period jitter σ, ms",
            Condition::Robot => "robot profile (0 ideal, 1 on)",
            Condition::Clearance => "clearance per side, m (tier)",
        }
    }

    /// A value in the label's unit, as the plots' axis shows it.
    pub fn plotted(self, v: f64) -> f64 {
        match self {
            Condition::BeamDropout | Condition::OdometryDrift | Condition::BodyMismatch => {
                100.0 * v
            }
            Condition::LidarMountOffset => 100.0 * v,
            Condition::DtJitter => 1000.0 * v,
            _ => v,
        }
    }

    /// A value as the label's unit shows it.
    pub fn show(self, v: f64) -> String {
        match self {
            Condition::LidarNoise | Condition::SteeringSlew => format!("{v:.2}"),
            Condition::BeamDropout
            | Condition::OdometryDrift
            | Condition::BodyMismatch
            | Condition::DtJitter => format!("{:.0}", self.plotted(v)),
            Condition::LidarMountOffset | Condition::AccelLimit => {
                format!("{:.1}", self.plotted(v))
            }
            Condition::ActuationDelay
            | Condition::SteeringLag
            | Condition::LidarMountYaw
            | Condition::Robot => format!("{v:.0}"),
            Condition::Clearance => {
                format!("{v:.3} ({})", tier_at(v).map_or("?", Tier::name))
            }
        }
    }

    /// `base` with this condition set to `v` (the others as they are).
    pub fn apply(self, v: f64, base: &EnvConfig) -> EnvConfig {
        let mut cfg = *base;
        let c = &mut cfg.conditions;
        match self {
            Condition::LidarNoise => {
                cfg.lidar.noise_std = v;
                c.lidar_noise = None;
            }
            Condition::BeamDropout => c.beam_dropout = v,
            Condition::OdometryDrift => c.odometry_drift = v,
            Condition::ActuationDelay => c.actuation_delay = v as u32,
            Condition::SteeringSlew => c.steering_slew = rate_for(base.robot.max_steer, v),
            Condition::SteeringLag => c.steering_lag = v as u32,
            Condition::AccelLimit => c.accel_limit = rate_for(base.robot.max_speed, v),
            Condition::BodyMismatch => c.body_mismatch = v,
            Condition::LidarMountYaw => c.lidar_mount_yaw_deg = v,
            Condition::LidarMountOffset => c.lidar_mount_offset = v,
            Condition::DtJitter => c.dt_jitter = v,
            Condition::Robot => {
                *c = if v > 0.0 {
                    RobotConditions::robot()
                } else {
                    RobotConditions::default()
                }
            }
            // The instances change, not the environment.
            Condition::Clearance => {}
        }
        cfg
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use deadend_common::world::generator::GeneratorConfig;

    #[test]
    fn clearance_values_are_the_tiers_and_pick_their_instances() {
        let cfg = GeneratorConfig::default();
        for (k, tier) in Tier::ALL.into_iter().enumerate() {
            let (side, _) = cfg.tier_clearance(tier);
            assert!((side - TIER_CLEARANCE[k]).abs() < 1e-9, "{tier:?}: {side}");
        }
        let specs = deadend_common::world::generator::benchmark_specs(1, 0);
        let scenarios =
            deadend_common::world::generator::generate_all(&[specs[0], specs[120]], &cfg).unwrap();
        let hard = Condition::Clearance.instances(0.08, &scenarios);
        assert!(!hard.is_empty() && hard.iter().all(|s| s.tier == Tier::Hard));
        assert!(Condition::Clearance.instances(0.02, &scenarios).is_empty());
        assert_eq!(
            Condition::LidarNoise.instances(0.02, &scenarios).len(),
            scenarios.len()
        );
        assert_eq!(Condition::Clearance.show(0.04), "0.040 (tight)");
    }

    /// Every key a condition may set, as (name, value) in a comparable form.
    fn keys(cfg: &EnvConfig) -> Vec<(&'static str, String)> {
        let c = &cfg.conditions;
        vec![
            ("lidar.noise_std", cfg.lidar.noise_std.to_string()),
            ("lidar_noise", format!("{:?}", c.lidar_noise)),
            ("beam_dropout", c.beam_dropout.to_string()),
            ("odometry_drift", c.odometry_drift.to_string()),
            ("actuation_delay", c.actuation_delay.to_string()),
            ("steering_slew", c.steering_slew.to_string()),
            ("steering_lag", c.steering_lag.to_string()),
            ("accel_limit", c.accel_limit.to_string()),
            ("body_mismatch", c.body_mismatch.to_string()),
            ("lidar_mount_yaw_deg", c.lidar_mount_yaw_deg.to_string()),
            ("lidar_mount_offset", c.lidar_mount_offset.to_string()),
            ("dt_jitter", c.dt_jitter.to_string()),
        ]
    }

    #[test]
    fn all_is_the_robots_conditions_then_the_profile_and_the_clearance() {
        assert_eq!(Condition::ALL[..11], Condition::ROBOT);
        assert_eq!(
            Condition::ALL[11..],
            [Condition::Robot, Condition::Clearance]
        );
    }

    #[test]
    fn each_condition_sets_only_its_own_key_and_starts_at_the_default() {
        let base = EnvConfig::default();
        let before = keys(&base);
        for c in Condition::ROBOT {
            let v = *c.values().last().unwrap();
            let cfg = c.apply(v, &base);
            cfg.conditions.validate().unwrap();
            let changed: Vec<_> = keys(&cfg)
                .into_iter()
                .zip(&before)
                .filter(|(a, b)| a != *b)
                .map(|(a, _)| a.0)
                .collect();
            let own = match c {
                Condition::LidarNoise => "lidar.noise_std",
                Condition::LidarMountYaw => "lidar_mount_yaw_deg",
                _ => &c.name().replace('-', "_"),
            };
            assert_eq!(changed, [own], "{c:?}");
            // The first value of each is the simulator's default.
            let first = c.apply(c.values()[0], &base);
            assert_eq!(keys(&first), before, "{c:?}");
            assert_eq!(first.robot, base.robot, "{c:?}");
        }
        let robot = Condition::Robot.apply(1.0, &base);
        assert_eq!(robot.conditions, RobotConditions::robot());
        assert!(Condition::Robot.apply(0.0, &base).conditions.is_ideal());
    }

    #[test]
    fn the_actuator_axes_are_times_a_full_swing_takes() {
        let base = EnvConfig::default();
        let slew = Condition::SteeringSlew
            .apply(0.3, &base)
            .conditions
            .steering_slew;
        assert!((slew - 2.15).abs() < 1e-12, "0.645 rad in 0.3 s: {slew}");
        let accel = Condition::AccelLimit
            .apply(1.0, &base)
            .conditions
            .accel_limit;
        assert_eq!(accel, 1.0);
        assert_eq!(
            Condition::SteeringSlew
                .apply(0.0, &base)
                .conditions
                .steering_slew,
            0.0
        );
    }
}
