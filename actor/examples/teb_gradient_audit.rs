//! Where TEB's two gradients part: drives TEB with one gradient over benchmark
//! instances and, at every planning step, plans the same step from the same state (grid,
//! global search, band) with the other gradient, then compares how each optimisation
//! ended. The first optimisation of a step starts from identical bands, so its final
//! objectives compare the two optimisers on the same problem.
//!
//! cargo run --release -p deadend-actor --example teb_gradient_audit -- \
//!     --per-cell 2 [--iterations 15] [--drive central-differences]

use clap::Parser;
use deadend_actor::eval::run_trial;
use deadend_actor::methods::teb::{TebMethod, TebMethodConfig};
use deadend_actor::methods::{Method, Sensing};
use deadend_actor::planning::teb::{Optimized, Stop, TebGradient};
use deadend_common::sim::env::EnvConfig;
use deadend_common::world::generator::{
    BENCHMARK_GENERATIONS, BENCHMARK_PER_CELL, GeneratorConfig, benchmark_specs,
};
use deadend_common::world::scenario::Scenario;
use deadend_common::world::seeds::BENCHMARK_SEED;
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
            self.rows.push(Row {
                driven: self.main.optimized().to_vec(),
                shadow: shadow.optimized().to_vec(),
                action_gap: (a[0] - b[0]).abs().max((a[1] - b[1]).abs()),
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
        TebGradient::Analytic => TebGradient::CentralDifferences,
    };
    let results: Vec<(bool, Vec<Row>)> = scenarios
        .par_iter()
        .map(|sc| {
            let mut audit = Audit {
                main: TebMethod::new(cfg, env.robot, env.lidar),
                other,
                rows: Vec::new(),
            };
            let t = run_trial("teb", &mut audit, sc, &env);
            (t.success, audit.rows)
        })
        .collect();
    let rows: Vec<&Row> = results.iter().flat_map(|r| &r.1).collect();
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
    Ok(())
}
