//! Where each method breaks as a real robot's conditions worsen: every method on one
//! fixed slice of the benchmark under one condition at a time (LiDAR noise, beam
//! dropout, odometry drift, actuation delay), the others at the simulator's defaults;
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
use deadend_common::world::scenario::{Scenario, Tier};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// A condition of the sweep and the values it takes (issue 13's grid).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Condition {
    /// LiDAR range noise σ, m: 0.01 (the simulator's), 0.02, 0.03, 0.05.
    LidarNoise,
    /// Probability that a beam returns nothing: 0, 5, 20 %.
    BeamDropout,
    /// Odometry error per metre travelled: 0, 1, 3 %.
    OdometryDrift,
    /// Control periods between a command and its effect: 0, 1, 2, 3.
    ActuationDelay,
    /// Room around the robot per side, m, one value per tier (easy 0.13, medium 0.105,
    /// hard 0.08, tight 0.04, extreme 0.02): each value runs that tier's instances.
    Clearance,
}

/// Clearance per side of each tier in [`Tier::ALL`] with the generator's defaults
/// (a test holds it to `GeneratorConfig::tier_clearance`).
const TIER_CLEARANCE: [f64; 5] = [0.13, 0.105, 0.08, 0.04, 0.02];

/// The tier whose clearance per side is `v`.
fn tier_at(v: f64) -> Option<Tier> {
    let k = TIER_CLEARANCE.iter().position(|c| *c == v)?;
    Some(Tier::ALL[k])
}

impl Condition {
    pub const ALL: [Condition; 5] = [
        Condition::LidarNoise,
        Condition::BeamDropout,
        Condition::OdometryDrift,
        Condition::ActuationDelay,
        Condition::Clearance,
    ];
    /// A real robot's conditions: what `deadend-eval sweep` runs when it names none.
    pub const ROBOT: [Condition; 4] = [
        Condition::LidarNoise,
        Condition::BeamDropout,
        Condition::OdometryDrift,
        Condition::ActuationDelay,
    ];

    /// The values swept, in the condition's own unit (the first is the default).
    pub fn values(self) -> &'static [f64] {
        match self {
            Condition::LidarNoise => &[0.01, 0.02, 0.03, 0.05],
            Condition::BeamDropout => &[0.0, 0.05, 0.20],
            Condition::OdometryDrift => &[0.0, 0.01, 0.03],
            Condition::ActuationDelay => &[0.0, 1.0, 2.0, 3.0],
            Condition::Clearance => &TIER_CLEARANCE,
        }
    }

    /// The instances a value runs on: a tier's for clearance, all of them otherwise
    /// (borrowed: the robot conditions copy nothing).
    pub fn instances(self, v: f64, scenarios: &[Scenario]) -> Cow<'_, [Scenario]> {
        match self {
            Condition::Clearance => {
                let tier = tier_at(v);
                Cow::Owned(
                    scenarios
                        .iter()
                        .filter(|s| Some(s.tier) == tier)
                        .cloned()
                        .collect(),
                )
            }
            _ => Cow::Borrowed(scenarios),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Condition::LidarNoise => "lidar-noise",
            Condition::BeamDropout => "beam-dropout",
            Condition::OdometryDrift => "odometry-drift",
            Condition::ActuationDelay => "actuation-delay",
            Condition::Clearance => "clearance",
        }
    }

    /// The axis label of the plots and tables.
    pub fn label(self) -> &'static str {
        match self {
            Condition::LidarNoise => "LiDAR noise σ, m",
            Condition::BeamDropout => "beam dropout, %",
            Condition::OdometryDrift => "odometry drift, % of distance",
            Condition::ActuationDelay => "actuation delay, control steps",
            Condition::Clearance => "clearance per side, m (tier)",
        }
    }

    /// A value as the label's unit shows it.
    pub fn show(self, v: f64) -> String {
        match self {
            Condition::LidarNoise => format!("{v:.2}"),
            Condition::BeamDropout | Condition::OdometryDrift => format!("{:.0}", 100.0 * v),
            Condition::ActuationDelay => format!("{v:.0}"),
            Condition::Clearance => {
                format!("{v:.3} ({})", tier_at(v).map_or("?", Tier::name))
            }
        }
    }

    /// `base` with this condition set to `v` (the others as they are).
    pub fn apply(self, v: f64, base: &EnvConfig) -> EnvConfig {
        let mut cfg = *base;
        match self {
            Condition::LidarNoise => cfg.lidar.noise_std = v,
            Condition::BeamDropout => cfg.conditions.beam_dropout = v,
            Condition::OdometryDrift => cfg.conditions.odometry_drift = v,
            Condition::ActuationDelay => cfg.conditions.actuation_delay = v as u32,
            // The instances change, not the environment.
            Condition::Clearance => {}
        }
        cfg
    }
}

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

/// Runs every method on `scenarios` at every value of every condition in `conditions`,
/// `base` otherwise. `done` is called after each trial.
pub fn run(
    methods: &[MethodMaker<'_>],
    scenarios: &[Scenario],
    base: &EnvConfig,
    conditions: &[Condition],
    done: &(dyn Fn() + Sync),
) -> Vec<SweepTrial> {
    let mut out = Vec::new();
    for &c in conditions {
        for &v in c.values() {
            let cfg = c.apply(v, base);
            let at = c.instances(v, scenarios);
            if at.is_empty() {
                continue;
            }
            for (name, make) in methods {
                let t0 = std::time::Instant::now();
                let trials = run_all(name, *make, &at, &cfg, done);
                tracing::info!(condition = c.name(), value = v, method = %name,
                    secs = t0.elapsed().as_secs_f64(), "sweep point");
                out.extend(trials.into_iter().map(|trial| SweepTrial {
                    condition: c,
                    value: v,
                    trial,
                }));
            }
        }
    }
    out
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
    use deadend_common::world::generator::GeneratorConfig;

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
    fn clearance_values_are_the_tiers_and_pick_their_instances() {
        let cfg = GeneratorConfig::default();
        for (k, tier) in Tier::ALL.into_iter().enumerate() {
            let (side, _) = cfg.tier_clearance(tier);
            assert!((side - TIER_CLEARANCE[k]).abs() < 1e-9, "{tier:?}: {side}");
        }
        let specs = deadend_common::world::generator::benchmark_specs(1, 0);
        let scenarios =
            deadend_common::world::generator::generate_all(&[specs[0], specs[120]], &cfg).unwrap();
        let hard = Condition::Clearance.instances(0.08, &scenarios);
        assert!(!hard.is_empty() && hard.iter().all(|s| s.tier == Tier::Hard));
        assert!(Condition::Clearance.instances(0.02, &scenarios).is_empty());
        assert_eq!(
            Condition::LidarNoise.instances(0.02, &scenarios).len(),
            scenarios.len()
        );
        assert_eq!(Condition::Clearance.show(0.04), "0.040 (tight)");
    }

    #[test]
    fn each_condition_sets_only_its_own_field() {
        let base = EnvConfig::default();
        for c in Condition::ROBOT {
            let v = *c.values().last().unwrap();
            let cfg = c.apply(v, &base);
            let changed = [
                cfg.lidar.noise_std != base.lidar.noise_std,
                cfg.conditions.beam_dropout != base.conditions.beam_dropout,
                cfg.conditions.odometry_drift != base.conditions.odometry_drift,
                cfg.conditions.actuation_delay != base.conditions.actuation_delay,
            ];
            assert_eq!(changed.iter().filter(|x| **x).count(), 1, "{c:?}");
            // The first value of each is the simulator's default.
            let first = c.apply(c.values()[0], &base);
            assert_eq!(first.lidar.noise_std, base.lidar.noise_std, "{c:?}");
            assert_eq!(first.conditions, base.conditions, "{c:?}");
            cfg.conditions.validate().unwrap();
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
