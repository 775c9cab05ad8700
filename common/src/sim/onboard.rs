//! The observation as a robot builds it on board, from what it has: a LiDAR scan, its
//! odometry, the goal in the odometry frame, the commands it sent and the blocked steps
//! it counted. The simulator builds every observation through the same
//! [`OnBoardObservation`], so a robot that feeds it its own sensors feeds the policy the
//! numbers it was trained on.
//!
//! A robot's scan rarely has the simulator's layout (360 beams, beam i at i·1°
//! counter-clockwise from straight ahead); [`resample_scan`] maps a ROS
//! `sensor_msgs/LaserScan`-like scan onto it.

use crate::geometry::{Pose, Vec2};
use crate::sim::env::EnvConfig;
use crate::sim::kinematics::{Command, Twist};
use crate::sim::observation::{self, OBS_DIM, Variant};
use std::f64::consts::TAU;

/// The observation builder of one robot: its layout, the body's ranges the clearance
/// layouts subtract, the collision limit the contact count is over, and the two last
/// commands the commands layout recalls.
#[derive(Debug, Clone)]
pub struct OnBoardObservation {
    variant: Variant,
    /// [`observation::body_ranges`] for the clearance layouts (empty for the others).
    body: Vec<f32>,
    /// The scan less `body`, the clearance layouts' input.
    clearances: Vec<f32>,
    /// The (sanitised) commands sent one and two periods ago.
    sent: [[f32; 2]; 2],
    max_collisions: u32,
}

impl OnBoardObservation {
    /// The builder for the robot, LiDAR and layout of `cfg` (the assumed robot: the one
    /// the robot believes it is).
    pub fn new(cfg: &EnvConfig) -> Self {
        Self {
            variant: cfg.observation,
            body: if cfg.observation.measures_clearance() {
                observation::body_ranges(&cfg.robot, cfg.lidar.mount_x, cfg.lidar.beams)
            } else {
                Vec::new()
            },
            clearances: Vec::with_capacity(cfg.lidar.beams),
            sent: [[0.0; 2]; 2],
            max_collisions: cfg.max_collisions,
        }
    }

    pub fn variant(&self) -> Variant {
        self.variant
    }

    /// A new episode: no command sent yet.
    pub fn reset(&mut self) {
        self.sent = [[0.0; 2]; 2];
    }

    /// Records the action (v̂, δ̂) just sent, as the robot executes it: clamped to
    /// [−1, 1], a non-finite value read as 0.
    pub fn sent(&mut self, action: [f32; 2]) {
        let c = Command::new(action[0] as f64, action[1] as f64).sanitized();
        self.sent = [[c.v as f32, c.steer as f32], self.sent[0]];
    }

    /// The observation for `ranges` (the simulator's beam layout, metres; +∞ or NaN for
    /// no return), the odometry `pose` (rear axle) and the `goal` in its frame, the
    /// `measured` motion of the last period (zero after a blocked one) and the episode's
    /// `blocked_steps` so far.
    pub fn build(
        &mut self,
        ranges: &[f32],
        pose: &Pose,
        goal: Vec2,
        measured: Twist,
        blocked_steps: u32,
    ) -> [f32; OBS_DIM] {
        let mut obs = [0.0f32; OBS_DIM];
        let scan = if self.body.is_empty() {
            ranges
        } else {
            assert_eq!(ranges.len(), self.body.len(), "one range per beam");
            self.clearances.clear();
            // r − b(φ): a return inside the body's edge reads 0; NaN stays NaN (clip).
            self.clearances.extend(
                ranges
                    .iter()
                    .zip(&self.body)
                    .map(|(&r, &b)| if r - b < 0.0 { 0.0 } else { r - b }),
            );
            &self.clearances
        };
        observation::build(self.variant, scan, pose, goal, measured, &mut obs);
        if self.variant.recalls_commands() {
            let [last, before] = self.sent;
            obs[observation::COMMANDS].copy_from_slice(&[last[0], last[1], before[0], before[1]]);
        }
        if self.variant.counts_contacts() {
            // k / K: the blocked steps so far over the limit that ends the episode.
            obs[observation::CONTACTS] = blocked_steps as f32 / self.max_collisions.max(1) as f32;
        }
        obs
    }
}

/// A LiDAR scan as ROS's `sensor_msgs/LaserScan` carries it: beam j at `angle_min + j ·
/// angle_increment` radians, counter-clockwise from the sensor's forward axis.
#[derive(Debug, Clone, Copy)]
pub struct LaserScan<'a> {
    pub angle_min: f64,
    pub angle_increment: f64,
    pub ranges: &'a [f32],
    pub range_min: f32,
    pub range_max: f32,
}

/// `scan` on the simulator's `beams` beams (beam i at i·2π/beams), into `out`: each
/// beam takes the nearest valid return of the scan's beams within its own sector (half
/// a beam's width either side, the sector's end excluded), or of the scan's nearest beam
/// when the scan is coarser.
/// As the simulator reads them: a return nearer than `range_min` (or −∞, ROS's "too
/// close") reads `range_min`, one beyond `range_max` (or +∞) reads +∞, no return; NaN
/// is no measurement and a sector with only NaN reads NaN. A sector outside the scan's
/// field of view reads +∞, as if free: the policy was trained on a full circle.
pub fn resample_scan(scan: &LaserScan<'_>, beams: usize, out: &mut Vec<f32>) {
    out.clear();
    let n = scan.ranges.len();
    if n == 0 || !scan.angle_increment.is_finite() || scan.angle_increment == 0.0 {
        out.resize(beams, f32::INFINITY);
        return;
    }
    let width = TAU / beams as f64;
    let read = |r: f32| -> Option<f32> {
        if r.is_nan() {
            None
        } else if r < scan.range_min {
            // −∞ and anything nearer than the sensor measures: an obstacle at the minimum.
            Some(scan.range_min)
        } else if r > scan.range_max {
            Some(f32::INFINITY)
        } else {
            Some(r)
        }
    };
    let inc = scan.angle_increment;
    // Beams per full turn: an index past either end of the scan wraps by it.
    let turn = (TAU / inc.abs()).round() as i64;
    let half = (width / 2.0) / inc.abs();
    for i in 0..beams {
        let phi = i as f64 * width;
        // Where φ lies along the scan, in beams from beam 0 (either direction of turn).
        let at = ((phi - scan.angle_min) / inc).rem_euclid(TAU / inc.abs());
        // The sector [at − half, at + half): a scan beam on a boundary belongs to one sector.
        let (lo, hi) = ((at - half).ceil() as i64, (at + half).ceil() as i64 - 1);
        let mut best: Option<f32> = None;
        let mut seen = false;
        let mut visit = |j: i64| {
            let j = if j >= n as i64 {
                j - turn
            } else if j < 0 {
                j + turn
            } else {
                j
            };
            if (0..n as i64).contains(&j) {
                seen = true;
                if let Some(r) = read(scan.ranges[j as usize]) {
                    best = Some(best.map_or(r, |b| b.min(r)));
                }
            }
        };
        if hi >= lo {
            for j in lo..=hi {
                visit(j);
            }
        } else {
            // Coarser than the simulator: the nearest beam.
            visit(at.round() as i64);
        }
        out.push(match best {
            Some(r) => r,
            None if seen => f32::NAN,
            None => f32::INFINITY,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::observation::{COMMANDS, CONTACTS, GOAL_COS, GOAL_DISTANCE, PREV_V};

    #[test]
    fn build_holds_the_commands_sent_and_the_blocked_steps() {
        let cfg = EnvConfig {
            observation: Variant::ClearanceCommands,
            ..EnvConfig::default()
        };
        let mut b = OnBoardObservation::new(&cfg);
        b.sent([0.5, -2.0]);
        b.sent([f32::NAN, 0.25]);
        let ranges = vec![1.0f32; 360];
        let twist = Twist { v: 0.3, omega: 0.0 };
        let o = b.build(
            &ranges,
            &Pose::new(0.0, 0.0, 0.0),
            Vec2::new(2.0, 0.0),
            twist,
            4,
        );
        assert_eq!(
            o[COMMANDS],
            [0.0, 0.25, 0.5, -1.0],
            "sanitised, newest first"
        );
        assert_eq!(
            o[CONTACTS], 0.4,
            "4 of the 10 blocked steps an episode allows"
        );
        assert_eq!((o[GOAL_DISTANCE], o[GOAL_COS], o[PREV_V]), (2.0, 1.0, 0.3));
        assert!(
            o[0] < 1.0 && o[0] > 0.5,
            "the body's edge is nearer than the sensor's 1 m"
        );
        b.reset();
        let o = b.build(
            &ranges,
            &Pose::new(0.0, 0.0, 0.0),
            Vec2::new(2.0, 0.0),
            twist,
            0,
        );
        assert_eq!(o[COMMANDS], [0.0; 4]);
    }

    fn scan(angle_min: f64, inc: f64, ranges: &[f32]) -> LaserScan<'_> {
        LaserScan {
            angle_min,
            angle_increment: inc,
            ranges,
            range_min: 0.05,
            range_max: 10.0,
        }
    }

    #[test]
    fn the_simulators_own_layout_maps_onto_itself() {
        let ranges: Vec<f32> = (0..360).map(|i| 0.5 + i as f32 * 0.01).collect();
        let mut out = Vec::new();
        resample_scan(&scan(0.0, TAU / 360.0, &ranges), 360, &mut out);
        assert_eq!(out, ranges);
        // A ROS scan from −π: beam 180 of it is straight ahead.
        let ros: Vec<f32> = (0..360).map(|j| ranges[(j + 180) % 360]).collect();
        resample_scan(
            &scan(-std::f64::consts::PI, TAU / 360.0, &ros),
            360,
            &mut out,
        );
        assert_eq!(out, ranges);
        // The same scan listed clockwise (a negative increment) reads the same.
        let cw: Vec<f32> = (0..360).map(|j| ranges[(360 - j) % 360]).collect();
        resample_scan(&scan(0.0, -TAU / 360.0, &cw), 360, &mut out);
        assert_eq!(out, ranges);
    }

    #[test]
    fn finer_scans_keep_the_nearest_return_and_ros_specials_read_as_the_simulators() {
        // 720 beams of 0.5°: each simulator beam takes the nearer of the two in its
        // sector [φ − 0.5°, φ + 0.5°).
        let ranges: Vec<f32> = (0..720)
            .map(|j| match j {
                19 => 0.3,
                21 => 0.4,
                _ => 2.0,
            })
            .collect();
        let mut out = Vec::new();
        resample_scan(&scan(0.0, TAU / 720.0, &ranges), 360, &mut out);
        assert_eq!(
            out[10], 0.3,
            "beam 19 at 9.5° lies in the sector of beam 10"
        );
        assert_eq!(out[11], 0.4, "beam 21 at 10.5° in beam 11's, not 10's");
        assert_eq!(out[9], 2.0);
        let specials = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.01, 11.0, 3.0];
        let mut wide: Vec<f32> = vec![f32::NAN; 360];
        wide[..6].copy_from_slice(&specials);
        resample_scan(&scan(0.0, TAU / 360.0, &wide), 360, &mut out);
        assert!(out[0].is_nan(), "no measurement");
        assert_eq!(out[1], f32::INFINITY, "no return");
        assert_eq!(out[2], 0.05, "too close reads the minimum");
        assert_eq!(out[3], 0.05);
        assert_eq!(out[4], f32::INFINITY, "beyond range_max");
        assert_eq!(out[5], 3.0);
        // A 270° scan centred ahead leaves the back sector free.
        let front: Vec<f32> = vec![1.0; 270];
        resample_scan(
            &scan(-0.75 * std::f64::consts::PI, TAU / 360.0, &front),
            360,
            &mut out,
        );
        assert_eq!(out[0], 1.0);
        assert_eq!(out[180], f32::INFINITY);
        assert_eq!(out[134], 1.0);
    }
}
