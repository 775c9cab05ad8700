//! Where TEB's two gradients part: drives TEB with one gradient over benchmark
//! instances and, at every planning step, plans the same step from the same state (grid,
//! global search, band) with the other gradient, then compares how each optimisation
//! ended. The first optimisation of a step starts from identical bands, so its final
//! objectives compare the two optimisers on the same problem.
//!
//! cargo run --release -p deadend-eval --example teb_gradient_audit -- \
//!     --per-cell 2 [--iterations 15] [--drive central-differences]

use clap::Parser;
use deadend_common::sim::env::EnvConfig;
use deadend_common::world::generator::{
    BENCHMARK_GENERATIONS, BENCHMARK_PER_CELL, GeneratorConfig, benchmark_specs,
};
use deadend_common::world::scenario::Scenario;
use deadend_common::world::seeds::BENCHMARK_SEED;
use deadend_eval::methods::teb::{TebMethod, TebMethodConfig};
use deadend_eval::methods::{Method, Sensing};
use deadend_eval::run_trial;
use deadend_planners::teb::{Band, Optimized, Stop, TebGradient};
use rayon::prelude::*;

#[derive(Parser)]
struct Cli {
    /// Instances per tier × realization cell of each of the 5 generations (1..=30).
    #[arg(long, default_value_t = 2)]
    per_cell: usize,
    /// L-BFGS iterations per optimisation, for both gradients (TEB's default: 15).
    #[arg(long, default_value_t = 15)]
    iterations: u64,
    /// The gradient that drives the robot; the other one shadows it.
    #[arg(long, value_enum, default_value = "central-differences")]
    drive: TebGradient,
}

/// One planning step, both ways.
struct Row {
    driven: Vec<Optimized>,
    shadow: Vec<Optimized>,
    action_gap: f32,
    /// The driven command's v̂, and the driven band's shortest chord, m.
    speed: f32,
    shortest_chord: f64,
    /// At the driven band after the step: ‖g_cd − g_an‖ / ‖g_an‖ of the two gradients,
    /// and what the parameter where they differ most is.
    gradient_gap: f64,
    /// The same for the obstacle terms alone and for the edges alone (both over ‖g_an‖).
    obstacle_gap: f64,
    edge_gap: f64,
    widest: Parameter,
    sources: [usize; 3],
}

/// A band parameter, by what it is.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
enum Parameter {
    /// An interval at the 0.01 s floor the optimiser clamps it to.
    IntervalAtFloor,
    Interval,
    /// A pose coordinate next to a chord under 1 mm.
    PoseByShortChord,
    Pose,
}

/// The parameter (poses 1..n−1 as x, y, θ, then the intervals) where `cd` and `an`
/// differ most, by kind.
fn widest_gap(band: &Band, cd: &[f64], an: &[f64]) -> Parameter {
    let Some(k) =
        (0..cd.len()).max_by(|&a, &b| (cd[a] - an[a]).abs().total_cmp(&(cd[b] - an[b]).abs()))
    else {
        return Parameter::Pose;
    };
    let poses = 3 * (band.poses.len() - 2);
    if k >= poses {
        if band.dts[k - poses] <= 0.01 + 1e-12 {
            Parameter::IntervalAtFloor
        } else {
            Parameter::Interval
        }
    } else {
        let j = k / 3 + 1;
        let chord =
            |a: usize, b: usize| (band.poses[b].position() - band.poses[a].position()).norm();
        if chord(j - 1, j).min(chord(j, j + 1)) < 1e-3 {
            Parameter::PoseByShortChord
        } else {
            Parameter::Pose
        }
    }
}

/// The shortest chord between consecutive poses of a band, m: a zero-length interval
/// is where the direction of motion (the chord's sign along the heading) can flip
/// within a finite difference's step.
fn shortest_chord(band: &Band) -> f64 {
    band.poses
        .windows(2)
        .map(|w| (w[1].position() - w[0].position()).norm())
        .fold(f64::INFINITY, f64::min)
}

/// TEB that also plans every step with the other gradient from the same state.
struct Audit {
    main: TebMethod,
    other: TebGradient,
    rows: Vec<Row>,
}

impl Method for Audit {
    fn reset(&mut self, scenario: &Scenario) {
        self.main.reset(scenario);
    }

    fn act(&mut self, s: &Sensing) -> [f32; 2] {
        let mut shadow = self.main.clone();
        shadow.set_gradient(self.other);
        let a = self.main.act(s);
        let b = shadow.act(s);
        if !self.main.optimized().is_empty() {
            let g = self.main.gradients();
            let (cd, an) = (&g.central, &g.analytic);
            let norm = |v: &mut dyn Iterator<Item = f64>| v.map(|g| g * g).sum::<f64>().sqrt();
            let scale = norm(&mut an.iter().copied()).max(1e-300);
            let gradient_gap = norm(&mut cd.iter().zip(an).map(|(c, a)| c - a)) / scale;
            let obstacle_gap = norm(
                &mut g
                    .obstacle_central
                    .iter()
                    .zip(&g.obstacle_analytic)
                    .map(|(c, a)| c - a),
            ) / scale;
            let edge_gap = norm(
                &mut (0..cd.len())
                    .map(|k| (cd[k] - g.obstacle_central[k]) - (an[k] - g.obstacle_analytic[k])),
            ) / scale;
            let widest = widest_gap(self.main.band(), cd, an);
            self.rows.push(Row {
                driven: self.main.optimized().to_vec(),
                shadow: shadow.optimized().to_vec(),
                action_gap: (a[0] - b[0]).abs().max((a[1] - b[1]).abs()),
                speed: a[0],
                shortest_chord: shortest_chord(self.main.band()),
                gradient_gap,
                obstacle_gap,
                edge_gap,
                widest,
                sources: g.obstacle_gap_sources,
            });
        }
        a
    }
}

fn stop_share(opts: &[&Optimized], stop: Stop) -> f64 {
    100.0 * opts.iter().filter(|o| o.stop == stop).count() as f64 / opts.len().max(1) as f64
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    anyhow::ensure!(
        (1..=BENCHMARK_PER_CELL).contains(&cli.per_cell),
        "--per-cell must be in 1..={BENCHMARK_PER_CELL}"
    );
    let specs: Vec<_> = (0..BENCHMARK_GENERATIONS)
        .flat_map(|g| benchmark_specs(BENCHMARK_SEED, g))
        .filter(|s| ((s.index & 0xFFFF_FFFF) as usize) % BENCHMARK_PER_CELL < cli.per_cell)
        .collect();
    let scenarios =
        deadend_common::world::generator::generate_all(&specs, &GeneratorConfig::default())?;
    let env = EnvConfig::default();
    let mut cfg = TebMethodConfig::default();
    cfg.teb.iterations = cli.iterations;
    cfg.teb.gradient = cli.drive;
    let other = match cli.drive {
        TebGradient::CentralDifferences => TebGradient::Analytic,
        TebGradient::Analytic
        | TebGradient::CentralDifferencesFixedDirection
        | TebGradient::AnalyticEdges => TebGradient::CentralDifferences,
    };
    let results: Vec<(bool, bool, Vec<Row>)> = scenarios
        .par_iter()
        .map(|sc| {
            let mut audit = Audit {
                main: TebMethod::new(cfg, env.robot, env.lidar),
                other,
                rows: Vec::new(),
            };
            let t = run_trial("teb", &mut audit, sc, &env);
            (t.success, t.truncated, audit.rows)
        })
        .collect();
    let rows: Vec<&Row> = results.iter().flat_map(|r| &r.2).collect();
    let successes = results.iter().filter(|r| r.0).count();
    println!(
        "{} instances, driven by {:?} at {} iterations: {successes} escaped; {} planning steps",
        results.len(),
        cli.drive,
        cli.iterations,
        rows.len()
    );
    println!();
    println!(
        "| gradient | optimisations | ran all iterations % | converged % | line search failed % | error % | mean iterations | mean end / start |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (name, pick) in [
        (format!("{:?} (drives)", cli.drive), 0),
        (format!("{other:?} (shadow)"), 1),
    ] {
        let opts: Vec<&Optimized> = rows
            .iter()
            .flat_map(|r| if pick == 0 { &r.driven } else { &r.shadow })
            .collect();
        let iters =
            opts.iter().map(|o| o.iterations as f64).sum::<f64>() / opts.len().max(1) as f64;
        let ratio = opts
            .iter()
            .filter(|o| o.start > 0.0)
            .map(|o| o.end / o.start)
            .sum::<f64>()
            / opts.iter().filter(|o| o.start > 0.0).count().max(1) as f64;
        println!(
            "| {name} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {iters:.2} | {ratio:.4} |",
            opts.len(),
            stop_share(&opts, Stop::Iterations),
            stop_share(&opts, Stop::Converged),
            stop_share(&opts, Stop::LineSearchFailed),
            stop_share(&opts, Stop::Error),
        );
    }
    // The first optimisation of a step: the same band, grid and speed for both.
    let firsts: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r.driven[0].end, r.shadow[0].end))
        .collect();
    let tol = |a: f64, b: f64| 1e-9 * a.abs().max(b.abs()).max(1e-12);
    let lower = firsts
        .iter()
        .filter(|(d, s)| s < &(d - tol(*d, *s)))
        .count();
    let higher = firsts
        .iter()
        .filter(|(d, s)| s > &(d + tol(*d, *s)))
        .count();
    let mut ratios: Vec<f64> = firsts
        .iter()
        .filter(|(d, _)| *d > 0.0)
        .map(|(d, s)| s / d)
        .collect();
    ratios.sort_by(f64::total_cmp);
    let q = |p: f64| {
        ratios
            .get(((ratios.len() as f64 - 1.0) * p) as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    println!();
    println!(
        "first optimisation of each step, same start: the shadow ends lower in {lower}, higher in {higher}, equal in {} of {} steps; shadow / driven end objective: 10th {:.4}, median {:.4}, 90th {:.4}",
        firsts.len() - lower - higher,
        firsts.len(),
        q(0.1),
        q(0.5),
        q(0.9)
    );
    let gaps = rows.iter().filter(|r| r.action_gap > 0.05).count();
    println!(
        "commands differ by more than 0.05 (of [-1, 1]) in {gaps} of {} steps",
        rows.len()
    );
    // When one optimiser's line search fails and the other's does not, who ends lower?
    for (label, cond) in [
        ("only the driven one's line search failed", (true, false)),
        ("only the shadow's line search failed", (false, true)),
    ] {
        let sel: Vec<&&Row> = rows
            .iter()
            .filter(|r| {
                (
                    r.driven[0].stop == Stop::LineSearchFailed,
                    r.shadow[0].stop == Stop::LineSearchFailed,
                ) == cond
            })
            .collect();
        let shadow_lower = sel
            .iter()
            .filter(|r| r.shadow[0].end < r.driven[0].end)
            .count();
        println!(
            "{label}: {} steps, the shadow ends lower in {shadow_lower}",
            sel.len()
        );
    }
    // Does the driven robot stand still, and on what bands? Over all steps, and over
    // the steps of the trials that ran out of time.
    let still = |rs: &[&Row]| {
        let n = rs.len().max(1) as f64;
        (
            rs.len(),
            100.0 * rs.iter().filter(|r| r.speed.abs() < 0.02).count() as f64 / n,
            100.0 * rs.iter().filter(|r| r.shortest_chord < 1e-3).count() as f64 / n,
            100.0 * rs.iter().filter(|r| r.shortest_chord < 1e-5).count() as f64 / n,
            100.0
                * rs.iter()
                    .filter(|r| r.speed.abs() < 0.02 && r.shortest_chord < 1e-3)
                    .count() as f64
                / n,
        )
    };
    let timed_out: Vec<&Row> = results.iter().filter(|r| r.1).flat_map(|r| &r.2).collect();
    println!();
    println!(
        "| driven steps | steps | command v̂ within ±0.02 % | a chord under 1 mm % | under 0.01 mm % | v̂ within ±0.02 and a chord under 1 mm % |"
    );
    println!("|---|---|---|---|---|---|");
    for (label, rs) in [("all", rows.clone()), ("of the time-outs", timed_out)] {
        let (n, s, c, c5, b) = still(&rs);
        println!("| {label} | {n} | {s:.1} | {c:.1} | {c5:.1} | {b:.1} |");
    }
    // How far apart the two gradients are where the driven optimisation ended.
    let mut gaps: Vec<f64> = rows.iter().map(|r| r.gradient_gap).collect();
    gaps.sort_by(f64::total_cmp);
    let at = |p: f64| gaps[((gaps.len() as f64 - 1.0) * p) as usize];
    println!();
    println!(
        "the two gradients at the driven band after each step, ‖cd − analytic‖ / ‖analytic‖: median {:.1e}, 90th {:.1e}, 99th {:.1e}, largest {:.1e}; above 1e-3 in {} of {} steps",
        at(0.5),
        at(0.9),
        at(0.99),
        at(1.0),
        gaps.iter().filter(|&&g| g > 1e-3).count(),
        gaps.len()
    );
    let apart: Vec<&&Row> = rows.iter().filter(|r| r.gradient_gap > 1e-3).collect();
    for kind in [
        Parameter::IntervalAtFloor,
        Parameter::Interval,
        Parameter::PoseByShortChord,
        Parameter::Pose,
    ] {
        println!(
            "  of those, widest at {kind:?}: {}",
            apart.iter().filter(|r| r.widest == kind).count()
        );
    }
    println!(
        "  of those, the obstacle terms' gradients alone differ by more than 1e-3 in {}, the edges' in {}",
        apart.iter().filter(|r| r.obstacle_gap > 1e-3).count(),
        apart.iter().filter(|r| r.edge_gap > 1e-3).count()
    );
    let sources = rows.iter().fold([0; 3], |a, r| {
        [
            a[0] + r.sources[0],
            a[1] + r.sources[1],
            a[2] + r.sources[2],
        ]
    });
    println!(
        "poses whose obstacle gradients differ (by more than 1e-6), over all steps: at a tie of the two footprint circles {}, at a kink of the distance field's interpolation {}, neither {}",
        sources[0], sources[1], sources[2]
    );
    Ok(())
}
