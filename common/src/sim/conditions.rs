//! What a real robot adds to a perfect simulator: LiDAR beams that return nothing,
//! odometry that drifts with the distance travelled, and commands that take effect some
//! control periods late. All are off by default, so the default benchmark, training and
//! evaluation are the ideal simulator's, byte for byte; an evaluation names the ones it
//! sweeps (range noise is the LiDAR's own `noise_std`).

use crate::geometry::{Pose, wrap_angle};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The conditions of one episode; every default is the value shown.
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
}

/// The largest actuation delay accepted, control periods (5 s at 10 Hz).
pub const MAX_ACTUATION_DELAY: u32 = 50;

impl RobotConditions {
    /// Whether every condition is off (the ideal simulator).
    pub fn is_ideal(&self) -> bool {
        *self == Self::default()
    }

    /// Refuses values no robot has, naming the field and the accepted range.
    pub fn validate(&self) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.beam_dropout) {
            return Err(format!(
                "conditions.beam_dropout = {}: must be a probability in [0, 1]",
                self.beam_dropout
            ));
        }
        if !(0.0..=0.5).contains(&self.odometry_drift) {
            return Err(format!(
                "conditions.odometry_drift = {}: must be a fraction of the distance in [0, 0.5]",
                self.odometry_drift
            ));
        }
        if self.actuation_delay > MAX_ACTUATION_DELAY {
            return Err(format!(
                "conditions.actuation_delay = {}: at most {MAX_ACTUATION_DELAY} control periods",
                self.actuation_delay
            ));
        }
        if self.actuation_delay_max > MAX_ACTUATION_DELAY {
            return Err(format!(
                "conditions.actuation_delay_max = {}: at most {MAX_ACTUATION_DELAY} control periods",
                self.actuation_delay_max
            ));
        }
        if self.actuation_delay_max != 0 && self.actuation_delay_max < self.actuation_delay {
            return Err(format!(
                "conditions.actuation_delay_max = {}: must be 0 or at least actuation_delay = {}",
                self.actuation_delay_max, self.actuation_delay
            ));
        }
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
    fn a_delayed_command_acts_that_many_periods_late() {
        let mut d = ActuationDelay::new(2);
        let out: Vec<_> = (1..=4).map(|i| d.push([i as f32, 0.0])[0]).collect();
        assert_eq!(out, [0.0, 0.0, 1.0, 2.0]);
        let mut none = ActuationDelay::new(0);
        assert_eq!(none.push([0.5, -0.5]), [0.5, -0.5]);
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
