//! Drawings of failed episodes, for the report: the instance as `deadend-world` draws
//! it (obstacles, envelope, seed path, start and goal), with the path the method drove
//! over it in blue and the poses where a step collided as red dots. Drawn by playing
//! the trial again, which gives the same episode: the method is reset and the LiDAR
//! noise is seeded from the instance.

use super::{Trial, run_trial_traced};
use crate::methods::Method;
use deadend_common::Pose;
use deadend_common::sim::env::EnvConfig;
use deadend_common::world::scenario::Scenario;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// The instance's SVG with `path` (pose after each step, collided or not) drawn on it.
pub fn render(scenario: &Scenario, path: &[(Pose, bool)], caption: &str) -> String {
    let mut svg = deadend_common::world::export::svg::render(scenario);
    let mut overlay = String::from("<g transform=\"scale(1,-1)\">\n");
    let start = scenario.start;
    let points: Vec<String> = std::iter::once(&(start, false))
        .chain(path)
        .map(|(p, _)| format!("{:.4},{:.4}", p.x, p.y))
        .collect();
    let _ = writeln!(
        overlay,
        r##"<polyline points="{}" fill="none" stroke="#0072b2" stroke-width="0.012"/>"##,
        points.join(" ")
    );
    for (p, _) in path.iter().filter(|(_, hit)| *hit) {
        let _ = writeln!(
            overlay,
            r##"<circle cx="{:.4}" cy="{:.4}" r="0.02" fill="#d55e00"/>"##,
            p.x, p.y
        );
    }
    overlay.push_str("</g>\n");
    let _ = writeln!(overlay, "<title>{caption}</title>");
    let at = svg.rfind("</svg>").unwrap_or(svg.len());
    svg.insert_str(at, &overlay);
    svg
}

/// Plays the first `limit` failed trials of `trials` again with `method` and writes
/// one drawing each into `dir` (`METHOD-INSTANCE.svg`); returns the files.
pub fn draw(
    trials: &[Trial],
    scenarios: &[Scenario],
    method: &mut dyn Method,
    cfg: &EnvConfig,
    limit: usize,
    dir: &Path,
) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for t in trials.iter().filter(|t| !t.success).take(limit) {
        let Some(s) = scenarios.iter().find(|s| s.id == t.scenario) else {
            continue;
        };
        let mut path = Vec::new();
        let again = run_trial_traced(&t.method, method, s, cfg, &mut |p, hit| path.push((p, hit)));
        let outcome = if again.crashed { "crash" } else { "time-out" };
        let caption = format!(
            "{} on {}: {outcome} after {} steps, {} collisions ({} {} {} exit {})",
            t.method, s.id, again.steps, again.collisions, t.tier, t.realization, t.style, t.exit
        );
        std::fs::create_dir_all(dir)?;
        let file = dir.join(format!("{}-{}.svg", t.method, s.id));
        std::fs::write(&file, render(s, &path, &caption))?;
        out.push(file);
    }
    Ok(out)
}
