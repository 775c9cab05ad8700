//! `deadend-world`: generate training scenarios and the held-out benchmark, export them,
//! and verify them by replaying their seed controls. `main` only calls [`run`], so the
//! tests drive exactly this code.
//!
//! Exit codes: 0 success; 1 verification found infeasible instances or generation gave
//! up; 2 bad flags, unreadable or malformed input (nothing is written then).

use crate::sim::env::EnvConfig;
use crate::world::export::{sdf, svg, tiling};
use crate::world::generator::{
    BENCHMARK_GENERATIONS, GeneratorConfig, benchmark_specs_of, generate_all, generate_all_counted,
    instance_specs,
};
use crate::world::scenario::{Realization, Scenario, Tier};
use crate::world::scenario_io::{self, ScenarioFileError, write_atomic};
use crate::world::seeds::{BENCHMARK_SEED, Stream};
use crate::world::tier_report::{self, Drawn};
use crate::world::verify::replay_all;
use clap::{Parser, Subcommand, ValueEnum};
use std::collections::BTreeMap;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(
    name = "deadend-world",
    version,
    about = "Generate, export and verify guaranteed-escapable dead-end scenarios"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: WorldCommand,
}

#[derive(Subcommand, Debug)]
pub enum WorldCommand {
    /// Generate training scenarios (training seed stream) into DIR/scenarios.json.
    Generate {
        /// Master seed of the training stream; the same seed gives byte-identical files.
        #[arg(long)]
        seed: u64,
        /// Number of instances.
        #[arg(long)]
        count: usize,
        /// Fix the virtual-car tier (default: drawn per instance).
        #[arg(long, value_enum)]
        tier: Option<TierArg>,
        /// Fix the obstacle realization (default: drawn per instance).
        #[arg(long, value_enum)]
        realization: Option<RealizationArg>,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Also write a tiled Gazebo world, DIR/world.sdf, and DIR/tiling.json.
        #[arg(long)]
        sdf: bool,
        /// Also draw every instance as DIR/svg/<id>.svg.
        #[arg(long)]
        svg: bool,
        /// Generator settings (TOML, fields of GeneratorConfig; omitted ones keep their
        /// documented defaults).
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Write the held-out benchmark: 5 generations × 180 instances (3 tiers × 2
    /// realizations × 30), one folder per generation, from the benchmark seed stream.
    Benchmark {
        /// Benchmark master seed (default: the documented benchmark seed 20251213).
        #[arg(long, default_value_t = BENCHMARK_SEED)]
        seed: u64,
        /// Output directory (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Also draw instances as SVG into each generation's svg/ folder.
        #[arg(long)]
        svg: bool,
        /// With --svg: draw only the first N instances of each generation.
        #[arg(long)]
        svg_limit: Option<usize>,
        /// Also write a tiled Gazebo world per generation.
        #[arg(long)]
        sdf: bool,
        /// Generator settings (TOML), as for `generate`.
        #[arg(long)]
        config: Option<PathBuf>,
        /// The sweep benchmark instead: all five tiers (tight and extreme after the
        /// paper's three), 5 generations × 300 instances, the same design per tier; each
        /// generation's first 180 are the default benchmark's. Also writes
        /// tiers.json and prints, per tier, the clearance, the redraw rate, the seed
        /// paths' least clearance and the styles and exits produced.
        #[arg(long)]
        sweep: bool,
    },
    /// Replay every instance's seed controls on the robot (LiDAR and collisions on) and
    /// print `verified K/N feasible`; exits 1 unless every instance reaches its goal
    /// without a collision.
    Verify {
        /// A scenarios.json file, a folder holding one, or a benchmark folder.
        path: PathBuf,
    },
    /// Draw a recorded episode (an actor's or the evaluator's MCAP file) as OUT.svg and
    /// OUT.png: the instance, the footprint along the path, forward (blue) and reverse
    /// (orange) driving, blocked steps (red), the goal and the exit.
    Render {
        /// The episode's .mcap file.
        episode: PathBuf,
        /// Output path without extension (default: the episode's, beside it).
        #[arg(long)]
        out: Option<PathBuf>,
        /// PNG pixels per SVG pixel (the SVG is 400 px on its longer side).
        #[arg(long, default_value_t = 2.0)]
        scale: f32,
    },
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum TierArg {
    Easy,
    Medium,
    Hard,
    /// The paper's hard virtual car, no extra inflation (4 cm per side).
    Tight,
    /// A virtual car 2 cm larger than the robot on every side.
    Extreme,
}

impl From<TierArg> for Tier {
    fn from(t: TierArg) -> Self {
        match t {
            TierArg::Easy => Tier::Easy,
            TierArg::Medium => Tier::Medium,
            TierArg::Hard => Tier::Hard,
            TierArg::Tight => Tier::Tight,
            TierArg::Extreme => Tier::Extreme,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum RealizationArg {
    Wall,
    Cylinder,
}

impl From<RealizationArg> for Realization {
    fn from(r: RealizationArg) -> Self {
        match r {
            RealizationArg::Wall => Realization::Wall,
            RealizationArg::Cylinder => Realization::Cylinder,
        }
    }
}

/// Failures, each with its exit code.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error(transparent)]
    File(#[from] ScenarioFileError),
    #[error("{path}: invalid generator config: {message}")]
    Config { path: PathBuf, message: String },
    #[error("{0}")]
    Input(String),
    #[error(transparent)]
    Generator(#[from] crate::world::generator::GeneratorError),
    #[error("verified {feasible}/{total} feasible")]
    Infeasible { feasible: usize, total: usize },
}

impl WorldError {
    pub fn exit_code(&self) -> i32 {
        match self {
            WorldError::File(ScenarioFileError::Write { .. }) => 1,
            WorldError::File(_) | WorldError::Config { .. } | WorldError::Input(_) => 2,
            WorldError::Generator(_) | WorldError::Infeasible { .. } => 1,
        }
    }
}

/// Parses `args` (program name first) and runs the command; returns the exit code.
pub fn run<I, T>(args: I) -> i32
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { 2 } else { 0 };
        }
    };
    match execute(cli.command) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("deadend-world: error: {e}");
            e.exit_code()
        }
    }
}

fn load_config(path: Option<&Path>) -> Result<GeneratorConfig, WorldError> {
    let Some(path) = path else {
        return Ok(GeneratorConfig::default());
    };
    let text = std::fs::read_to_string(path).map_err(|e| WorldError::Config {
        path: path.into(),
        message: e.to_string(),
    })?;
    toml::from_str(&text).map_err(|e| WorldError::Config {
        path: path.into(),
        message: e.to_string(),
    })
}

/// Everything one output folder gets, rendered in memory before anything is written.
fn write_folder(
    dir: &Path,
    scenarios: Vec<Scenario>,
    svg_limit: Option<usize>,
    with_sdf: bool,
) -> Result<(), WorldError> {
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    if let Some(limit) = svg_limit {
        for s in scenarios.iter().take(limit) {
            files.push((
                dir.join("svg").join(format!("{}.svg", s.id)),
                svg::render(s).into_bytes(),
            ));
        }
    }
    if with_sdf {
        let t = tiling::tile(&scenarios, 1.0);
        files.push((
            dir.join("world.sdf"),
            sdf::world(&scenarios, &t).into_bytes(),
        ));
        files.push((
            dir.join("tiling.json"),
            serde_json::to_vec_pretty(&t).expect("tiling serialises"),
        ));
    }
    files.push((dir.join("scenarios.json"), scenario_io::to_json(scenarios)));
    for (path, bytes) in files {
        write_atomic(&path, &bytes)?;
    }
    Ok(())
}

fn execute(cmd: WorldCommand) -> Result<(), WorldError> {
    match cmd {
        WorldCommand::Generate {
            seed,
            count,
            tier,
            realization,
            out,
            sdf,
            svg,
            config,
        } => {
            if count == 0 {
                return Err(WorldError::Input("--count must be at least 1".into()));
            }
            let cfg = load_config(config.as_deref())?;
            let t0 = Instant::now();
            let specs = instance_specs(
                Stream::Training,
                seed,
                0,
                count,
                tier.map(Into::into),
                realization.map(Into::into),
                &cfg,
            );
            let scenarios = generate_all(&specs, &cfg)?;
            let secs = t0.elapsed().as_secs_f64();
            write_folder(&out, scenarios, svg.then_some(usize::MAX), sdf)?;
            println!(
                "generated {count} training scenarios (seed {seed}) in {secs:.2} s ({:.0}/s) into {}",
                count as f64 / secs,
                out.display()
            );
            Ok(())
        }
        WorldCommand::Benchmark {
            seed,
            out,
            svg,
            svg_limit,
            sdf,
            config,
            sweep,
        } => {
            let cfg = load_config(config.as_deref())?;
            let tiers: &[Tier] = if sweep { &Tier::ALL } else { &Tier::PAPER };
            let t0 = Instant::now();
            let mut generations = Vec::new();
            let mut drawn = Vec::new();
            for g in 0..BENCHMARK_GENERATIONS {
                let counted = generate_all_counted(&benchmark_specs_of(seed, g, tiers), &cfg)?;
                let (scenarios, draws): (Vec<Scenario>, Vec<u32>) = counted.into_iter().unzip();
                if sweep {
                    drawn.extend(scenarios.iter().zip(draws).map(|(s, d)| Drawn::of(s, d)));
                }
                generations.push(scenarios);
            }
            let secs = t0.elapsed().as_secs_f64();
            let total: usize = generations.iter().map(Vec::len).sum();
            let limit = svg.then(|| svg_limit.unwrap_or(usize::MAX));
            for (g, scenarios) in generations.into_iter().enumerate() {
                write_folder(&out.join(format!("generation-{g}")), scenarios, limit, sdf)?;
            }
            let names: Vec<&str> = tiers.iter().map(|t| t.name()).collect();
            let manifest = serde_json::json!({
                "schema": "deadend-benchmark/1",
                "seed": seed,
                "generations": BENCHMARK_GENERATIONS,
                "instances_per_generation": 60 * tiers.len(),
                "design": format!("{} tiers ({}) x 2 realizations x 30; styles alternate, exit directions alternate in pairs", tiers.len(), names.join(", ")),
            });
            write_atomic(
                &out.join("benchmark.json"),
                &serde_json::to_vec_pretty(&manifest).expect("json"),
            )?;
            if sweep {
                let report = tier_report::TierReport::of(&cfg, &drawn);
                write_atomic(
                    &out.join("tiers.json"),
                    &serde_json::to_vec_pretty(&report).expect("json"),
                )?;
                print!("{}", report.table());
            }
            println!(
                "generated benchmark seed {seed}: {BENCHMARK_GENERATIONS} generations, {total} instances in {secs:.2} s into {}",
                out.display()
            );
            Ok(())
        }
        WorldCommand::Verify { path } => verify(&path),
        WorldCommand::Render {
            episode,
            out,
            scale,
        } => render(&episode, out, scale),
    }
}

fn render(episode: &Path, out: Option<PathBuf>, scale: f32) -> Result<(), WorldError> {
    use crate::world::export::episode;
    if !(scale > 0.0 && scale <= 20.0) {
        return Err(WorldError::Input(format!(
            "--scale {scale} must lie in (0, 20]"
        )));
    }
    let input = |e: episode::RenderError| WorldError::Input(e.to_string());
    let (scenario, ep) = episode::read_mcap(episode).map_err(input)?;
    let collisions = ep.collided.iter().filter(|c| **c).count();
    let caption = format!(
        "{}: {} steps, {collisions} collisions ({} {} {} exit {})",
        scenario.id,
        ep.collided.len(),
        scenario.tier.name(),
        scenario.realization.name(),
        scenario.style.name(),
        scenario.exit_direction.name()
    );
    let svg = episode::svg(&scenario, &ep, &caption);
    let png = episode::png(&svg, scale).map_err(input)?;
    let stem = out.unwrap_or_else(|| episode.with_extension(""));
    let with = |ext: &str| {
        let mut p = stem.clone().into_os_string();
        p.push(ext);
        PathBuf::from(p)
    };
    let (svg_path, png_path) = (with(".svg"), with(".png"));
    write_atomic(&svg_path, svg.as_bytes())?;
    write_atomic(&png_path, &png)?;
    println!("{caption}\n{}\n{}", svg_path.display(), png_path.display());
    Ok(())
}

/// The scenario files under a path: the file itself, DIR/scenarios.json, or
/// DIR/generation-*/scenarios.json.
pub fn scenario_files(path: &Path) -> Result<Vec<PathBuf>, WorldError> {
    if path.is_file() {
        return Ok(vec![path.into()]);
    }
    if !path.is_dir() {
        return Err(WorldError::Input(format!(
            "{}: no such file or folder",
            path.display()
        )));
    }
    let direct = path.join("scenarios.json");
    if direct.is_file() {
        return Ok(vec![direct]);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| WorldError::Input(format!("{}: {e}", path.display())))?
        .filter_map(|e| e.ok())
        .map(|e| e.path().join("scenarios.json"))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(WorldError::Input(format!(
            "{}: holds no scenarios.json (nor generation-*/scenarios.json)",
            path.display()
        )));
    }
    Ok(files)
}

/// (tier, realization, style, exit direction).
type CellKey = (String, String, String, String);
/// (instances, feasible, total replay steps, least seed clearance).
type CellStats = (usize, usize, usize, f64);

fn verify(path: &Path) -> Result<(), WorldError> {
    let mut scenarios = Vec::new();
    for f in scenario_files(path)? {
        scenarios.extend(scenario_io::load(&f)?.scenarios);
    }
    let t0 = Instant::now();
    let replays = replay_all(&scenarios, &EnvConfig::default());
    let secs = t0.elapsed().as_secs_f64();
    let mut cells: BTreeMap<CellKey, CellStats> = BTreeMap::new();
    for (s, r) in scenarios.iter().zip(&replays) {
        let key = (
            s.tier.name().to_string(),
            s.realization.name().to_string(),
            s.style.name().to_string(),
            s.exit_direction.name().to_string(),
        );
        let e = cells.entry(key).or_insert((0, 0, 0, f64::INFINITY));
        e.0 += 1;
        e.1 += r.feasible() as usize;
        e.2 += r.steps;
        e.3 = e.3.min(s.seed_clearance);
        if !r.feasible() {
            eprintln!(
                "infeasible: {} (goal {}, collisions {}, steps {})",
                r.id, r.reached_goal, r.collisions, r.steps
            );
        }
    }
    println!(
        "{:<7} {:<9} {:<9} {:<8} {:>5} {:>9} {:>10} {:>14}",
        "tier", "obstacle", "style", "exit", "n", "feasible", "mean steps", "min clearance"
    );
    for ((tier, real, style, exit), (n, ok, steps, clear)) in &cells {
        println!(
            "{tier:<7} {real:<9} {style:<9} {exit:<8} {n:>5} {ok:>9} {:>10.1} {:>12.3} m",
            *steps as f64 / *n as f64,
            clear
        );
    }
    let feasible = replays.iter().filter(|r| r.feasible()).count();
    let total = replays.len();
    println!("replayed {total} instances in {secs:.2} s");
    println!("verified {feasible}/{total} feasible");
    if feasible == total {
        Ok(())
    } else {
        Err(WorldError::Infeasible { feasible, total })
    }
}
