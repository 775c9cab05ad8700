//! A dead-end scenario as it is stored and exchanged: where the robot starts, where the
//! goal lies, the obstacles, and the seed trajectory with the robot commands that prove
//! the instance is escapable.

use crate::geometry::{OrientedBox, Pose, Vec2};
use crate::sim::kinematics::{Command, RobotSpec};
use crate::sim::obstacles::Obstacles;
use crate::world::seeds::Stream;
use serde::{Deserialize, Serialize};

/// Schema tag written into every scenario file.
pub const SCENARIO_SCHEMA: &str = "deadend-scenarios/1";

/// Curriculum tier: the size of the virtual car whose swept footprint carves the dead end.
/// The paper's three come first; `tight` and `extreme` are tighter than any of the
/// paper's and stay out of the default benchmark, the training stream and the
/// validation slice unless a config names them (issue 13, docs/generator.md).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Tier {
    Easy,
    Medium,
    Hard,
    /// The paper's hard virtual car without the generator's extra inflation: 4 cm per
    /// side around the robot.
    Tight,
    /// A virtual car just larger than the robot (2 cm per side and at each end), its
    /// wheelbase a little longer than the robot's so the robot can follow its turns.
    Extreme,
}

impl Tier {
    /// Every tier, loosest first (the curriculum's order).
    pub const ALL: [Tier; 5] = [
        Tier::Easy,
        Tier::Medium,
        Tier::Hard,
        Tier::Tight,
        Tier::Extreme,
    ];
    /// The paper's tiers: what the default benchmark, the training stream and the
    /// validation slice draw from.
    pub const PAPER: [Tier; 3] = [Tier::Easy, Tier::Medium, Tier::Hard];

    /// Position in [`Tier::ALL`]: 0 easy … 4 extreme (wire code and metric value).
    pub fn index(self) -> u8 {
        self as u8
    }

    /// The next tighter tier (none after extreme).
    pub fn next(self) -> Option<Tier> {
        Tier::ALL.get(self.index() as usize + 1).copied()
    }

    /// The virtual cars (length / width / wheelbase, m), δ_max 37°: the paper's for the
    /// first three; tight reuses hard's, extreme is ours (robot 0.32 × 0.28, wheelbase 0.21).
    pub fn virtual_car(self) -> VirtualCar {
        let (length, width, wheelbase) = match self {
            Tier::Easy => (0.47, 0.46, 0.363),
            Tier::Medium => (0.42, 0.41, 0.313),
            Tier::Hard | Tier::Tight => (0.37, 0.36, 0.263),
            Tier::Extreme => (0.36, 0.32, 0.23),
        };
        VirtualCar {
            length,
            width,
            wheelbase,
            max_steer: 37f64.to_radians(),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Tier::Easy => "easy",
            Tier::Medium => "medium",
            Tier::Hard => "hard",
            Tier::Tight => "tight",
            Tier::Extreme => "extreme",
        }
    }
}

/// Obstacles that realise an envelope.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Realization {
    /// Continuous thin walls along the envelope boundary.
    Wall,
    /// Sparse posts along the boundary, every gap narrower than the robot but the exit.
    Cylinder,
}

impl Realization {
    pub const ALL: [Realization; 2] = [Realization::Wall, Realization::Cylinder];
    pub fn name(self) -> &'static str {
        match self {
            Realization::Wall => "wall",
            Realization::Cylinder => "cylinder",
        }
    }
}

/// Shape of the seed trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Style {
    /// Long, near-straight translation with few direction changes.
    Corridor,
    /// Tight turns, small displacement, frequent heading and direction changes.
    Turning,
}

impl Style {
    pub fn name(self) -> &'static str {
        match self {
            Style::Corridor => "corridor",
            Style::Turning => "turning",
        }
    }
}

/// Direction of travel through the exit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ExitDirection {
    Forward,
    Reverse,
}

impl ExitDirection {
    pub fn sign(self) -> f64 {
        match self {
            ExitDirection::Forward => 1.0,
            ExitDirection::Reverse => -1.0,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            ExitDirection::Forward => "forward",
            ExitDirection::Reverse => "reverse",
        }
    }
}

/// The virtual car of a tier.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VirtualCar {
    pub length: f64,
    pub width: f64,
    pub wheelbase: f64,
    /// Steering limit, rad.
    pub max_steer: f64,
}

impl VirtualCar {
    /// Largest path curvature the virtual car can drive, κ_max = tan δ_max / L.
    pub fn max_curvature(&self) -> f64 {
        self.max_steer.tan() / self.wheelbase
    }
}

/// A pose with its time stamp (s from the start).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimedPose {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl TimedPose {
    pub fn pose(&self) -> Pose {
        Pose::new(self.x, self.y, self.theta)
    }
}

/// A robot command (v̂, δ̂) applied from time `t` for one control period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimedCommand {
    pub t: f64,
    pub v: f64,
    pub steer: f64,
}

impl TimedCommand {
    pub fn command(&self) -> Command {
        Command::new(self.v, self.steer)
    }
}

/// The opening of the dead end: a strip along the exit heading inside which the
/// boundary was removed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExitStrip {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub length: f64,
    pub width: f64,
}

impl ExitStrip {
    pub fn as_box(&self) -> OrientedBox {
        OrientedBox {
            center: Vec2::new(self.x, self.y),
            yaw: self.yaw,
            half_length: self.length / 2.0,
            half_width: self.width / 2.0,
        }
    }
}

/// One dead-end instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Stable name, e.g. `benchmark-20251213-g0-i017`.
    pub id: String,
    /// Seed stream, master seed and index the instance was drawn from.
    pub stream: Stream,
    pub master_seed: u64,
    pub index: u64,
    pub tier: Tier,
    pub realization: Realization,
    pub style: Style,
    pub exit_direction: ExitDirection,
    pub virtual_car: VirtualCar,
    /// The robot the controls are expressed for.
    pub robot: RobotSpec,
    pub start: Pose,
    pub goal: Vec2,
    /// Poses of the seed trajectory: one more than `controls`, starting at `start`.
    pub seed_trajectory: Vec<TimedPose>,
    /// Robot commands that drive `start` along the seed trajectory to the goal.
    pub controls: Vec<TimedCommand>,
    /// Index into `controls` of the first command of the straight run out of the exit.
    pub exit_control_index: usize,
    pub exit: ExitStrip,
    /// Free-space envelope: outer ring first, then holes; each ring closed implicitly.
    pub envelope: Vec<Vec<Vec2>>,
    pub obstacles: Obstacles,
    /// Least distance from the robot's footprint to any obstacle along the seed path, m.
    pub seed_clearance: f64,
    /// Axis-aligned bounds of obstacles, path and goal: [min_x, min_y, max_x, max_y].
    pub bounds: [f64; 4],
}

/// A file of scenarios, as `deadend-world generate` and `benchmark` write it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSet {
    pub schema: String,
    pub scenarios: Vec<Scenario>,
}
