//! The benchmark's tables: the paper's columns (success %, steps of successful
//! episodes, collisions of all episodes), each mean ± std (CI95) over the generations,
//! the Wilson interval of the success rate over all trials, mean planning time per step,
//! and success breakdowns by tier, realization, style and exit direction.

use super::Trial;
use super::stats::{Summary, format, summarize, wilson95};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write;

/// The paper's Table 1 (docs/paper.md): method, success %, steps, collisions.
pub const PAPER_TABLE: [(&str, &str, &str, &str); 4] = [
    (
        "DRL (SAC)",
        "71.85 ± 5.68 (3.71)",
        "67.9 ± 16.50 (14.46)",
        "5.14 ± 3.00 (2.63)",
    ),
    (
        "Hybrid A*",
        "7.20 ± 0.76 (0.67)",
        "24.50 ± 10.18 (8.93)",
        "1.30 ± 0.60 (0.53)",
    ),
    (
        "ROS2 TEB",
        "37.33 ± 0.08 (0.07)",
        "320.58 ± 45.97 (63.82)",
        "8.22 ± 6.88 (1.01)",
    ),
    (
        "FTG",
        "25.73 ± 2.94 (2.88)",
        "99.60 ± 31.90 (31.20)",
        "12.03 ± 0.98 (0.96)",
    ),
];

/// One method's line of the main table.
#[derive(Debug, Clone, Serialize)]
pub struct MethodRow {
    pub method: String,
    pub trials: usize,
    pub successes: usize,
    /// Per-generation success %, summarised over generations.
    pub success_pct: Option<Summary>,
    /// Per-generation mean steps of the successful episodes.
    pub steps: Option<Summary>,
    /// Per-generation mean collisions of all episodes.
    pub collisions: Option<Summary>,
    /// Wilson 95 % interval of the success rate over all trials, %.
    pub success_wilson_pct: (f64, f64),
    pub planning_ms_mean: f64,
}

fn methods_in_order(trials: &[Trial]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for t in trials {
        if !out.contains(&t.method) {
            out.push(t.method.clone());
        }
    }
    out
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 { f64::NAN } else { s / n as f64 }
}

/// The main-table line of every method, in the order the methods first appear.
pub fn method_rows(trials: &[Trial]) -> Vec<MethodRow> {
    methods_in_order(trials)
        .into_iter()
        .map(|m| {
            let mine: Vec<&Trial> = trials.iter().filter(|t| t.method == m).collect();
            let mut by_gen: BTreeMap<u32, Vec<&Trial>> = BTreeMap::new();
            for t in &mine {
                by_gen.entry(t.generation).or_default().push(t);
            }
            let per_gen = |f: &dyn Fn(&[&Trial]) -> f64| -> Vec<f64> {
                by_gen.values().map(|g| f(g)).collect()
            };
            let successes = mine.iter().filter(|t| t.success).count();
            let (lo, hi) = wilson95(successes as u64, mine.len() as u64);
            MethodRow {
                trials: mine.len(),
                successes,
                success_pct: summarize(&per_gen(&|g| {
                    100.0 * g.iter().filter(|t| t.success).count() as f64 / g.len() as f64
                })),
                steps: summarize(&per_gen(&|g| {
                    mean(g.iter().filter(|t| t.success).map(|t| t.steps as f64))
                })),
                collisions: summarize(&per_gen(&|g| mean(g.iter().map(|t| t.collisions as f64)))),
                success_wilson_pct: (100.0 * lo, 100.0 * hi),
                planning_ms_mean: mean(mine.iter().map(|t| t.planning_ms_mean)),
                method: m,
            }
        })
        .collect()
}

/// The Markdown report: the main table (with the paper's beside it when asked) and the
/// breakdowns.
pub fn markdown(trials: &[Trial], compare_paper: bool) -> String {
    let rows = method_rows(trials);
    let gens: std::collections::BTreeSet<u32> = trials.iter().map(|t| t.generation).collect();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Each figure: mean ± std (CI95, Student t) over {} generation(s); success interval: Wilson 95 % over all trials.\n",
        gens.len()
    );
    out.push_str("| method | trials | success % | success % (Wilson 95 %) | steps (successful) | collisions (all) | planning ms/step |\n");
    out.push_str("|---|---|---|---|---|---|---|\n");
    for r in &rows {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {:.1}–{:.1} | {} | {} | {:.3} |",
            r.method,
            r.trials,
            format(r.success_pct, 2),
            r.success_wilson_pct.0,
            r.success_wilson_pct.1,
            format(r.steps, 1),
            format(r.collisions, 2),
            r.planning_ms_mean
        );
    }
    if compare_paper {
        out.push_str("\nThe paper's Table 1 (Gazebo, its own instances):\n\n");
        out.push_str("| method | success % | steps | collisions |\n|---|---|---|---|\n");
        for (m, s, st, c) in PAPER_TABLE {
            let _ = writeln!(out, "| {m} | {s} | {st} | {c} |");
        }
    }
    type Key = fn(&Trial) -> &str;
    let slices: [(&str, Key); 4] = [
        ("tier", |t| &t.tier),
        ("realization", |t| &t.realization),
        ("style", |t| &t.style),
        ("exit direction", |t| &t.exit),
    ];
    let methods = methods_in_order(trials);
    for (title, key) in slices {
        let mut values: Vec<&str> = trials.iter().map(key).collect();
        values.sort();
        values.dedup();
        let _ = writeln!(out, "\nSuccess % by {title} (successes / trials):\n");
        let _ = writeln!(out, "| {title} | {} |", methods.join(" | "));
        let _ = writeln!(out, "|---|{}", "---|".repeat(methods.len()));
        for v in values {
            let cells: Vec<String> = methods
                .iter()
                .map(|m| {
                    let slice: Vec<&Trial> = trials
                        .iter()
                        .filter(|t| &t.method == m && key(t) == v)
                        .collect();
                    let k = slice.iter().filter(|t| t.success).count();
                    if slice.is_empty() {
                        "–".into()
                    } else {
                        format!(
                            "{:.1} ({k}/{})",
                            100.0 * k as f64 / slice.len() as f64,
                            slice.len()
                        )
                    }
                })
                .collect();
            let _ = writeln!(out, "| {v} | {} |", cells.join(" | "));
        }
    }
    out
}

/// One CSV row per trial.
pub fn csv(trials: &[Trial]) -> String {
    let mut out = String::from(
        "method,scenario,generation,tier,realization,style,exit,success,crashed,truncated,steps,collisions,return,planning_ms_mean,planning_ms_max\n",
    );
    for t in trials {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{:.3},{:.4},{:.4}",
            t.method,
            t.scenario,
            t.generation,
            t.tier,
            t.realization,
            t.style,
            t.exit,
            t.success as u8,
            t.crashed as u8,
            t.truncated as u8,
            t.steps,
            t.collisions,
            t.episode_return,
            t.planning_ms_mean,
            t.planning_ms_max
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(method: &str, generation: u32, success: bool, steps: u32, collisions: u32) -> Trial {
        Trial {
            method: method.into(),
            scenario: format!("s{generation}"),
            generation,
            tier: if steps > 50 { "hard" } else { "easy" }.into(),
            realization: "wall".into(),
            style: "corridor".into(),
            exit: "forward".into(),
            success,
            crashed: !success,
            truncated: false,
            steps,
            collisions,
            episode_return: 0.0,
            planning_ms_mean: 0.5,
            planning_ms_max: 1.0,
        }
    }

    #[test]
    fn rows_summarise_per_generation_then_across() {
        // Generation 0: 1 of 2 succeeds in 40 steps; generation 1: 2 of 2 in 20 and 60.
        let trials = vec![
            trial("ftg", 0, true, 40, 0),
            trial("ftg", 0, false, 500, 4),
            trial("ftg", 1, true, 20, 1),
            trial("ftg", 1, true, 60, 1),
        ];
        let r = &method_rows(&trials)[0];
        assert_eq!((r.trials, r.successes), (4, 3));
        let s = r.success_pct.unwrap();
        // 50 % and 100 %: mean 75, s = 35.355339, CI95 = 12.706 · 35.355339/√2 = 317.65.
        assert!((s.mean - 75.0).abs() < 1e-9 && (s.std - 35.355_339).abs() < 1e-5);
        assert!((s.ci95 - 317.649).abs() < 1e-2, "{s:?}");
        // Steps of successes: 40 and mean(20, 60) = 40 → 40 ± 0.
        let st = r.steps.unwrap();
        assert_eq!((st.mean, st.std), (40.0, 0.0));
        // Collisions of all episodes: 2 and 1 → 1.5.
        assert!((r.collisions.unwrap().mean - 1.5).abs() < 1e-12);
        let md = markdown(&trials, true);
        assert!(md.contains("| ftg | 4 | 75.00 ± 35.36 (317.65) |"), "{md}");
        assert!(md.contains("| hard | 50.0 (1/2) |"), "{md}");
        assert!(md.contains("| easy | 100.0 (2/2) |"), "{md}");
        assert!(md.contains("DRL (SAC)"));
        assert_eq!(csv(&trials).lines().count(), 5);
    }
}
