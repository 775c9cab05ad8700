//! The dead-end generator: seed trajectory → envelope → exit → obstacles, with every
//! instance checked for clearance along its seed path before it is accepted.
//!
//! Geometry conventions (see `docs/generator.md`):
//! - Poses are the robot's rear-axle pose. The virtual car's footprint (tier size) is a
//!   box concentric with the robot's footprint, so the robot lies inside it with margin
//!   ((L_v − L_r)/2 ahead and behind, (W_v − W_r)/2 on each side), and the envelope
//!   inflates it by a further `inflation` on every side.
//! - The virtual car's wheelbase bounds the path curvature (κ ≤ tan δ_max / L_v); the
//!   robot realises the same curvature with its own wheelbase.

pub mod envelope;
pub mod realize;
pub mod seed_path;

use crate::geometry::{OrientedBox, Pose, Vec2};
use crate::sim::kinematics::{Command, RobotSpec};
use crate::sim::obstacles::{ObstacleField, Obstacles};
use crate::world::scenario::{
    ExitDirection, ExitStrip, Realization, Scenario, Style, Tier, TimedCommand, TimedPose,
    VirtualCar,
};
use crate::world::seeds::{Stream, instance_rng};
use envelope::{Envelope, cut_ring, march_until_clear};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use realize::{CylinderSpec, WallSpec, cylinders_along, walls_along};
use seed_path::{SeedPath, densify, drive_phases, sample_phases};
use serde::{Deserialize, Serialize};

/// Generator settings; every default is the value shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeneratorConfig {
    /// The robot that must escape (JetAcker defaults).
    pub robot: RobotSpec,
    /// Probability that an instance's seed trajectory has the turning style (0.5).
    pub turning_fraction: f64,
    /// Probability that an instance exits in reverse (0.5).
    pub reverse_exit_fraction: f64,
    /// Start positions are uniform in a square of this half-side about the origin, m (2.0).
    pub start_half_side: f64,
    /// Extra clearance added on every side of the virtual car's footprint, m (0.04).
    pub inflation: f64,
    /// Footprints are placed along the path at most this far apart, m (0.03).
    pub densify_step: f64,
    /// Radius of the morphological closing that smooths the union: notches narrower than
    /// twice this are filled, m (0.06).
    pub closing: f64,
    /// Visvalingam–Whyatt minimum triangle area, m² (1e-4).
    pub simplify_area: f64,
    /// The exit strip is the virtual car's width plus this on each side, m (0.03).
    pub exit_margin: f64,
    /// Step of the march along the exit heading, m (0.01).
    pub exit_march_step: f64,
    /// Speed of the straight run out of the exit, m/s (0.5).
    pub exit_speed: f64,
    /// The goal lies this far beyond the point where the footprint clears, m (0.4).
    pub goal_beyond_exit: f64,
    /// Least distance from the robot's footprint to any obstacle along the seed path,
    /// checked at `clearance_step` spacing; instances below it are redrawn, m (0.02).
    pub min_clearance: f64,
    /// Spacing of the clearance check along the path, m (0.01).
    pub clearance_step: f64,
    /// Seed trajectories longer than this many control periods are redrawn (450, under
    /// the 500-step episode limit).
    pub max_seed_steps: usize,
    /// Draws per instance before giving up (500).
    pub max_attempts: u32,
    /// The `tight` tier's margins instead of `inflation` and `min_clearance`
    /// (0 m and 0.01 m).
    pub tight: TierMargins,
    /// The `extreme` tier's (0 m and 0.005 m).
    pub extreme: TierMargins,
    pub wall: WallSpec,
    pub cylinder: CylinderSpec,
}

/// What a tier past `hard` sets instead of the generator's `inflation` and
/// `min_clearance`: the clearance is then the virtual car's alone, and the floor on the
/// seed path's clearance drops with it (the verification does not change).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TierMargins {
    /// Extra clearance on every side of the virtual car's footprint, m.
    pub inflation: f64,
    /// Least distance from the robot's footprint to any obstacle along the seed, m.
    pub min_clearance: f64,
}

impl Default for TierMargins {
    fn default() -> Self {
        Self {
            inflation: 0.0,
            min_clearance: 0.01,
        }
    }
}

impl GeneratorConfig {
    /// The inflation and seed-clearance floor of `tier`.
    pub fn margins(&self, tier: Tier) -> TierMargins {
        match tier {
            Tier::Easy | Tier::Medium | Tier::Hard => TierMargins {
                inflation: self.inflation,
                min_clearance: self.min_clearance,
            },
            Tier::Tight => self.tight,
            Tier::Extreme => self.extreme,
        }
    }

    /// The room the envelope leaves around the robot at `tier`, m: (per side, at each
    /// end) = ((W_v − W_r)/2 + inflation, (L_v − L_r)/2 + inflation).
    pub fn tier_clearance(&self, tier: Tier) -> (f64, f64) {
        let car = tier.virtual_car();
        let grow = self.margins(tier).inflation;
        (
            (car.width - self.robot.width) / 2.0 + grow,
            (car.length - self.robot.length) / 2.0 + grow,
        )
    }
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        Self {
            robot: RobotSpec::default(),
            turning_fraction: 0.5,
            reverse_exit_fraction: 0.5,
            start_half_side: 2.0,
            inflation: 0.04,
            densify_step: 0.03,
            closing: 0.06,
            simplify_area: 1e-4,
            exit_margin: 0.03,
            exit_march_step: 0.01,
            exit_speed: 0.5,
            goal_beyond_exit: 0.4,
            min_clearance: 0.02,
            clearance_step: 0.01,
            max_seed_steps: 450,
            max_attempts: 500,
            tight: TierMargins::default(),
            extreme: TierMargins {
                inflation: 0.0,
                min_clearance: 0.005,
            },
            wall: WallSpec::default(),
            cylinder: CylinderSpec::default(),
        }
    }
}

/// What to generate for one instance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InstanceSpec {
    pub stream: Stream,
    pub master_seed: u64,
    pub index: u64,
    pub tier: Tier,
    pub realization: Realization,
    pub style: Style,
    pub exit: ExitDirection,
}

/// Why an instance could not be generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GeneratorError {
    #[error(
        "robot footprint {robot_l}×{robot_w} m does not fit inside the {tier} virtual car {car_l}×{car_w} m"
    )]
    RobotLargerThanVirtualCar {
        tier: &'static str,
        robot_l: f64,
        robot_w: f64,
        car_l: f64,
        car_w: f64,
    },
    #[error(
        "the {tier} virtual car turns at up to {car_kappa:.3} 1/m, more than the robot can steer ({robot_kappa:.3} 1/m): lengthen the tier's wheelbase"
    )]
    CurvatureBeyondRobot {
        tier: &'static str,
        car_kappa: f64,
        robot_kappa: f64,
    },
    #[error("instance {id}: no acceptable layout in {attempts} draws (last rejection: {last})")]
    Exhausted {
        id: String,
        attempts: u32,
        last: String,
    },
}

/// Margin by which the robot's footprint lies inside the virtual car's, m
/// (the smaller of the longitudinal and lateral margins; inflation not included).
pub fn containment_margin(robot: &RobotSpec, car: &VirtualCar) -> f64 {
    ((car.length - robot.length) / 2.0).min((car.width - robot.width) / 2.0)
}

/// The virtual car's footprint at a robot pose, grown by `grow` on every side.
pub fn virtual_footprint(
    robot: &RobotSpec,
    car: &VirtualCar,
    pose: &Pose,
    grow: f64,
) -> OrientedBox {
    let robot_box = robot.footprint(pose);
    OrientedBox {
        half_length: car.length / 2.0 + grow,
        half_width: car.width / 2.0 + grow,
        ..robot_box
    }
}

/// Extra facts about a generated instance that the stored scenario flattens away.
#[derive(Debug, Clone)]
pub struct InstanceDetail {
    /// Cylinder runs in boundary order (empty for walls).
    pub cylinder_runs: Vec<Vec<crate::sim::obstacles::Cylinder>>,
    /// Draws it took (1: the first was accepted).
    pub attempts: u32,
}

/// Generates one instance, redrawing (from the instance's own stream) until every check
/// passes.
pub fn generate_instance(
    spec: &InstanceSpec,
    cfg: &GeneratorConfig,
) -> Result<Scenario, GeneratorError> {
    generate_detailed(spec, cfg).map(|(s, _)| s)
}

/// As [`generate_instance`], with the details tests need.
pub fn generate_detailed(
    spec: &InstanceSpec,
    cfg: &GeneratorConfig,
) -> Result<(Scenario, InstanceDetail), GeneratorError> {
    let car = spec.tier.virtual_car();
    let robot = &cfg.robot;
    if containment_margin(robot, &car) < 0.0 {
        return Err(GeneratorError::RobotLargerThanVirtualCar {
            tier: spec.tier.name(),
            robot_l: robot.length,
            robot_w: robot.width,
            car_l: car.length,
            car_w: car.width,
        });
    }
    let robot_kappa = robot.curvature(1.0);
    if car.max_curvature() > robot_kappa {
        return Err(GeneratorError::CurvatureBeyondRobot {
            tier: spec.tier.name(),
            car_kappa: car.max_curvature(),
            robot_kappa,
        });
    }
    // Benchmark indices pack (generation << 32) | instance; the id spells both out.
    let number = match spec.stream {
        Stream::Benchmark => format!("g{}-i{:03}", spec.index >> 32, spec.index & 0xffff_ffff),
        Stream::Training => format!("i{:06}", spec.index),
    };
    let id = format!(
        "{}-{}-{number}-{}-{}-{}-{}",
        spec.stream.name(),
        spec.master_seed,
        spec.tier.name(),
        spec.realization.name(),
        spec.style.name(),
        spec.exit.name()
    );
    let mut rng = instance_rng(spec.stream, spec.master_seed, spec.index, 0);
    let mut last = String::new();
    for attempt in 1..=cfg.max_attempts {
        match try_once(spec, cfg, &car, &mut rng, &id) {
            Ok((scenario, mut detail)) => {
                detail.attempts = attempt;
                return Ok((scenario, detail));
            }
            Err(why) => {
                tracing::debug!(%id, attempt, %why, "instance draw rejected");
                last = why;
            }
        }
    }
    Err(GeneratorError::Exhausted {
        id,
        attempts: cfg.max_attempts,
        last,
    })
}

fn try_once(
    spec: &InstanceSpec,
    cfg: &GeneratorConfig,
    car: &VirtualCar,
    rng: &mut ChaCha8Rng,
    id: &str,
) -> Result<(Scenario, InstanceDetail), String> {
    let robot = &cfg.robot;
    let margins = cfg.margins(spec.tier);
    let h = cfg.start_half_side;
    let start = Pose::new(
        rng.random_range(-h..=h),
        rng.random_range(-h..=h),
        rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
    );
    let phases = sample_phases(rng, spec.style, spec.exit, car);
    let mut path = drive_phases(robot, car, start, &phases).map_err(|e| e.to_string())?;
    let core_steps = path.commands.len();

    // Envelope: union of inflated virtual footprints along the densified core path.
    let boxes: Vec<OrientedBox> = densify(robot, &path, cfg.densify_step)
        .iter()
        .map(|p| virtual_footprint(robot, car, p, margins.inflation))
        .collect();
    let envelope = Envelope::from_footprints(&boxes, cfg.closing, cfg.simplify_area)
        .map_err(|e| e.to_string())?;

    let sign = spec.exit.sign();
    let (cleared, strip, outer_pieces) = cut_exit(cfg, car, &envelope, &path.last(), sign)?;
    extend_to_goal(cfg, &mut path, cleared, sign)?;
    let goal = path.last().position();
    let (obstacles, detail) = realize(spec, cfg, &envelope, outer_pieces, &strip, rng);
    let clearance = seed_clearance(cfg, margins.min_clearance, &obstacles, &path)?;
    let (seed_trajectory, controls) = timed(&path, robot.dt);
    let bounds = scene_bounds(&obstacles, &path, robot);
    let scenario = Scenario {
        id: id.to_string(),
        stream: spec.stream,
        master_seed: spec.master_seed,
        index: spec.index,
        tier: spec.tier,
        realization: spec.realization,
        style: spec.style,
        exit_direction: spec.exit,
        virtual_car: *car,
        robot: *robot,
        start,
        goal,
        seed_trajectory,
        controls,
        exit_control_index: core_steps,
        exit: ExitStrip {
            x: strip.center.x,
            y: strip.center.y,
            yaw: strip.yaw,
            length: strip.half_length * 2.0,
            width: strip.half_width * 2.0,
        },
        envelope: envelope.rings().cloned().collect(),
        obstacles,
        seed_clearance: clearance,
        bounds,
    };
    Ok((scenario, detail))
}

/// The exit: march the (margin-widened) virtual footprint from the seed's last pose
/// along its final direction of travel until it clears the envelope, then cut the
/// boundary with a strip there. Returns the distance marched, the strip, and the outer
/// ring's pieces without the cut.
fn cut_exit(
    cfg: &GeneratorConfig,
    car: &VirtualCar,
    envelope: &Envelope,
    end: &Pose,
    sign: f64,
) -> Result<(f64, OrientedBox, Vec<Vec<Vec2>>), String> {
    let robot = &cfg.robot;
    let exit_foot = |p: &Pose| virtual_footprint(robot, car, p, cfg.exit_margin);
    let cleared = march_until_clear(envelope, end, sign, cfg.exit_march_step, 5.0, exit_foot)
        .ok_or("footprint never cleared the envelope along the exit heading")?;
    let u = end.heading().scale(sign);
    let centre = robot.footprint(end).center;
    let strip_len = cleared + car.length / 2.0 + cfg.exit_margin + 0.05;
    let strip = OrientedBox {
        center: centre + u.scale(strip_len / 2.0),
        yaw: end.theta,
        half_length: strip_len / 2.0,
        half_width: car.width / 2.0 + cfg.exit_margin,
    };
    let (outer_pieces, outer_cuts) = cut_ring(&envelope.outer, &strip);
    if outer_cuts != 1 {
        return Err(format!(
            "exit strip crosses the outer boundary {outer_cuts} times"
        ));
    }
    for hole in &envelope.holes {
        if cut_ring(hole, &strip).1 != 0 {
            return Err("exit strip crosses an island".into());
        }
    }
    Ok((cleared, strip, outer_pieces))
}

/// Extends the seed straight through the exit, `goal_beyond_exit` past where the
/// footprint cleared; the goal is its end.
fn extend_to_goal(
    cfg: &GeneratorConfig,
    path: &mut SeedPath,
    cleared: f64,
    sign: f64,
) -> Result<(), String> {
    let robot = &cfg.robot;
    let run = cleared + cfg.goal_beyond_exit;
    let ext_steps = (run / (cfg.exit_speed * robot.dt)).ceil() as usize;
    let exit_cmd = Command::new(sign * cfg.exit_speed / robot.max_speed, 0.0);
    for _ in 0..ext_steps {
        path.push(robot, exit_cmd);
    }
    if path.commands.len() > cfg.max_seed_steps {
        return Err(format!(
            "seed trajectory of {} steps is too long",
            path.commands.len()
        ));
    }
    Ok(())
}

/// The boundary as obstacles: thin walls along the cut outer ring and the islands, or
/// posts along the rings grown by the post radius (leaving the exit strip free).
fn realize(
    spec: &InstanceSpec,
    cfg: &GeneratorConfig,
    envelope: &Envelope,
    outer_pieces: Vec<Vec<Vec2>>,
    strip: &OrientedBox,
    rng: &mut ChaCha8Rng,
) -> (Obstacles, InstanceDetail) {
    let mut detail = InstanceDetail {
        cylinder_runs: Vec::new(),
        attempts: 1,
    };
    let obstacles = match spec.realization {
        Realization::Wall => {
            let mut lines = outer_pieces;
            let mut closed = vec![false; lines.len()];
            lines.extend(envelope.holes.iter().cloned());
            closed.resize(lines.len(), true);
            Obstacles {
                walls: walls_along(&lines, &closed, &cfg.wall),
                cylinders: Vec::new(),
            }
        }
        Realization::Cylinder => {
            let rings = envelope.grown(cfg.cylinder.radius);
            let runs = cylinders_along(&rings, strip, &cfg.cylinder, rng);
            let cylinders = runs.iter().flatten().copied().collect();
            detail.cylinder_runs = runs;
            Obstacles {
                walls: Vec::new(),
                cylinders,
            }
        }
    };
    (obstacles, detail)
}

/// The guarantee: the robot's footprint keeps `min_clearance` (the tier's floor) along
/// the whole seed. Returns the least clearance met.
fn seed_clearance(
    cfg: &GeneratorConfig,
    min_clearance: f64,
    obstacles: &Obstacles,
    path: &SeedPath,
) -> Result<f64, String> {
    let robot = &cfg.robot;
    let field = ObstacleField::new(obstacles);
    let mut clearance = f64::INFINITY;
    for p in densify(robot, path, cfg.clearance_step) {
        clearance = field.clearance_below(&robot.footprint(&p), clearance);
        if clearance < min_clearance {
            return Err(format!(
                "seed path clearance {clearance:.4} m below the minimum"
            ));
        }
    }
    Ok(clearance)
}

/// The seed's poses and commands with their times.
fn timed(path: &SeedPath, dt: f64) -> (Vec<TimedPose>, Vec<TimedCommand>) {
    let poses = path
        .poses
        .iter()
        .enumerate()
        .map(|(k, p)| TimedPose {
            t: k as f64 * dt,
            x: p.x,
            y: p.y,
            theta: p.theta,
        })
        .collect();
    let commands = path
        .commands
        .iter()
        .enumerate()
        .map(|(k, c)| TimedCommand {
            t: k as f64 * dt,
            v: c.v,
            steer: c.steer,
        })
        .collect();
    (poses, commands)
}

/// `[x_min, y_min, x_max, y_max]` around every obstacle and the robot along the seed.
fn scene_bounds(obstacles: &Obstacles, path: &SeedPath, robot: &RobotSpec) -> [f64; 4] {
    let mut bounds = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut grow = |p: Vec2, r: f64| {
        bounds[0] = bounds[0].min(p.x - r);
        bounds[1] = bounds[1].min(p.y - r);
        bounds[2] = bounds[2].max(p.x + r);
        bounds[3] = bounds[3].max(p.y + r);
    };
    for w in &obstacles.walls {
        grow(Vec2::new(w.x, w.y), w.length / 2.0);
    }
    for c in &obstacles.cylinders {
        grow(c.center(), c.radius);
    }
    for p in &path.poses {
        grow(p.position(), robot.length);
    }
    bounds
}

/// Instances of a training (or any) stream: index i of `count`, tier and realization
/// fixed when given, otherwise drawn; style and exit direction drawn per instance.
pub fn instance_specs(
    stream: Stream,
    master_seed: u64,
    first_index: u64,
    count: usize,
    tier: Option<Tier>,
    realization: Option<Realization>,
    cfg: &GeneratorConfig,
) -> Vec<InstanceSpec> {
    (0..count as u64)
        .map(|k| {
            let index = first_index + k;
            let mut rng = instance_rng(stream, master_seed, index, 1);
            let drawn_tier = Tier::PAPER[rng.random_range(0..3)];
            let drawn_real = Realization::ALL[rng.random_range(0..2)];
            let style = if rng.random_bool(cfg.turning_fraction.clamp(0.0, 1.0)) {
                Style::Turning
            } else {
                Style::Corridor
            };
            let exit = if rng.random_bool(cfg.reverse_exit_fraction.clamp(0.0, 1.0)) {
                ExitDirection::Reverse
            } else {
                ExitDirection::Forward
            };
            InstanceSpec {
                stream,
                master_seed,
                index,
                tier: tier.unwrap_or(drawn_tier),
                realization: realization.unwrap_or(drawn_real),
                style,
                exit,
            }
        })
        .collect()
}

/// Benchmark generations and instances per cell of the design.
pub const BENCHMARK_GENERATIONS: u32 = 5;
pub const BENCHMARK_PER_CELL: usize = 30;

/// The 180 instances of one benchmark generation: 3 tiers × 2 realizations × 30, each
/// cell alternating styles and exit directions (8 corridor-forward, 7 corridor-reverse,
/// 8 turning-forward, 7 turning-reverse).
pub fn benchmark_specs(master_seed: u64, generation: u32) -> Vec<InstanceSpec> {
    benchmark_specs_of(master_seed, generation, &Tier::PAPER)
}

/// One benchmark generation over `tiers`, in the same design: 60 instances per tier.
/// Cells are numbered in order, so the sweep's generation ([`Tier::ALL`]) starts with
/// exactly the default benchmark's 180 instances and adds tight's and extreme's.
pub fn benchmark_specs_of(master_seed: u64, generation: u32, tiers: &[Tier]) -> Vec<InstanceSpec> {
    let mut specs = Vec::with_capacity(60 * tiers.len());
    let mut j = 0u64;
    for &tier in tiers {
        for realization in Realization::ALL {
            for k in 0..BENCHMARK_PER_CELL {
                let style = if k % 2 == 0 {
                    Style::Corridor
                } else {
                    Style::Turning
                };
                let exit = if (k / 2) % 2 == 0 {
                    ExitDirection::Forward
                } else {
                    ExitDirection::Reverse
                };
                specs.push(InstanceSpec {
                    stream: Stream::Benchmark,
                    master_seed,
                    index: ((generation as u64) << 32) | j,
                    tier,
                    realization,
                    style,
                    exit,
                });
                j += 1;
            }
        }
    }
    specs
}

/// Generates many instances in parallel; the result does not depend on thread count.
pub fn generate_all(
    specs: &[InstanceSpec],
    cfg: &GeneratorConfig,
) -> Result<Vec<Scenario>, GeneratorError> {
    specs
        .par_iter()
        .map(|s| generate_instance(s, cfg))
        .collect()
}

/// As [`generate_all`], with how many draws each instance took.
pub fn generate_all_counted(
    specs: &[InstanceSpec],
    cfg: &GeneratorConfig,
) -> Result<Vec<(Scenario, u32)>, GeneratorError> {
    specs
        .par_iter()
        .map(|s| generate_detailed(s, cfg).map(|(sc, d)| (sc, d.attempts)))
        .collect()
}
