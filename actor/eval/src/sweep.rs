//! Where each method breaks as a real robot's conditions worsen: every method on one
//! fixed slice of the benchmark under one condition at a time ([`Condition`]: sensing,
//! latency, actuators, body, timing, or the `robot` profile whole), the others as the
//! base conditions set them; instances whose seed path no longer fits a mismatched true
//! body are left out and listed apart;
//! and as clearance shrinks: every method on each tier of the sweep benchmark
//! (`deadend-world benchmark --sweep`), from easy's 13 cm per side to extreme's 2 cm.
//! Per condition a table (success with its Wilson 95 % interval, collisions, steps) and
//! a PNG ([`super::sweep_report`]), one line per method; and the value at which each
//! method's success first falls below 50 %. The default benchmark itself is never
//! changed. Sweeps run apart are merged by [`super::sweep_merge`].

use super::stats::wilson95;
use super::{Trial, run_all};
use crate::methods::Method;
use deadend_common::sim::env::EnvConfig;
use deadend_common::world::scenario::Scenario;
use deadend_common::world::verify::seed_path_fits;
use serde::{Deserialize, Serialize};

pub use super::sweep_condition::Condition;

/// One trial of the sweep: the condition, its value and the trial.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SweepTrial {
    pub condition: Condition,
    pub value: f64,
    #[serde(flatten)]
    pub trial: Trial,
}

/// One method at one value of one condition.
#[derive(Debug, Clone, Serialize)]
pub struct SweepPoint {
    pub condition: Condition,
    pub value: f64,
    pub method: String,
    pub trials: usize,
    pub successes: usize,
    pub success_rate: f64,
    /// Wilson 95 % interval of the success rate.
    pub wilson: (f64, f64),
    pub mean_collisions: f64,
    /// Mean steps of the successful trials (NaN without one).
    pub mean_steps: f64,
}

/// A method's name and how to build one instance of it per worker.
pub type MethodMaker<'a> = (&'a str, &'a (dyn Fn() -> Box<dyn Method> + Sync));

/// Instances a sweep point left out: their seed path no longer proves them escapable for
/// the true robot at this value (a body mismatch), so no method is scored on them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Uncertified {
    pub condition: Condition,
    pub value: f64,
    pub of: usize,
    pub ids: Vec<String>,
}

/// What a sweep ran, and what it left out.
#[derive(Debug, Clone, Default)]
pub struct SweepRun {
    pub trials: Vec<SweepTrial>,
    pub uncertified: Vec<Uncertified>,
}

/// Runs every method on `scenarios` at every value of every condition in `conditions`,
/// `base` otherwise, on the instances whose seed path still fits the true robot there
/// ([`seed_path_fits`]). `done` is called after each trial.
pub fn run(
    methods: &[MethodMaker<'_>],
    scenarios: &[Scenario],
    base: &EnvConfig,
    conditions: &[Condition],
    done: &(dyn Fn() + Sync),
) -> SweepRun {
    let mut out = SweepRun::default();
    for &c in conditions {
        for &v in c.values() {
            let cfg = c.apply(v, base);
            let all = c.instances(v, scenarios);
            let (at, left): (Vec<&Scenario>, Vec<&Scenario>) =
                all.iter().partition(|s| seed_path_fits(s, &cfg));
            if !left.is_empty() {
                tracing::warn!(
                    condition = c.name(),
                    value = v,
                    left_out = left.len(),
                    of = all.len(),
                    "instances no longer certified for the true robot"
                );
                out.uncertified.push(Uncertified {
                    condition: c,
                    value: v,
                    of: all.len(),
                    ids: left.iter().map(|s| s.id.clone()).collect(),
                });
            }
            let at: Vec<Scenario> = at.into_iter().cloned().collect();
            if at.is_empty() {
                continue;
            }
            for (name, make) in methods {
                let t0 = std::time::Instant::now();
                let trials = run_all(name, *make, &at, &cfg, done);
                tracing::info!(condition = c.name(), value = v, method = %name,
                    secs = t0.elapsed().as_secs_f64(), "sweep point");
                out.trials
                    .extend(trials.into_iter().map(|trial| SweepTrial {
                        condition: c,
                        value: v,
                        trial,
                    }));
            }
        }
    }
    out
}

/// The note under a sweep's tables on the instances it left out (empty without any).
pub fn uncertified_markdown(left: &[Uncertified]) -> String {
    if left.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "\n### Left out: no longer certified for the true robot\n\n| condition | value | left out |\n|---|---|---|\n",
    );
    for u in left {
        s.push_str(&format!(
            "| {} | {} | {} of {} |\n",
            u.condition.label(),
            u.condition.show(u.value),
            u.ids.len(),
            u.of
        ));
    }
    s
}

/// The points of `trials`, in the order they were run.
pub fn points(trials: &[SweepTrial]) -> Vec<SweepPoint> {
    let mut keys: Vec<(Condition, u64, String)> = Vec::new();
    for t in trials {
        let k = (t.condition, t.value.to_bits(), t.trial.method.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    keys.into_iter()
        .map(|(c, bits, m)| {
            let v = f64::from_bits(bits);
            let of: Vec<&Trial> = trials
                .iter()
                .filter(|t| t.condition == c && t.value.to_bits() == bits && t.trial.method == m)
                .map(|t| &t.trial)
                .collect();
            let n = of.len();
            let k = of.iter().filter(|t| t.success).count();
            let ok_steps: Vec<f64> = of
                .iter()
                .filter(|t| t.success)
                .map(|t| t.steps as f64)
                .collect();
            SweepPoint {
                condition: c,
                value: v,
                method: m,
                trials: n,
                successes: k,
                success_rate: k as f64 / n.max(1) as f64,
                wilson: wilson95(k as u64, n as u64),
                mean_collisions: of.iter().map(|t| t.collisions as f64).sum::<f64>()
                    / n.max(1) as f64,
                mean_steps: if ok_steps.is_empty() {
                    f64::NAN
                } else {
                    ok_steps.iter().sum::<f64>() / ok_steps.len() as f64
                },
            }
        })
        .collect()
}

pub(super) fn methods_of(points: &[SweepPoint]) -> Vec<String> {
    let mut m: Vec<String> = Vec::new();
    for p in points {
        if !m.contains(&p.method) {
            m.push(p.method.clone());
        }
    }
    m
}

/// The first value of `c` at which `method` succeeds in fewer than half its trials.
pub fn breaking_point(points: &[SweepPoint], c: Condition, method: &str) -> Option<f64> {
    points
        .iter()
        .filter(|p| p.condition == c && p.method == method)
        .find(|p| p.success_rate < 0.5)
        .map(|p| p.value)
}

/// The tables: one per condition (success % with its Wilson interval, mean collisions,
/// mean steps of the successful trials), then where each method falls below 50 %.
pub fn markdown(points: &[SweepPoint]) -> String {
    let methods = methods_of(points);
    let conditions: Vec<Condition> = Condition::ALL
        .into_iter()
        .filter(|c| points.iter().any(|p| p.condition == *c))
        .collect();
    let mut s = String::from(
        "Each cell: success % (Wilson 95 %), mean collisions, mean steps of the successful \
         trials; the other conditions at their defaults.\n",
    );
    for &c in &conditions {
        let values: Vec<f64> = c
            .values()
            .iter()
            .copied()
            .filter(|v| points.iter().any(|p| p.condition == c && p.value == *v))
            .collect();
        let mut per_point: Vec<usize> = points
            .iter()
            .filter(|p| p.condition == c)
            .map(|p| p.trials)
            .collect();
        per_point.dedup();
        let per_point: Vec<String> = per_point.iter().map(|n| n.to_string()).collect();
        s.push_str(&format!(
            "\n### {}\n\n{} instances per cell.\n\n| method |",
            c.label(),
            per_point.join(" / ")
        ));
        for v in &values {
            s.push_str(&format!(" {} |", c.show(*v)));
        }
        s.push_str("\n|---|");
        s.push_str(&"---|".repeat(values.len()));
        s.push('\n');
        for m in &methods {
            s.push_str(&format!("| {m} |"));
            for v in &values {
                match points
                    .iter()
                    .find(|p| p.condition == c && p.value == *v && &p.method == m)
                {
                    Some(p) => s.push_str(&format!(
                        " {:.1} ({:.1}–{:.1}), {:.2}, {:.1} |",
                        100.0 * p.success_rate,
                        100.0 * p.wilson.0,
                        100.0 * p.wilson.1,
                        p.mean_collisions,
                        p.mean_steps
                    )),
                    None => s.push_str(" |"),
                }
            }
            s.push('\n');
        }
    }
    s.push_str("\n### Where success first falls below 50 %\n\n| method |");
    for c in &conditions {
        s.push_str(&format!(" {} |", c.label()));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(conditions.len()));
    s.push('\n');
    for m in &methods {
        s.push_str(&format!("| {m} |"));
        for &c in &conditions {
            match breaking_point(points, c, m) {
                Some(v) => s.push_str(&format!(" {} |", c.show(v))),
                None => s.push_str(" not within the sweep |"),
            }
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(c: Condition, value: f64, method: &str, successes: usize) -> SweepPoint {
        SweepPoint {
            condition: c,
            value,
            method: method.into(),
            trials: 10,
            successes,
            success_rate: successes as f64 / 10.0,
            wilson: wilson95(successes as u64, 10),
            mean_collisions: 0.0,
            mean_steps: 20.0,
        }
    }

    #[test]
    fn the_breaking_point_is_the_first_value_below_half() {
        let c = Condition::LidarNoise;
        let pts = vec![
            point(c, 0.01, "a", 10),
            point(c, 0.02, "a", 5),
            point(c, 0.03, "a", 4),
            point(c, 0.05, "a", 9),
            point(c, 0.01, "b", 10),
            point(c, 0.05, "b", 6),
        ];
        assert_eq!(breaking_point(&pts, c, "a"), Some(0.03));
        assert_eq!(breaking_point(&pts, c, "b"), None);
        let md = markdown(&pts);
        assert!(md.contains("| a | 0.03 |"), "{md}");
        assert!(md.contains("| b | not within the sweep |"), "{md}");
        assert!(
            md.contains("| a | 100.0 (72.2–100.0), 0.00, 20.0 |"),
            "{md}"
        );
    }
}
