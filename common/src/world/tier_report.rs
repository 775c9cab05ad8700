//! What the generator produced at each tier of a benchmark: the clearance the tier
//! leaves, how often a draw was rejected, the least clearance along the seed paths, and
//! the shapes that survived (styles, exits, seed length, direction changes), so that a
//! tight tier made only of the easiest shapes shows.

use crate::world::generator::GeneratorConfig;
use crate::world::scenario::{ExitDirection, Scenario, Style, Tier};
use serde::Serialize;

/// One generated instance, as the report counts it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drawn {
    pub tier: Tier,
    pub style: Style,
    pub exit: ExitDirection,
    /// Least clearance along the seed path, m.
    pub seed_clearance: f64,
    /// Control periods of the seed trajectory.
    pub seed_steps: usize,
    /// Changes between forward and reverse along the seed.
    pub direction_changes: usize,
    /// Draws it took (1: the first was accepted).
    pub draws: u32,
}

impl Drawn {
    pub fn of(s: &Scenario, draws: u32) -> Self {
        let signs: Vec<bool> = s
            .controls
            .iter()
            .filter(|c| c.v != 0.0)
            .map(|c| c.v > 0.0)
            .collect();
        Self {
            tier: s.tier,
            style: s.style,
            exit: s.exit_direction,
            seed_clearance: s.seed_clearance,
            seed_steps: s.controls.len(),
            direction_changes: signs.windows(2).filter(|w| w[0] != w[1]).count(),
            draws,
        }
    }
}

/// One tier's line of the report.
#[derive(Debug, Clone, Serialize)]
pub struct TierLine {
    pub tier: &'static str,
    /// Room around the robot per side and at each end, m (virtual car plus inflation).
    pub clearance_per_side: f64,
    pub clearance_at_each_end: f64,
    /// The floor the seed path's clearance was held to, m.
    pub min_clearance_floor: f64,
    pub instances: usize,
    pub draws: u64,
    /// Rejected draws over all draws.
    pub redraw_rate: f64,
    /// Least and median seed-path clearance, m.
    pub seed_clearance_min: f64,
    pub seed_clearance_median: f64,
    pub corridor: usize,
    pub turning: usize,
    pub forward_exit: usize,
    pub reverse_exit: usize,
    pub mean_seed_steps: f64,
    pub mean_direction_changes: f64,
}

/// The report over every tier present, loosest first.
#[derive(Debug, Clone, Serialize)]
pub struct TierReport {
    pub tiers: Vec<TierLine>,
}

impl TierReport {
    pub fn of(cfg: &GeneratorConfig, drawn: &[Drawn]) -> Self {
        let tiers = Tier::ALL
            .into_iter()
            .filter_map(|tier| {
                let of: Vec<&Drawn> = drawn.iter().filter(|d| d.tier == tier).collect();
                if of.is_empty() {
                    return None;
                }
                let n = of.len();
                let draws: u64 = of.iter().map(|d| d.draws as u64).sum();
                let mut clear: Vec<f64> = of.iter().map(|d| d.seed_clearance).collect();
                clear.sort_by(f64::total_cmp);
                let (side, end) = cfg.tier_clearance(tier);
                let count = |f: &dyn Fn(&Drawn) -> bool| of.iter().filter(|d| f(d)).count();
                let mean = |f: &dyn Fn(&Drawn) -> usize| {
                    of.iter().map(|d| f(d) as f64).sum::<f64>() / n as f64
                };
                Some(TierLine {
                    tier: tier.name(),
                    clearance_per_side: side,
                    clearance_at_each_end: end,
                    min_clearance_floor: cfg.margins(tier).min_clearance,
                    instances: n,
                    draws,
                    redraw_rate: (draws - n as u64) as f64 / draws as f64,
                    seed_clearance_min: clear[0],
                    seed_clearance_median: clear[n / 2],
                    corridor: count(&|d| d.style == Style::Corridor),
                    turning: count(&|d| d.style == Style::Turning),
                    forward_exit: count(&|d| d.exit == ExitDirection::Forward),
                    reverse_exit: count(&|d| d.exit == ExitDirection::Reverse),
                    mean_seed_steps: mean(&|d| d.seed_steps),
                    mean_direction_changes: mean(&|d| d.direction_changes),
                })
            })
            .collect();
        Self { tiers }
    }

    /// The report as a Markdown table.
    pub fn table(&self) -> String {
        let mut s = String::from(
            "| tier | per side, m | each end, m | floor, m | instances | redraw rate | seed clearance min / median, m | corridor / turning | forward / reverse | seed steps | direction changes |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for t in &self.tiers {
            s.push_str(&format!(
                "| {} | {:.3} | {:.3} | {:.3} | {} | {:.1} % | {:.3} / {:.3} | {} / {} | {} / {} | {:.1} | {:.2} |\n",
                t.tier,
                t.clearance_per_side,
                t.clearance_at_each_end,
                t.min_clearance_floor,
                t.instances,
                100.0 * t.redraw_rate,
                t.seed_clearance_min,
                t.seed_clearance_median,
                t.corridor,
                t.turning,
                t.forward_exit,
                t.reverse_exit,
                t.mean_seed_steps,
                t.mean_direction_changes,
            ));
        }
        s
    }
}
