//! `deadend-fleet chaos-report RUN_DIR`: what a chaos run's kills cost, read from its
//! run folder: for each kind of role the kills, the seconds from a kill until that
//! process was ready again, and for the learner (and the supervisor, whose death stops
//! it) the updates each kill lost (the learner's updates in the last progress sample
//! before the kill, less the lowest in the samples after it: the checkpoint it resumed
//! from). `deploy/experiments/chaos-run.sh` logs its kill of the supervisor (kind
//! `supervisor`) into the same two files.
//!
//! ```text
//!  chaos.jsonl     t_s, role, kind       (the kills)
//!  restarts.jsonl  t_s, role, down_s     (each death seen, and how long until ready
//!                                        or, `ready: false`, until it died again)
//!  progress.jsonl  t, updates            (the samples)
//!  shard-I/ledger-I/verdict-E.json        (what each restart of a shard found of the
//!                                          transitions it had acknowledged)
//! ```

use anyhow::Context;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// One kill and what it cost.
#[derive(Debug, Clone, PartialEq)]
pub struct KillCost {
    pub t_s: f64,
    pub role: String,
    pub kind: String,
    /// Seconds from the kill until the process was ready again (none: not restarted).
    pub down_s: Option<f64>,
    /// The learner's updates lost (learner kills with samples around them).
    pub updates_lost: Option<u64>,
}

fn lines(path: &Path) -> anyhow::Result<Vec<Value>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l)
                .with_context(|| format!("{} line {}: not JSON", path.display(), i + 1))
        })
        .collect()
}

/// Every kill of the run in `run` and its cost.
pub fn kill_costs(run: &Path) -> anyhow::Result<Vec<KillCost>> {
    let chaos = run.join("chaos.jsonl");
    if !chaos.exists() {
        anyhow::bail!(
            "{} has no chaos.jsonl: not a run with --chaos",
            run.display()
        );
    }
    let kills = lines(&chaos)?;
    let mut restarts = lines(&run.join("restarts.jsonl"))?;
    let samples: Vec<(f64, u64)> = lines(&run.join("progress.jsonl"))?
        .iter()
        .map(|v| {
            (
                v["t"].as_f64().unwrap_or(0.0),
                v["updates"].as_u64().unwrap_or(0),
            )
        })
        .collect();
    let time = |v: &Value| v["t_s"].as_f64().unwrap_or(f64::INFINITY);
    let supervisor_kills: Vec<f64> = kills
        .iter()
        .filter(|k| k["kind"] == "supervisor")
        .map(time)
        .collect();
    let supervisor_restarts: Vec<(f64, f64)> = restarts
        .iter()
        .filter(|r| r["role"] == "deadend-fleet")
        .map(|r| (time(r), r["down_s"].as_f64().unwrap_or(0.0)))
        .collect();
    let supervisor_down = |at: f64| {
        supervisor_restarts
            .iter()
            .find(|(t, _)| (t - at).abs() < 0.5)
            .map(|&(_, d)| d)
    };
    let mut out = Vec::new();
    for (i, k) in kills.iter().enumerate() {
        let t = k["t_s"].as_f64().context("a kill without t_s")?;
        let role = k["role"].as_str().unwrap_or_default().to_string();
        let kind = k["kind"].as_str().unwrap_or_default().to_string();
        // Its restart: the first of that role seen after the kill (the supervisor looks
        // every 200 ms at most) and before the role's next kill or the supervisor's
        // own, each restart matched once.
        let next_kill = kills[i + 1..]
            .iter()
            .filter(|n| n["role"] == role.as_str())
            .map(time)
            .fold(f64::INFINITY, f64::min);
        // The supervisor's kill is logged at the newest progress sample's clock, up to a
        // sample interval (1 s) before it landed.
        let next_supervisor = supervisor_kills
            .iter()
            .copied()
            .filter(|&s| s >= t - 1.0 && kind != "supervisor")
            .fold(f64::INFINITY, f64::min);
        let bound = next_kill.min(next_supervisor);
        let restart = restarts
            .iter()
            .position(|r| r["role"] == role.as_str() && time(r) >= t - 0.5 && time(r) < bound);
        // Not restarted before the supervisor itself was killed: the resumed fleet
        // started it again, as it started every role.
        let down_s = match restart {
            Some(i) => {
                let r = restarts.remove(i);
                Some(time(&r) + r["down_s"].as_f64().unwrap_or(0.0) - t)
            }
            None if next_supervisor.is_finite() => {
                supervisor_down(next_supervisor).map(|d| next_supervisor - t + d)
            }
            None => None,
        };
        // The supervisor's kill stops the learner too (its last checkpoint on SIGTERM).
        // A sample of 0 updates is a scrape that found no learner, not a count.
        let updates_lost = (kind == "learner" || kind == "supervisor").then(|| {
            let before = samples.iter().rev().find(|s| s.0 <= t && s.1 > 0)?.1;
            let until = t + down_s.unwrap_or(0.0) + 5.0;
            let after = samples
                .iter()
                .filter(|s| s.0 > t && s.0 <= until && s.1 > 0)
                .map(|s| s.1)
                .min()?;
            Some(before.saturating_sub(after))
        });
        out.push(KillCost {
            t_s: t,
            role,
            kind,
            down_s,
            updates_lost: updates_lost.flatten(),
        });
    }
    Ok(out)
}

fn mean_max(xs: &[f64]) -> String {
    if xs.is_empty() {
        return "–".into();
    }
    let max = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    format!(
        "{:.1} / {:.1}",
        xs.iter().sum::<f64>() / xs.len() as f64,
        max
    )
}

/// The ledger's columns, as `deadend-replay` writes them into each verdict.
const LEDGER_COLUMNS: [&str; 7] = [
    "acked_records",
    "present",
    "evicted",
    "lost",
    "altered",
    "duplicates",
    "torn_lines",
];

/// Each shard's restarts checked against its ledger, with the verdicts' counts summed
/// (`shard-I/ledger-I/verdict-*.json`); empty where the run had no ledger.
pub fn ledger_verdicts(run: &Path) -> anyhow::Result<BTreeMap<String, (usize, [u64; 7])>> {
    let mut out = BTreeMap::new();
    let Ok(listing) = std::fs::read_dir(run) else {
        return Ok(out);
    };
    for item in listing {
        let shard_dir = item?.path();
        let Some(shard) = shard_dir
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix("shard-"))
            .map(str::to_owned)
        else {
            continue;
        };
        let Ok(verdicts) = std::fs::read_dir(shard_dir.join(format!("ledger-{shard}"))) else {
            continue;
        };
        let entry = out
            .entry(format!("shard-{shard}"))
            .or_insert((0, [0u64; 7]));
        for v in verdicts {
            let path = v?.path();
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if !(name.starts_with("verdict-") && name.ends_with(".json")) {
                continue;
            }
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            let v: Value = serde_json::from_str(&text)
                .with_context(|| format!("{}: not JSON", path.display()))?;
            entry.0 += 1;
            for (sum, key) in entry.1.iter_mut().zip(LEDGER_COLUMNS) {
                *sum += v[key]
                    .as_u64()
                    .with_context(|| format!("{}: no {key}", path.display()))?;
            }
        }
    }
    Ok(out)
}

/// The report as Markdown: a row a kind of role, then the run's totals, then the
/// ledger's verdicts where the shards kept one.
pub fn report(run: &Path) -> anyhow::Result<String> {
    let costs = kill_costs(run)?;
    let restarts = lines(&run.join("restarts.jsonl"))?.len();
    let mut by_kind: BTreeMap<&str, Vec<&KillCost>> = BTreeMap::new();
    for c in &costs {
        by_kind.entry(c.kind.as_str()).or_default().push(c);
    }
    let mut s = String::from(
        "| role | kills | restarted | seconds until ready again, mean / max | updates lost a kill, mean / max |\n|---|---|---|---|---|\n",
    );
    for (kind, cs) in &by_kind {
        let down: Vec<f64> = cs.iter().filter_map(|c| c.down_s).collect();
        let lost: Vec<f64> = cs
            .iter()
            .filter_map(|c| c.updates_lost)
            .map(|u| u as f64)
            .collect();
        s += &format!(
            "| {kind} | {} | {} | {} | {} |\n",
            cs.len(),
            down.len(),
            mean_max(&down),
            if *kind == "learner" || *kind == "supervisor" {
                mean_max(&lost)
            } else {
                "–".into()
            }
        );
    }
    let pairs = {
        let mut times: Vec<f64> = costs.iter().map(|c| c.t_s).collect();
        times.dedup();
        costs.len() - times.len()
    };
    s += &format!(
        "\n{} kills ({pairs} of them a second role at the same moment), {restarts} restarts in all.\n",
        costs.len()
    );
    let ledgers = ledger_verdicts(run)?;
    if !ledgers.is_empty() {
        s += "\n| shard | restarts checked | acknowledged, summed over the checks | present | evicted by the ring | lost | altered | held twice | torn ledger lines |\n|---|---|---|---|---|---|---|---|---|\n";
        for (shard, (checks, c)) in &ledgers {
            s += &format!(
                "| {shard} | {checks} | {} | {} | {} | {} | {} | {} | {} |\n",
                c[0], c[1], c[2], c[3], c[4], c[5], c[6]
            );
        }
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run folder with the schedule's kills (t_s, role, kind) and the supervisor's
    /// restarts (t_s, role, down_s) as the fleet writes them.
    fn run_folder(kills: &[(f64, &str, &str)], restarts: &[(f64, &str, f64)]) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let lines =
            |rows: Vec<Value>| -> String { rows.iter().map(|v| format!("{v}\n")).collect() };
        let kills = kills
            .iter()
            .map(|&(t, role, kind)| serde_json::json!({"t_s": t, "role": role, "kind": kind}))
            .collect();
        let restarts = restarts
            .iter()
            .map(|&(t, role, down)| serde_json::json!({"t_s": t, "role": role, "down_s": down}))
            .collect();
        std::fs::write(dir.path().join("chaos.jsonl"), lines(kills)).unwrap();
        std::fs::write(dir.path().join("restarts.jsonl"), lines(restarts)).unwrap();
        dir
    }

    #[test]
    fn kills_are_matched_to_their_restarts_and_learner_kills_count_lost_updates() {
        let dir = run_folder(
            &[
                (10.0, "actor-0", "actor"),
                (20.0, "learner", "learner"),
                (20.0, "shard-0", "shard"),
                (40.0, "actor-0", "actor"),
            ],
            &[
                (10.1, "actor-0", 0.9),
                (20.1, "learner", 2.9),
                (20.2, "shard-0", 0.3),
                (40.2, "actor-0", 1.8),
            ],
        );
        let run = dir.path();
        let progress: String = [
            (19.0, 500),
            (19.5, 520),
            (20.1, 0), // the learner's scrape failed while it was down
            (21.0, 520),
            (23.5, 400),
            (26.0, 450),
        ]
        .iter()
        .map(|(t, u)| format!("{{\"t\":{t},\"updates\":{u}}}\n"))
        .collect();
        std::fs::write(run.join("progress.jsonl"), progress).unwrap();
        let c = kill_costs(run).unwrap();
        assert_eq!(c.len(), 4);
        assert!((c[0].down_s.unwrap() - 1.0).abs() < 1e-9);
        assert!((c[1].down_s.unwrap() - 3.0).abs() < 1e-9);
        // 520 before the kill, 400 at the lowest after: the resumed checkpoint's.
        assert_eq!(c[1].updates_lost, Some(120));
        assert_eq!(c[2].updates_lost, None);
        assert!(
            (c[3].down_s.unwrap() - 2.0).abs() < 1e-9,
            "the second actor kill its own restart"
        );
        let r = report(run).unwrap();
        assert!(r.contains("| actor | 2 | 2 | 1.5 / 2.0 | – |"), "{r}");
        assert!(
            r.contains("| learner | 1 | 1 | 3.0 / 3.0 | 120.0 / 120.0 |"),
            "{r}"
        );
        assert!(r.contains("4 kills (1 of them a second role"), "{r}");
        assert!(!r.contains("restarts checked"), "no ledger, no table: {r}");
        // Two checks of shard 0 (the counts of `deadend-replay`'s verdicts) sum up.
        let ledger = run.join("shard-0").join("ledger-0");
        std::fs::create_dir_all(&ledger).unwrap();
        for (epoch, present, lost) in [(5, 100, 0), (9, 300, 2)] {
            std::fs::write(
                ledger.join(format!("verdict-{epoch}.json")),
                format!("{{\"epoch\":{epoch},\"acked_records\":{},\"present\":{present},\"evicted\":0,\"lost\":{lost},\"altered\":0,\"duplicates\":0,\"torn_lines\":1}}", present + lost),
            )
            .unwrap();
        }
        std::fs::write(ledger.join("epoch-5.log"), "not a verdict").unwrap();
        let r = report(run).unwrap();
        assert!(
            r.contains("| shard-0 | 2 | 402 | 400 | 0 | 2 | 0 | 0 | 2 |"),
            "{r}"
        );
        // A folder of no chaos run, and a damaged line, are refused by name.
        let empty = tempfile::tempdir().unwrap();
        assert!(
            report(empty.path())
                .unwrap_err()
                .to_string()
                .contains("no chaos.jsonl")
        );
        std::fs::write(run.join("restarts.jsonl"), "{not json\n").unwrap();
        let e = format!("{:#}", report(run).unwrap_err());
        assert!(e.contains("restarts.jsonl line 1"), "{e}");
    }

    #[test]
    fn a_kill_just_before_the_supervisors_own_counts_the_resumed_fleets_start() {
        let dir = run_folder(
            &[
                (50.0, "evaluator", "evaluator"),
                (50.5, "deadend-fleet", "supervisor"),
                (100.0, "evaluator", "evaluator"),
            ],
            &[(100.2, "evaluator", 19.8), (50.5, "deadend-fleet", 30.0)],
        );
        let run = dir.path();
        std::fs::write(run.join("progress.jsonl"), "").unwrap();
        let c = kill_costs(run).unwrap();
        let down: Vec<f64> = c.iter().map(|k| k.down_s.unwrap()).collect();
        // The first evaluator kill: back with the resumed fleet, 0.5 + 30 s later; the
        // later restart belongs to the later kill.
        assert!((down[0] - 30.5).abs() < 1e-9, "{down:?}");
        assert!((down[1] - 30.0).abs() < 1e-9, "{down:?}");
        assert!((down[2] - 20.0).abs() < 1e-9, "{down:?}");
    }
}
