//! What a real robot adds to a perfect simulator: LiDAR beams that return nothing, range
//! noise and a mount a little off, odometry that drifts with the distance travelled,
//! commands that take effect some control periods late, actuators that take time
//! ([`super::actuator`]), a body a few per cent off the assumed one, and control periods
//! of uneven length. All are off by default, so the default benchmark, training and
//! evaluation are the ideal simulator's, byte for byte; an evaluation names the ones it
//! sweeps, or a profile ([`RobotConditions::robot`]).

use crate::geometry::{Pose, wrap_angle};
use crate::sim::kinematics::RobotSpec;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// The conditions of one episode; every default is the value shown. The robot splits in
/// two here: the *assumed* robot ([`EnvConfig::robot`](super::env::EnvConfig), which
/// the observation and the planners are built for) and the *true* robot the simulator
/// moves ([`RobotConditions::true_robot`] and the actuator settings below).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotConditions {
    /// Probability that a beam returns nothing in a scan, read as +∞ like a real
    /// scanner's no-return, each beam and scan drawn independently (0).
    pub beam_dropout: f64,
    /// Odometry error per metre travelled, as a fraction (0; 0.01 = 1 cm per metre): each
    /// episode draws a scale error and a heading skew whose combined size is this.
    pub odometry_drift: f64,
    /// Control periods between a command and its effect; the robot keeps executing the
    /// older commands meanwhile, standing still at the start (0).
    pub actuation_delay: u32,
    /// Domain randomisation for training: when above `actuation_delay`, each episode
    /// draws its delay uniformly from `actuation_delay..=actuation_delay_max` (0: the
    /// delay is `actuation_delay` in every episode).
    pub actuation_delay_max: u32,
    /// The LiDAR's range noise σ, m, in place of the LiDAR's own `noise_std` (unset, or
    /// `"lidar"`: the LiDAR's own). Written as `"lidar"` when unset, so that a config read
    /// back over defaults that set it (the actors' training conditions) stays unset.
    #[serde(
        serialize_with = "write_lidar_noise",
        deserialize_with = "read_lidar_noise"
    )]
    pub lidar_noise: Option<f64>,
    /// Fastest the steering angle turns toward its command, rad/s (0: at once). A hobby
    /// servo: 2.15, its 0.645 rad of travel in 0.3 s.
    pub steering_slew: f64,
    /// Control periods the steering command waits after the speed command takes effect
    /// (0): a servo behind its own driver acts on the previous period's angle.
    pub steering_lag: u32,
    /// Largest change of speed, m/s² (0: none): |v_t − v_{t−1}| ≤ a·dt.
    pub accel_limit: f64,
    /// The true robot's wheelbase and width larger, and its steering angle at full
    /// command smaller, by this fraction than the assumed robot's (0; 0.03 = 3 %).
    pub body_mismatch: f64,
    /// The LiDAR turned this far counter-clockwise from where it is assumed, degrees (0).
    pub lidar_mount_yaw_deg: f64,
    /// The LiDAR this far to the left of where it is assumed, m (0).
    pub lidar_mount_offset: f64,
    /// σ of each control period's length, s (0): each step lasts dt + σ·N(0, 1), kept
    /// within [dt/2, 3dt/2]; the policy still acts at every step.
    pub dt_jitter: f64,
    /// Domain randomisation for training (false): each episode draws its conditions, all
    /// off with probability `ideal_share`, otherwise each one on its own uniformly
    /// between off and the value set here (whole periods for the delay and the lag; the
    /// LiDAR's σ between its own and `lidar_noise`).
    pub randomise: bool,
    /// The share of randomised episodes that run the ideal robot (0).
    pub ideal_share: f64,
    /// The share of the other randomised episodes that keep one condition alone, picked
    /// uniformly among those set here, at its own draw, the rest off (0). Drawn
    /// independently, a condition a robot may show by itself (a lagging servo with no
    /// delay) is rarely trained alone.
    pub solo_share: f64,
    /// With `randomise`, each actor's draws grow with its own env steps n: every range
    /// is scaled by (n − `ramp_start_steps`) / `ramp_steps`, kept in [0, 1], so
    /// training first learns the ideal robot (both 0: the full ranges from the start;
    /// an actor that restarts ramps again from its own start).
    pub ramp_start_steps: u64,
    pub ramp_steps: u64,
}

/// The conditions a solo draw picks from ([`RobotConditions::solo_share`]), by key.
pub const SOLO_CONDITIONS: [&str; 11] = [
    "beam_dropout",
    "odometry_drift",
    "lidar_noise",
    "actuation_delay",
    "steering_slew",
    "steering_lag",
    "accel_limit",
    "body_mismatch",
    "lidar_mount_yaw_deg",
    "lidar_mount_offset",
    "dt_jitter",
];

fn write_lidar_noise<S: serde::Serializer>(v: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match v {
        Some(x) => s.serialize_f64(*x),
        None => s.serialize_str("lidar"),
    }
}

fn read_lidar_noise<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    struct SigmaOrLidar;
    impl serde::de::Visitor<'_> for SigmaOrLidar {
        type Value = Option<f64>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(f, "a σ in metres or \"lidar\" (the LiDAR's own)")
        }
        fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Option<f64>, E> {
            Ok(Some(v))
        }
        fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Option<f64>, E> {
            Ok(Some(v as f64))
        }
        fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Option<f64>, E> {
            Ok(Some(v as f64))
        }
        fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Option<f64>, E> {
            match v {
                "lidar" => Ok(None),
                _ => Err(E::custom(format!(
                    "lidar_noise = {v:?}: a σ in metres or \"lidar\" (the LiDAR's own)"
                ))),
            }
        }
        fn visit_none<E: serde::de::Error>(self) -> Result<Option<f64>, E> {
            Ok(None)
        }
        fn visit_unit<E: serde::de::Error>(self) -> Result<Option<f64>, E> {
            Ok(None)
        }
    }
    d.deserialize_any(SigmaOrLidar)
}

/// Reads conditions from their keys (a table) or from a profile's name (`"ideal"`,
/// `"robot"`), so that a file laid over one that sets some can say `conditions =
/// "ideal"` instead of naming every key. Errors inside a table keep serde's wording
/// (the unknown key's name).
pub fn keys_or_profile<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<RobotConditions, D::Error> {
    struct KeysOrName;
    impl<'de> serde::de::Visitor<'de> for KeysOrName {
        type Value = RobotConditions;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            write!(
                f,
                "a table of conditions or a profile ({})",
                PROFILES.join(", ")
            )
        }
        fn visit_str<E: serde::de::Error>(self, name: &str) -> Result<RobotConditions, E> {
            RobotConditions::profile(name).ok_or_else(|| {
                E::custom(format!(
                    "{name:?} is not a profile ({}): name one or give the keys",
                    PROFILES.join(", ")
                ))
            })
        }
        fn visit_map<A: serde::de::MapAccess<'de>>(
            self,
            map: A,
        ) -> Result<RobotConditions, A::Error> {
            RobotConditions::deserialize(serde::de::value::MapAccessDeserializer::new(map))
        }
    }
    d.deserialize_any(KeysOrName)
}

/// [`keys_or_profile`] for a robot to select for, where the ideal robot (`"ideal"` or
/// no key set) means none besides the ideal one.
pub fn robot_or_profile<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> Result<Option<RobotConditions>, D::Error> {
    let c = keys_or_profile(d)?;
    Ok((!c.is_ideal()).then_some(c))
}

/// Writes a robot to select for as [`robot_or_profile`] reads it back: its keys, or
/// `"ideal"` for none (TOML has no null, and a missing key would read as the default).
pub fn write_robot_or_ideal<S: serde::Serializer>(
    robot: &Option<RobotConditions>,
    s: S,
) -> Result<S::Ok, S::Error> {
    match robot {
        Some(c) => c.serialize(s),
        None => s.serialize_str("ideal"),
    }
}

/// The largest actuation delay accepted, control periods (5 s at 10 Hz).
pub const MAX_ACTUATION_DELAY: u32 = 50;

/// A named set of conditions (`--conditions NAME`): `ideal` (all off) or `robot`.
pub const PROFILES: [&str; 2] = ["ideal", "robot"];

impl RobotConditions {
    /// A JetAcker-class robot: every condition at once, at the values in
    /// docs/simulator.md "The robot profile" (`deploy/conditions/robot.toml` holds the
    /// same values as a file to copy).
    pub fn robot() -> Self {
        Self {
            beam_dropout: 0.05,
            odometry_drift: 0.01,
            actuation_delay: 2,
            lidar_noise: Some(0.02),
            steering_slew: 2.15,
            steering_lag: 1,
            accel_limit: 1.0,
            body_mismatch: 0.03,
            lidar_mount_yaw_deg: 2.0,
            lidar_mount_offset: 0.01,
            dt_jitter: 0.01,
            ..Self::default()
        }
    }

    /// The profile called `name`, if there is one.
    pub fn profile(name: &str) -> Option<Self> {
        match name {
            "ideal" => Some(Self::default()),
            "robot" => Some(Self::robot()),
            _ => None,
        }
    }

    /// Whether every condition is off (the ideal simulator).
    pub fn is_ideal(&self) -> bool {
        *self == Self::default()
    }

    /// Whether the actuators follow commands at once (no slew, lag or acceleration limit).
    pub fn instant_actuators(&self) -> bool {
        self.steering_slew == 0.0 && self.steering_lag == 0 && self.accel_limit == 0.0
    }

    /// The robot the simulator moves, given the one assumed: wheelbase and width ×(1 + m),
    /// steering angle at full command ×(1 − m), for m = `body_mismatch`.
    pub fn true_robot(&self, assumed: &RobotSpec) -> RobotSpec {
        let m = self.body_mismatch;
        if m == 0.0 {
            return *assumed;
        }
        RobotSpec {
            wheelbase: assumed.wheelbase * (1.0 + m),
            width: assumed.width * (1.0 + m),
            max_steer: assumed.max_steer * (1.0 - m),
            ..*assumed
        }
    }

    /// Refuses values no robot has, naming the field and the accepted range.
    pub fn validate(&self) -> Result<(), String> {
        let range = |name: &str, v: f64, lo: f64, hi: f64, what: &str| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(format!(
                    "conditions.{name} = {v}: must be {what} in [{lo}, {hi}]"
                ))
            }
        };
        range("beam_dropout", self.beam_dropout, 0.0, 1.0, "a probability")?;
        range(
            "odometry_drift",
            self.odometry_drift,
            0.0,
            0.5,
            "a fraction of the distance",
        )?;
        for (name, v) in [
            ("actuation_delay", self.actuation_delay),
            ("actuation_delay_max", self.actuation_delay_max),
            ("steering_lag", self.steering_lag),
        ] {
            if v > MAX_ACTUATION_DELAY {
                return Err(format!(
                    "conditions.{name} = {v}: at most {MAX_ACTUATION_DELAY} control periods"
                ));
            }
        }
        if self.actuation_delay_max != 0 && self.actuation_delay_max < self.actuation_delay {
            return Err(format!(
                "conditions.actuation_delay_max = {}: must be 0 or at least actuation_delay = {}",
                self.actuation_delay_max, self.actuation_delay
            ));
        }
        if let Some(s) = self.lidar_noise {
            range("lidar_noise", s, 0.0, 1.0, "a standard deviation in metres")?;
        }
        range(
            "steering_slew",
            self.steering_slew,
            0.0,
            100.0,
            "a rate in rad/s (0: instant)",
        )?;
        range(
            "accel_limit",
            self.accel_limit,
            0.0,
            100.0,
            "an acceleration in m/s² (0: none)",
        )?;
        range("body_mismatch", self.body_mismatch, -0.2, 0.2, "a fraction")?;
        range(
            "lidar_mount_yaw_deg",
            self.lidar_mount_yaw_deg,
            -30.0,
            30.0,
            "an angle in degrees",
        )?;
        range(
            "lidar_mount_offset",
            self.lidar_mount_offset,
            -0.1,
            0.1,
            "a distance in metres",
        )?;
        range(
            "dt_jitter",
            self.dt_jitter,
            0.0,
            0.05,
            "a standard deviation in seconds",
        )?;
        range("ideal_share", self.ideal_share, 0.0, 1.0, "a probability")?;
        range("solo_share", self.solo_share, 0.0, 1.0, "a probability")?;
        Ok(())
    }

    /// This episode's actuation delay: `actuation_delay`, or with randomisation a draw
    /// from `actuation_delay..=actuation_delay_max` (no draw without it, so a fixed
    /// delay leaves `rng`'s stream as it was).
    pub fn draw_actuation_delay<R: Rng>(&self, rng: &mut R) -> u32 {
        if self.actuation_delay_max > self.actuation_delay {
            rng.random_range(self.actuation_delay..=self.actuation_delay_max)
        } else {
            self.actuation_delay
        }
    }

    /// Whether randomised ranges ramp in with an actor's steps ([`Self::ramp_scale`]).
    pub fn ramps(&self) -> bool {
        self.randomise && (self.ramp_steps > 0 || self.ramp_start_steps > 0)
    }

    /// The scale of the randomised ranges after `steps` env steps of one actor.
    pub fn ramp_scale(&self, steps: u64) -> f64 {
        if self.ramp_steps == 0 {
            return if steps >= self.ramp_start_steps {
                1.0
            } else {
                0.0
            };
        }
        (steps.saturating_sub(self.ramp_start_steps) as f64 / self.ramp_steps as f64).min(1.0)
    }

    /// This episode's conditions: these, or with `randomise` a draw (see there). Draws
    /// nothing unless `randomise`, so fixed conditions leave `rng`'s stream as it was.
    pub fn draw<R: Rng>(&self, rng: &mut R) -> Self {
        self.draw_scaled(rng, 1.0)
    }

    /// [`Self::draw`] with every randomised range scaled by `scale` in [0, 1] (the
    /// ramp: [`Self::ramp_scale`]).
    pub fn draw_scaled<R: Rng>(&self, rng: &mut R, scale: f64) -> Self {
        if !self.randomise {
            return *self;
        }
        let k = scale.clamp(0.0, 1.0);
        let fixed = Self {
            randomise: false,
            ideal_share: 0.0,
            solo_share: 0.0,
            ramp_start_steps: 0,
            ramp_steps: 0,
            ..*self
        };
        if rng.random::<f64>() < self.ideal_share {
            return Self::default();
        }
        let mut u = |x: f64| k * x * rng.random::<f64>();
        // A σ drawn at 0 is the LiDAR's own (reset keeps the larger): none says so, and an
        // episode drawn at scale 0 then reads as the ideal robot it is.
        let lidar_noise = fixed.lidar_noise.map(&mut u).filter(|s| *s > 0.0);
        let mut out = Self {
            beam_dropout: u(fixed.beam_dropout),
            odometry_drift: u(fixed.odometry_drift),
            lidar_noise,
            steering_slew: 0.0,
            accel_limit: 0.0,
            body_mismatch: u(fixed.body_mismatch),
            lidar_mount_yaw_deg: u(fixed.lidar_mount_yaw_deg),
            lidar_mount_offset: u(fixed.lidar_mount_offset),
            dt_jitter: u(fixed.dt_jitter),
            ..fixed
        };
        // A slew or acceleration limit is milder the larger it is: draw its inverse, the
        // time a full swing takes, as a fraction t of the value set's; under 1/20 of it
        // the swing ends within a period anyway, so the actuator is instant.
        let slower = |limit: f64, t: f64| if t < 0.05 { 0.0 } else { limit / t };
        if fixed.steering_slew > 0.0 {
            let t = k * rng.random::<f64>();
            out.steering_slew = slower(fixed.steering_slew, t);
        }
        if fixed.accel_limit > 0.0 {
            let t = k * rng.random::<f64>();
            out.accel_limit = slower(fixed.accel_limit, t);
        }
        let periods = |max: u32| (k * f64::from(max)).round() as u32;
        let delay = periods(fixed.actuation_delay.max(fixed.actuation_delay_max));
        out.actuation_delay = rng.random_range(0..=delay);
        out.actuation_delay_max = 0;
        out.steering_lag = rng.random_range(0..=periods(fixed.steering_lag));
        // Last, and only when asked for, so that without it the stream is as it was.
        if self.solo_share > 0.0 && rng.random::<f64>() < self.solo_share {
            let set: Vec<&str> = SOLO_CONDITIONS
                .into_iter()
                .filter(|k| !fixed.only(k).is_ideal())
                .collect();
            if !set.is_empty() {
                out = out.only(set[rng.random_range(0..set.len())]);
            }
        }
        out
    }

    /// These conditions with every one but `key` (of [`SOLO_CONDITIONS`]) off.
    pub fn only(&self, key: &str) -> Self {
        let mut o = Self::default();
        match key {
            "beam_dropout" => o.beam_dropout = self.beam_dropout,
            "odometry_drift" => o.odometry_drift = self.odometry_drift,
            "lidar_noise" => o.lidar_noise = self.lidar_noise,
            "actuation_delay" => {
                o.actuation_delay = self.actuation_delay;
                o.actuation_delay_max = self.actuation_delay_max;
            }
            "steering_slew" => o.steering_slew = self.steering_slew,
            "steering_lag" => o.steering_lag = self.steering_lag,
            "accel_limit" => o.accel_limit = self.accel_limit,
            "body_mismatch" => o.body_mismatch = self.body_mismatch,
            "lidar_mount_yaw_deg" => o.lidar_mount_yaw_deg = self.lidar_mount_yaw_deg,
            "lidar_mount_offset" => o.lidar_mount_offset = self.lidar_mount_offset,
            "dt_jitter" => o.dt_jitter = self.dt_jitter,
            _ => {}
        }
        o
    }
}

/// Sets each beam of `ranges` to +∞ with probability `p`.
pub fn drop_beams<R: Rng>(ranges: &mut [f32], p: f64, rng: &mut R) {
    if p <= 0.0 {
        return;
    }
    for r in ranges {
        if rng.random::<f64>() < p {
            *r = f32::INFINITY;
        }
    }
}

/// Dead reckoning with a constant error per episode: every true displacement, seen in
/// the robot's frame, is measured scaled by (1 + ε) and turned by φ, with ε = d·cos a
/// and φ = d·sin a for a drawn angle a, so a straight metre ends about d metres off; a
/// turn is measured scaled by (1 + ε) too.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odometry {
    pose: Pose,
    scale: f64,
    skew: f64,
}

impl Odometry {
    /// Starts at `start` (where odometry is exact) with drift `d`; `rng` draws its error.
    pub fn new<R: Rng>(start: Pose, d: f64, rng: &mut R) -> Self {
        let (scale, skew) = if d > 0.0 {
            let a = rng.random::<f64>() * std::f64::consts::TAU;
            (d * a.cos(), d * a.sin())
        } else {
            (0.0, 0.0)
        };
        Self {
            pose: start,
            scale,
            skew,
        }
    }

    /// The measured pose, in the world frame.
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// Accounts for the true motion from `from` to `to`.
    pub fn advance(&mut self, from: &Pose, to: &Pose) {
        if self.scale == 0.0 && self.skew == 0.0 {
            // Exact odometry follows the true pose with no rounding of its own.
            self.pose = *to;
            return;
        }
        // The true displacement in the robot frame at `from`: R(−θ)·(p₁ − p₀).
        let d = to.position() - from.position();
        let (s, c) = from.theta.sin_cos();
        let (fx, fy) = (c * d.x + s * d.y, -s * d.x + c * d.y);
        // Measured: (1 + ε)·R(φ)·d, and (1 + ε)·Δθ.
        let k = 1.0 + self.scale;
        let (ss, cs) = self.skew.sin_cos();
        let (mx, my) = (k * (cs * fx - ss * fy), k * (ss * fx + cs * fy));
        let turn = k * wrap_angle(to.theta - from.theta);
        let (so, co) = self.pose.theta.sin_cos();
        self.pose = Pose::new(
            self.pose.x + co * mx - so * my,
            self.pose.y + so * mx + co * my,
            wrap_angle(self.pose.theta + turn),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn a_straight_metre_drifts_by_the_stated_fraction_and_exact_odometry_is_exact() {
        for seed in 0..20 {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            let start = Pose::new(1.0, 2.0, 0.7);
            let mut odo = Odometry::new(start, 0.03, &mut rng);
            let mut exact = Odometry::new(start, 0.0, &mut rng);
            let mut p = start;
            for _ in 0..100 {
                let q = Pose::new(
                    p.x + 0.01 * p.theta.cos(),
                    p.y + 0.01 * p.theta.sin(),
                    p.theta,
                );
                odo.advance(&p, &q);
                exact.advance(&p, &q);
                p = q;
            }
            let off = (odo.pose().position() - p.position()).norm();
            assert!(
                (off - 0.03).abs() < 1e-3,
                "seed {seed}: {off} m off after 1 m"
            );
            assert_eq!(exact.pose(), p);
        }
    }

    #[test]
    fn beams_drop_at_the_stated_rate_and_none_at_zero() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut r = vec![1.0f32; 100_000];
        drop_beams(&mut r, 0.0, &mut rng);
        assert!(r.iter().all(|&x| x == 1.0));
        drop_beams(&mut r, 0.2, &mut rng);
        let dropped = r.iter().filter(|x| x.is_infinite()).count() as f64 / r.len() as f64;
        assert!((dropped - 0.2).abs() < 0.005, "{dropped}");
    }

    #[test]
    fn values_no_robot_has_are_refused_by_name() {
        let bad = |c: RobotConditions| c.validate().unwrap_err();
        assert!(
            bad(RobotConditions {
                beam_dropout: 1.5,
                ..Default::default()
            })
            .contains("beam_dropout")
        );
        assert!(
            bad(RobotConditions {
                odometry_drift: -0.1,
                ..Default::default()
            })
            .contains("odometry_drift")
        );
        assert!(
            bad(RobotConditions {
                actuation_delay: 99,
                ..Default::default()
            })
            .contains("actuation_delay")
        );
        assert!(
            bad(RobotConditions {
                actuation_delay: 3,
                actuation_delay_max: 2,
                ..Default::default()
            })
            .contains("actuation_delay_max")
        );
        assert!(
            bad(RobotConditions {
                actuation_delay_max: 51,
                ..Default::default()
            })
            .contains("actuation_delay_max")
        );
        assert!(
            RobotConditions::default().validate().is_ok() && RobotConditions::default().is_ideal()
        );
    }

    #[test]
    fn a_randomised_delay_covers_its_range_and_a_fixed_one_draws_nothing() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let random = RobotConditions {
            actuation_delay: 1,
            actuation_delay_max: 3,
            ..Default::default()
        };
        let mut seen = [0usize; 5];
        for _ in 0..4000 {
            seen[random.draw_actuation_delay(&mut rng) as usize] += 1;
        }
        assert_eq!(seen[0] + seen[4], 0, "outside 1..=3: {seen:?}");
        for (d, &n) in seen.iter().enumerate().take(4).skip(1) {
            assert!(
                (1150..1520).contains(&n),
                "delay {d} drawn {n} times of 4000"
            );
        }
        let fixed = RobotConditions {
            actuation_delay: 2,
            ..Default::default()
        };
        let before = rng.clone();
        assert_eq!(fixed.draw_actuation_delay(&mut rng), 2);
        assert_eq!(rng, before, "a fixed delay must not draw");
    }
}
