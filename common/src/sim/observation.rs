//! The paper's 45-D observation:
//! `[20 bin minima ‖ 20 bin maxima ‖ d, cos θ, sin θ ‖ v_{t−1}, ω_{t−1}]`.
//!
//! Ranges are clipped at 4.0 m (+∞ and NaN read 4.0), the 360 beams are grouped into 20
//! consecutive bins of 18 (bin 0 = beams 0–17, starting straight ahead and turning
//! counter-clockwise), d is the distance from the rear axle to the goal, θ the angle
//! from the heading to the goal (wrapped to (−π, π]), and (v, ω) the previous step's
//! commanded velocities. No normalisation, as in the paper's code.
//!
//! Two named on-board variants:
//! - [`Variant::Odometry`]: the same 45 numbers, but (v, ω) is the previous step's
//!   *measured* motion (odometry), which reads zero after a blocked step where the
//!   commanded one repeats the command that was blocked;
//! - [`Variant::Contact`]: the odometry variant and a 46th number, the blocked steps of
//!   the episode so far over the collision limit, `k / K`. A blocked step leaves the pose
//!   and the scan as they were, so with 45 numbers a deterministic policy that was
//!   blocked once repeats the blocked command until the crash; the count changes with
//!   every blocked step. The robot knows it on board: a step whose command odometry saw
//!   no motion for (or a bumper) is a blocked one.

use crate::geometry::{Pose, Vec2, wrap_angle};
use crate::sim::kinematics::Twist;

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
}

impl Variant {
    pub const ALL: [Variant; 3] = [Variant::Paper, Variant::Odometry, Variant::Contact];

    /// The layout's name in checkpoints (`trained_with.observation`).
    pub fn layout(self) -> &'static str {
        match self {
            Variant::Paper => LAYOUT,
            Variant::Odometry => "odometry-45",
            Variant::Contact => "contact-46",
        }
    }

    /// How many of the [`OBS_DIM`] stored numbers the layout uses: a network's inputs.
    pub fn dim(self) -> usize {
        match self {
            Variant::Paper | Variant::Odometry => PAPER_DIM,
            Variant::Contact => PAPER_DIM + 1,
        }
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
            Variant::Odometry | Variant::Contact if blocked => Twist::default(),
            Variant::Odometry | Variant::Contact => commanded,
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

/// Clipping distance for ranges, m (paper: 4.0).
pub const RANGE_CLIP: f32 = 4.0;

/// Goal bearing from a pose: (distance d, angle θ from heading to goal).
pub fn goal_bearing(pose: &Pose, goal: Vec2) -> (f64, f64) {
    let d = goal - pose.position();
    (d.norm(), wrap_angle(d.y.atan2(d.x) - pose.theta))
}

/// Writes the paper's 45 numbers for a scan, pose, goal and previous twist into `out`
/// (the slots past them are left as they are). `ranges.len()` must be a multiple of 20
/// (360 beams: bins of 18).
pub fn build(ranges: &[f32], pose: &Pose, goal: Vec2, prev: Twist, out: &mut [f32; OBS_DIM]) {
    let per_bin = ranges.len() / LIDAR_BINS;
    debug_assert_eq!(per_bin * LIDAR_BINS, ranges.len());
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
        out[LIDAR_BINS + b] = hi;
    }
    let (d, theta) = goal_bearing(pose, goal);
    out[GOAL_DISTANCE] = d as f32;
    out[GOAL_COS] = theta.cos() as f32;
    out[GOAL_SIN] = theta.sin() as f32;
    out[PREV_V] = prev.v as f32;
    out[PREV_OMEGA] = prev.omega as f32;
}

#[cfg(test)]
mod tests {
    use super::*;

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
