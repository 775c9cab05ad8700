//! The paper's 45-D observation:
//! `[20 bin minima ‖ 20 bin maxima ‖ d, cos θ, sin θ ‖ v_{t−1}, ω_{t−1}]`.
//!
//! Ranges are clipped at 4.0 m (+∞ and NaN read 4.0), the 360 beams are grouped into 20
//! consecutive bins of 18 (bin 0 = beams 0–17, starting straight ahead and turning
//! counter-clockwise), d is the distance from the rear axle to the goal, θ the angle
//! from the heading to the goal (wrapped to (−π, π]), and (v, ω) the previous step's
//! commanded velocities. No normalisation, as in the paper's code.
//!
//! Six named on-board variants:
//! - [`Variant::Odometry`]: the same 45 numbers, but (v, ω) is the previous step's
//!   *measured* motion (odometry), which reads zero after a blocked step where the
//!   commanded one repeats the command that was blocked;
//! - [`Variant::Contact`]: the odometry variant and a 46th number, the blocked steps of
//!   the episode so far over the collision limit, `k / K`. A blocked step leaves the pose
//!   and the scan as they were, so with 45 numbers a deterministic policy that was
//!   blocked once repeats the blocked command until the crash; the count changes with
//!   every blocked step. The robot knows it on board: a step whose command odometry saw
//!   no motion for (or a bumper) is a blocked one;
//! - [`Variant::Minima`]: the odometry variant with the scan read twice as finely, 40 bin
//!   minima of 9 beams in the 40 slots where the paper has 20 minima and 20 maxima of 18.
//!   At 2 cm of clearance a side the nearest return's bearing matters more than the
//!   farthest's; the goal and (v, ω) keep their indices;
//! - [`Variant::MinimaContact`]: the minima variant's 45 and the contact variant's 46th
//!   number. Most failures at 2 cm are crashes, runs of blocked steps, which the count
//!   lets the policy see;
//! - [`Variant::Clearance`]: the minima variant with each range less the distance from
//!   the sensor to the edge of the robot's footprint along its beam
//!   ([`body_ranges`]): each bin's minimum is then how close the obstacle comes to the
//!   body, not to the sensor. Within a bin near the footprint's corners `b` varies by
//!   up to 2.3 cm, more than the 2 cm an extreme dead end leaves a side;
//! - [`Variant::ClearanceContact`]: the clearance variant's 45 and the contact
//!   variant's 46th number, for the paper's tiers, where the count is what lets a
//!   deterministic policy leave a blocked state;
//! - [`Variant::ClearanceCommands`]: clearance-contact's, with the scan in 36 bins of
//!   10° and the four slots freed holding the commands (v̂, δ̂) the policy sent one and
//!   two periods ago ([`COMMANDS`]). A robot whose commands act late, or whose steering
//!   lags its speed, is still executing them; the measured motion shows only what has
//!   acted. The goal, motion and count keep their indices.

use crate::geometry::{Pose, Vec2, wrap_angle};
use crate::sim::kinematics::{RobotSpec, Twist};

/// Width of every stored observation (wire records, replay, simulator output): the
/// widest layout's length. A narrower layout leaves the slots past its
/// [`Variant::dim`] zero, and networks take only its `dim()` inputs.
pub const OBS_DIM: usize = 46;
/// Length of the paper's observation (and of the odometry variant's).
pub const PAPER_DIM: usize = 45;
/// The name of the paper's layout, recorded in checkpoints: evaluators feed a policy the
/// layout it was trained on and refuse one they do not know.
pub const LAYOUT: &str = "paper-45";

/// Which observation the simulator builds: the paper's or a named on-board variant.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Variant {
    /// The paper's: (v, ω) is the previous step's command.
    #[default]
    Paper,
    /// (v, ω) is the previous step's measured motion: zero after a blocked step.
    Odometry,
    /// Odometry's 45 and the episode's blocked steps over the collision limit.
    Contact,
    /// Odometry's 45 with 40 bin minima of 9° in place of 20 minima and 20 maxima of 18°.
    Minima,
    /// Minima's 45 and the episode's blocked steps over the collision limit.
    #[serde(rename = "minima-contact")]
    MinimaContact,
    /// Minima's 45 with each range measured from the footprint's edge, not the sensor.
    Clearance,
    /// Clearance's 45 and the episode's blocked steps over the collision limit.
    #[serde(rename = "clearance-contact")]
    ClearanceContact,
    /// Clearance-contact's with 36 bins of 10° and the last two commands sent.
    #[serde(rename = "clearance-commands")]
    ClearanceCommands,
}

impl Variant {
    pub const ALL: [Variant; 8] = [
        Variant::Paper,
        Variant::Odometry,
        Variant::Contact,
        Variant::Minima,
        Variant::MinimaContact,
        Variant::Clearance,
        Variant::ClearanceContact,
        Variant::ClearanceCommands,
    ];

    /// The layout's name in checkpoints (`trained_with.observation`).
    pub fn layout(self) -> &'static str {
        match self {
            Variant::Paper => LAYOUT,
            Variant::Odometry => "odometry-45",
            Variant::Contact => "contact-46",
            Variant::Minima => "minima40-odometry-45",
            Variant::MinimaContact => "minima40-contact-46",
            Variant::Clearance => "clearance40-odometry-45",
            Variant::ClearanceContact => "clearance40-contact-46",
            Variant::ClearanceCommands => "clearance36-commands2-contact-46",
        }
    }

    /// How many of the [`OBS_DIM`] stored numbers the layout uses: a network's inputs.
    pub fn dim(self) -> usize {
        // The counting layouts add slot CONTACTS to the 45.
        PAPER_DIM + usize::from(self.counts_contacts())
    }

    /// Whether slot [`CONTACTS`] holds the episode's blocked steps over the limit.
    pub fn counts_contacts(self) -> bool {
        matches!(
            self,
            Variant::Contact
                | Variant::MinimaContact
                | Variant::ClearanceContact
                | Variant::ClearanceCommands
        )
    }

    /// Whether slots [`COMMANDS`] hold the last two commands sent.
    pub fn recalls_commands(self) -> bool {
        self == Variant::ClearanceCommands
    }

    /// Whether the scan is binned as clearances from the body ([`body_ranges`]).
    pub fn measures_clearance(self) -> bool {
        matches!(
            self,
            Variant::Clearance | Variant::ClearanceContact | Variant::ClearanceCommands
        )
    }

    /// How the scan fills slots 0–39: the number of bins, and whether each bin's maximum
    /// follows the minima (the paper's 20 + 20) or the bins are minima only (40).
    fn scan_bins(self) -> (usize, bool) {
        match self {
            Variant::Minima
            | Variant::MinimaContact
            | Variant::Clearance
            | Variant::ClearanceContact => (MINIMA_BINS, false),
            Variant::Paper | Variant::Odometry | Variant::Contact => (LIDAR_BINS, true),
            Variant::ClearanceCommands => (COMMAND_BINS, false),
        }
    }

    /// What each of the layout's [`Variant::dim`] numbers is, in order: scan bins
    /// counter-clockwise from straight ahead (`range_min_3`, `clearance_min_3`, …), the
    /// goal, the previous motion, the commands and the contact count where the layout
    /// has them. The ONNX exporter writes them into a model's metadata.
    pub fn slot_names(self) -> Vec<String> {
        let (bins, maxima) = self.scan_bins();
        let scan = if self.measures_clearance() {
            "clearance"
        } else {
            "range"
        };
        let mut names: Vec<String> = (0..bins).map(|b| format!("{scan}_min_{b}")).collect();
        if maxima {
            names.extend((0..bins).map(|b| format!("{scan}_max_{b}")));
        }
        if self.recalls_commands() {
            // env.rs writes the command of one period ago first, then the one before it.
            names.extend(
                [
                    "command_v_t-1",
                    "command_steer_t-1",
                    "command_v_t-2",
                    "command_steer_t-2",
                ]
                .map(String::from),
            );
        }
        names.extend(["goal_distance", "goal_cos", "goal_sin"].map(String::from));
        let motion = if self == Variant::Paper {
            "commanded"
        } else {
            "measured"
        };
        names.push(format!("v_{motion}"));
        names.push(format!("omega_{motion}"));
        if self.counts_contacts() {
            names.push("blocked_steps_over_limit".into());
        }
        names
    }

    /// The variant a checkpoint's layout name stands for.
    pub fn from_layout(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|v| v.layout() == name)
    }

    /// What the observation's (v, ω) holds after a step that commanded `commanded`.
    pub fn previous_twist(self, commanded: Twist, blocked: bool) -> Twist {
        match self {
            Variant::Paper => commanded,
            // The pose did not change: odometry measured no motion.
            _ if blocked => Twist::default(),
            _ => commanded,
        }
    }
}
/// LiDAR bins (minima and maxima each).
pub const LIDAR_BINS: usize = 20;
/// Index of the goal distance d.
pub const GOAL_DISTANCE: usize = 2 * LIDAR_BINS;
/// Index of cos θ (sin θ follows).
pub const GOAL_COS: usize = GOAL_DISTANCE + 1;
pub const GOAL_SIN: usize = GOAL_DISTANCE + 2;
/// Index of the previous v (previous ω follows).
pub const PREV_V: usize = GOAL_DISTANCE + 3;
pub const PREV_OMEGA: usize = GOAL_DISTANCE + 4;
/// Index of the contact variant's blocked-step fraction k / K.
pub const CONTACTS: usize = PAPER_DIM;

/// The minima variant's LiDAR bins: twice the paper's, filling the slots of its minima
/// and maxima.
pub const MINIMA_BINS: usize = 2 * LIDAR_BINS;
/// The commands variant's LiDAR bins (10° each), leaving four of the 40 scan slots.
pub const COMMAND_BINS: usize = 36;
/// Slots of the commands variant's (v̂, δ̂) sent one period ago, then two periods ago.
pub const COMMANDS: std::ops::Range<usize> = COMMAND_BINS..MINIMA_BINS;

/// Clipping distance for ranges, m (paper: 4.0).
pub const RANGE_CLIP: f32 = 4.0;

/// Per beam (beam i at i · 2π / `beams` from the heading), the distance from a sensor
/// `mount_x` ahead of the rear axle to the edge of the robot's footprint along the beam:
/// `b(φ) = min((±L/2 − x_s) / cos φ, (W/2) / |sin φ|)` in the footprint's frame (0 where
/// the sensor lies outside it). A range less `b` is the obstacle's distance from the body.
pub fn body_ranges(robot: &RobotSpec, mount_x: f64, beams: usize) -> Vec<f32> {
    let (hl, hw) = (robot.length / 2.0, robot.width / 2.0);
    // The sensor in the footprint's frame (its centre is L/2 − rear overhang ahead).
    let x = mount_x - (hl - robot.rear_overhang);
    (0..beams)
        .map(|i| {
            let (s, c) = (i as f64 * std::f64::consts::TAU / beams as f64).sin_cos();
            let along = if c > 1e-12 {
                (hl - x) / c
            } else if c < -1e-12 {
                (-hl - x) / c
            } else {
                f64::INFINITY
            };
            let across = if s.abs() > 1e-12 {
                hw / s.abs()
            } else {
                f64::INFINITY
            };
            along.min(across).max(0.0) as f32
        })
        .collect()
}

/// Goal bearing from a pose: (distance d, angle θ from heading to goal).
pub fn goal_bearing(pose: &Pose, goal: Vec2) -> (f64, f64) {
    let d = goal - pose.position();
    (d.norm(), wrap_angle(d.y.atan2(d.x) - pose.theta))
}

/// Writes a layout's 45 numbers for a scan, pose, goal and previous twist into `out`
/// (the slots past them are left as they are). `ranges.len()` must be a multiple of 40
/// (360 beams: bins of 18, 9 for the minima layouts, 10 for the commands one).
pub fn build(
    variant: Variant,
    ranges: &[f32],
    pose: &Pose,
    goal: Vec2,
    prev: Twist,
    out: &mut [f32; OBS_DIM],
) {
    bin_scan(ranges, variant, out);
    let (d, theta) = goal_bearing(pose, goal);
    out[GOAL_DISTANCE] = d as f32;
    out[GOAL_COS] = theta.cos() as f32;
    out[GOAL_SIN] = theta.sin() as f32;
    out[PREV_V] = prev.v as f32;
    out[PREV_OMEGA] = prev.omega as f32;
}

/// The scan into `out[..40]`: per bin of consecutive beams its minimum at `out[b]`, and
/// for the layouts with maxima ([`Variant::scan_bins`]) its maximum at `out[bins + b]`.
fn bin_scan(ranges: &[f32], variant: Variant, out: &mut [f32; OBS_DIM]) {
    let (bins, maxima) = variant.scan_bins();
    let per_bin = ranges.len() / bins;
    debug_assert_eq!(per_bin * bins, ranges.len());
    for (b, chunk) in ranges.chunks_exact(per_bin).enumerate() {
        let mut lo = RANGE_CLIP;
        let mut hi = 0.0f32;
        for &r in chunk {
            // NaN fails `r < RANGE_CLIP` and so reads as the clip value, like +∞. Plain
            // comparisons (not f32::min/max, whose NaN rules block SIMD) vectorise.
            let r = if r < RANGE_CLIP { r } else { RANGE_CLIP };
            lo = if r < lo { r } else { lo };
            hi = if r > hi { r } else { hi };
        }
        out[b] = lo;
        if maxima {
            out[bins + b] = hi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slot_names_follow_the_slot_indices() {
        for v in Variant::ALL {
            let names = v.slot_names();
            assert_eq!(names.len(), v.dim(), "{v:?}");
            assert_eq!(names[GOAL_DISTANCE], "goal_distance", "{v:?}");
            assert_eq!(names[GOAL_SIN], "goal_sin", "{v:?}");
            assert!(names[PREV_OMEGA].starts_with("omega_"), "{v:?}");
            let unique: std::collections::HashSet<_> = names.iter().collect();
            assert_eq!(unique.len(), names.len(), "{v:?}: names repeat");
        }
        let c = Variant::ClearanceCommands.slot_names();
        assert_eq!(c[COMMANDS.start], "command_v_t-1");
        assert_eq!(c[CONTACTS], "blocked_steps_over_limit");
        assert_eq!(Variant::Paper.slot_names()[LIDAR_BINS], "range_max_0");
        assert_eq!(
            Variant::ClearanceContact.slot_names()[39],
            "clearance_min_39"
        );
    }

    #[test]
    fn variants_name_their_layouts_and_differ_only_after_a_blocked_step() {
        for v in Variant::ALL {
            assert_eq!(Variant::from_layout(v.layout()), Some(v));
        }
        assert_eq!(Variant::from_layout("scan-history-90"), None);
        let t = Twist {
            v: 0.3,
            omega: -0.2,
        };
        assert_eq!(Variant::Paper.previous_twist(t, true), t);
        assert_eq!(Variant::Odometry.previous_twist(t, false), t);
        assert_eq!(Variant::Odometry.previous_twist(t, true), Twist::default());
        assert_eq!(Variant::Contact.previous_twist(t, true), Twist::default());
        assert_eq!(Variant::Contact.previous_twist(t, false), t);
        assert_eq!(Variant::Paper.dim(), PAPER_DIM);
        assert_eq!(Variant::Contact.dim(), OBS_DIM);
        assert!(Variant::ALL.iter().all(|v| v.dim() <= OBS_DIM));
        assert_eq!(Variant::Minima.previous_twist(t, true), Twist::default());
        assert_eq!(Variant::Minima.dim(), PAPER_DIM);
        assert_eq!(Variant::MinimaContact.dim(), OBS_DIM);
        let counting: Vec<_> = Variant::ALL
            .into_iter()
            .filter(|v| v.counts_contacts())
            .collect();
        assert_eq!(
            counting,
            [
                Variant::Contact,
                Variant::MinimaContact,
                Variant::ClearanceContact,
                Variant::ClearanceCommands
            ]
        );
        assert_eq!(
            Variant::MinimaContact.scan_bins(),
            Variant::Minima.scan_bins()
        );
        assert_eq!(Variant::Clearance.scan_bins(), Variant::Minima.scan_bins());
        assert_eq!(Variant::Clearance.dim(), PAPER_DIM);
        let measuring: Vec<_> = Variant::ALL
            .into_iter()
            .filter(|v| v.measures_clearance())
            .collect();
        assert_eq!(
            measuring,
            [
                Variant::Clearance,
                Variant::ClearanceContact,
                Variant::ClearanceCommands
            ]
        );
        assert_eq!(Variant::ClearanceCommands.dim(), OBS_DIM);
        assert_eq!(Variant::ClearanceCommands.scan_bins(), (36, false));
        assert_eq!(Variant::ClearanceContact.dim(), OBS_DIM);
        assert_eq!(
            Variant::ClearanceContact.scan_bins(),
            Variant::Clearance.scan_bins()
        );
    }

    #[test]
    fn body_ranges_reach_the_footprint_edge_along_each_beam() {
        let robot = RobotSpec::default(); // 0.32 × 0.28, the sensor at its centre
        let at_centre = robot.length / 2.0 - robot.rear_overhang;
        let b = body_ranges(&robot, at_centre, 360);
        let near = |got: f32, want: f64| (got as f64 - want).abs() < 1e-6;
        assert!(
            near(b[0], 0.16) && near(b[180], 0.16),
            "{} {}",
            b[0],
            b[180]
        );
        assert!(
            near(b[90], 0.14) && near(b[270], 0.14),
            "{} {}",
            b[90],
            b[270]
        );
        // Beam 41° leaves through the front face, 42° through the side (corner at 41.2°).
        let r = |d: f64| d.to_radians();
        assert!(near(b[41], 0.16 / r(41.0).cos()), "{}", b[41]);
        assert!(near(b[42], 0.14 / r(42.0).sin()), "{}", b[42]);
        // A sensor 5 cm further forward is 5 cm nearer the front bumper, farther from the rear.
        let forward = body_ranges(&robot, at_centre + 0.05, 360);
        assert!(near(forward[0], 0.11) && near(forward[180], 0.21));
        assert!(near(forward[90], 0.14));
        // Outside the footprint the body lies behind the sensor's front beams: 0.
        assert_eq!(body_ranges(&robot, at_centre + 0.3, 360)[0], 0.0);
    }

    #[test]
    fn minima_bins_are_nine_beams_wide_and_keep_the_goal_slots() {
        let mut ranges = vec![f32::INFINITY; 360];
        ranges[0] = 1.0; // bin 0
        ranges[8] = 0.7; // bin 0: its minimum
        ranges[9] = 3.0; // bin 1 (the paper's bin 0)
        ranges[17] = 9.0; // bin 1, clipped
        ranges[359] = f32::NAN; // bin 39 reads clip
        ranges[351] = 0.5; // bin 39
        let pose = Pose::new(1.0, 1.0, std::f64::consts::FRAC_PI_2);
        let prev = Twist {
            v: 0.5,
            omega: -1.0,
        };
        let mut fine = [0.0; OBS_DIM];
        build(
            Variant::Minima,
            &ranges,
            &pose,
            Vec2::new(0.0, 1.0),
            prev,
            &mut fine,
        );
        assert_eq!(fine[0], 0.7);
        assert_eq!(fine[1], 3.0);
        assert_eq!(fine[2], RANGE_CLIP);
        assert_eq!(fine[38], RANGE_CLIP);
        assert_eq!(fine[39], 0.5);
        let mut paper = [0.0; OBS_DIM];
        build(
            Variant::Paper,
            &ranges,
            &pose,
            Vec2::new(0.0, 1.0),
            prev,
            &mut paper,
        );
        // The paper's bin 0 holds both of the fine bins 0 and 1: min 0.7, max 4.0.
        assert_eq!((paper[0], paper[LIDAR_BINS]), (0.7, RANGE_CLIP));
        assert_eq!(
            fine[GOAL_DISTANCE..PAPER_DIM],
            paper[GOAL_DISTANCE..PAPER_DIM]
        );
        assert_eq!(fine[PAPER_DIM..], [0.0; OBS_DIM - PAPER_DIM]);
    }

    #[test]
    fn layout_and_clipping() {
        let mut ranges = vec![f32::INFINITY; 360];
        ranges[0] = 1.0; // bin 0
        ranges[17] = 3.0; // bin 0
        ranges[18] = 9.0; // bin 1, clipped
        ranges[359] = f32::NAN; // bin 19 reads clip
        ranges[350] = 0.5; // bin 19
        let mut out = [0.0; OBS_DIM];
        let pose = Pose::new(1.0, 1.0, std::f64::consts::FRAC_PI_2);
        build(
            Variant::Paper,
            &ranges,
            &pose,
            Vec2::new(0.0, 1.0),
            Twist {
                v: 0.5,
                omega: -1.0,
            },
            &mut out,
        );
        assert_eq!(out[0], 1.0);
        assert_eq!(out[20], 4.0); // max of bin 0 includes clipped +∞ beams
        assert_eq!(out[1], 4.0);
        assert_eq!(out[19], 0.5);
        assert_eq!(out[39], 4.0);
        assert!((out[GOAL_DISTANCE] - 1.0).abs() < 1e-6);
        // goal due −x, robot faces +y: θ = +90°
        assert!(out[GOAL_COS].abs() < 1e-6);
        assert!((out[GOAL_SIN] - 1.0).abs() < 1e-6);
        assert_eq!(out[PREV_V], 0.5);
        assert_eq!(out[PREV_OMEGA], -1.0);
    }
}
