//! Sweeps merged: one method run again alone replaces its points in an earlier sweep, and
//! a second policy's sweep sits beside the planners' under a name of its own
//! (`deadend-eval merge PATH[@FROM=TO,...] ...`).

use super::sweep::{Condition, SweepTrial, points};
use anyhow::Context;
use std::path::Path;

/// `deadend-eval merge`: reads each sweep (`PATH[@FROM=TO,...]`), renames its methods,
/// merges them in order and writes the result into `out`.
pub fn run(args: &[String], out: &Path) -> anyhow::Result<()> {
    let mut sweeps = Vec::new();
    for arg in args {
        let (path, renames) = match arg.rsplit_once('@') {
            Some((p, r)) if r.contains('=') => (p, r),
            _ => (arg.as_str(), ""),
        };
        let mut trials = read(Path::new(path))?;
        for pair in renames.split(',').filter(|p| !p.is_empty()) {
            let (from, to) = pair
                .split_once('=')
                .filter(|(f, t)| !f.is_empty() && !t.is_empty())
                .with_context(|| format!("{arg:?}: rename {pair:?} is not FROM=TO"))?;
            let mut hit = false;
            for t in trials.iter_mut().filter(|t| t.trial.method == from) {
                t.trial.method = to.to_string();
                hit = true;
            }
            anyhow::ensure!(hit, "{arg:?}: no method {from:?} in {path}");
        }
        tracing::info!(path, trials = trials.len(), "sweep read");
        sweeps.push(trials);
    }
    let trials = merge(sweeps);
    for (c, v, m) in unmatched_instances(&trials) {
        tracing::warn!(condition = c.name(), value = v, method = %m,
            "this point's instances differ from the first method's at the same point");
    }
    let mut md = super::sweep_report::write(&trials, out)?;
    md.push_str(&format!(
        "\nMerged from {} sweeps: {}.\n",
        args.len(),
        args.join(", ")
    ));
    std::fs::write(out.join("sweep.md"), &md)?;
    println!("{md}");
    Ok(())
}

/// Reads a sweep's trials back: its `sweep-trials.json`, or the folder holding one.
pub fn read(path: &Path) -> anyhow::Result<Vec<SweepTrial>> {
    let file = if path.is_dir() {
        path.join("sweep-trials.json")
    } else {
        path.to_path_buf()
    };
    let text = std::fs::read_to_string(&file)
        .with_context(|| format!("cannot read {}", file.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{} is not a sweep's sweep-trials.json", file.display()))
}

/// Merges sweeps in order: a later sweep's point (condition, value, method) replaces
/// an earlier sweep's same point where it stood, and new points follow; so one method
/// can be run again without running the others.
pub fn merge(sweeps: Vec<Vec<SweepTrial>>) -> Vec<SweepTrial> {
    type Key = (Condition, u64, String);
    let key = |t: &SweepTrial| (t.condition, t.value.to_bits(), t.trial.method.clone());
    let mut groups: Vec<(Key, Vec<SweepTrial>)> = Vec::new();
    for sweep in sweeps {
        let mut fresh: Vec<(Key, Vec<SweepTrial>)> = Vec::new();
        for t in sweep {
            let k = key(&t);
            match fresh.iter_mut().find(|(g, _)| *g == k) {
                Some((_, v)) => v.push(t),
                None => fresh.push((k, vec![t])),
            }
        }
        for (k, v) in fresh {
            match groups.iter_mut().find(|(g, _)| *g == k) {
                Some((_, old)) => *old = v,
                None => groups.push((k, v)),
            }
        }
    }
    groups.into_iter().flat_map(|(_, v)| v).collect()
}

/// The points (condition, value, method) whose instances are not those of the
/// point's first method: a merged sweep whose methods did not all run the same slice.
pub fn unmatched_instances(trials: &[SweepTrial]) -> Vec<(Condition, f64, String)> {
    let mut first: Vec<((Condition, u64), String, Vec<&str>)> = Vec::new();
    let mut out = Vec::new();
    for p in points(trials) {
        let mut ids: Vec<&str> = trials
            .iter()
            .filter(|t| {
                t.condition == p.condition
                    && t.value.to_bits() == p.value.to_bits()
                    && t.trial.method == p.method
            })
            .map(|t| t.trial.scenario.as_str())
            .collect();
        ids.sort_unstable();
        let at = (p.condition, p.value.to_bits());
        match first.iter().find(|(k, _, _)| *k == at) {
            Some((_, _, base)) if *base != ids => out.push((p.condition, p.value, p.method)),
            Some(_) => {}
            None => first.push((at, p.method, ids)),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Trial;
    use crate::sweep_report::write;

    fn trial(c: Condition, value: f64, method: &str, scenario: &str, success: bool) -> SweepTrial {
        SweepTrial {
            condition: c,
            value,
            trial: Trial {
                method: method.into(),
                scenario: scenario.into(),
                generation: 0,
                tier: "easy".into(),
                realization: "wall".into(),
                style: "corridor".into(),
                exit: "forward".into(),
                success,
                crashed: false,
                truncated: !success,
                steps: 20,
                collisions: 0,
                episode_return: 1.0,
                planning_ms_mean: f64::NAN,
                planning_ms_max: 0.5,
            },
        }
    }

    /// A later sweep's point replaces the earlier one's where it stood (so the table
    /// keeps its row order), a new point follows, and the rest is kept.
    #[test]
    fn a_merged_sweep_replaces_points_in_place() {
        let c = Condition::BeamDropout;
        let first = vec![
            trial(c, 0.0, "a", "s0", true),
            trial(c, 0.0, "a", "s1", true),
            trial(c, 0.0, "b", "s0", false),
            trial(c, 0.0, "b", "s1", false),
            trial(c, 0.0, "z", "s0", true),
            trial(c, 0.0, "z", "s1", true),
        ];
        let second = vec![
            trial(c, 0.0, "b", "s0", true),
            trial(c, 0.0, "b", "s1", true),
            trial(c, 0.05, "b", "s0", true),
            trial(c, 0.0, "c", "s0", true),
        ];
        let merged = merge(vec![first, second]);
        let pts = points(&merged);
        let got: Vec<(f64, &str, usize, usize)> = pts
            .iter()
            .map(|p| (p.value, p.method.as_str(), p.trials, p.successes))
            .collect();
        assert_eq!(
            got,
            vec![
                (0.0, "a", 2, 2),
                (0.0, "b", 2, 2),
                (0.0, "z", 2, 2),
                (0.05, "b", 1, 1),
                (0.0, "c", 1, 1)
            ]
        );
        // "c" ran one of the two instances the others ran at 0 %.
        let odd = unmatched_instances(&merged);
        assert_eq!(odd.len(), 1, "{odd:?}");
        assert_eq!(odd[0].2, "c");
    }

    /// What `write` stores, `read` gives back, NaN planning times included.
    #[test]
    fn a_written_sweep_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let c = Condition::ActuationDelay;
        let trials = vec![
            trial(c, 1.0, "a", "s0", true),
            trial(c, 1.0, "a", "s1", false),
        ];
        write(&trials, dir.path()).unwrap();
        let back = read(dir.path()).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].trial.scenario, "s1");
        assert!(back[0].trial.planning_ms_mean.is_nan());
        assert_eq!(back[0].condition, c);
        let err = read(&dir.path().join("sweep.md")).unwrap_err();
        assert!(format!("{err:#}").contains("sweep-trials.json"), "{err:#}");
    }
}
