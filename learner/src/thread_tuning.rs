//! `threads = 0`: the learner measures its own update rate at each candidate count of
//! libtorch intra-op threads on its real updates, beside the actors and the evaluator
//! it shares the cores with, keeps the fastest, and measures again every few thousand
//! updates, since that load changes over a run.
//!
//! Why measure rather than pick by CPU: on an Intel CPU with AMX one thread ran the
//! fleet's learner at 105 updates/s and two at 83, while on an AMD EPYC (Zen 4, no AMX)
//! one ran 58 and two 97. Which wins depends on the matrix units and on how much the
//! actors want the second core, so only a measurement in place can say.
//!
//! The candidates take turns in blocks of updates (1, 2, 1, 2, …), so a drift in the
//! actors' load during the trial falls on every candidate alike; each is scored by its
//! median block. A block's time is the learner loop's wall time, the wait for samples
//! included, so a count that starves the actors of CPU is not credited with speed the
//! fleet never sees.

use std::time::Instant;

/// How the trial runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ThreadTrial {
    /// Thread counts tried, fewest first (1, then doubling up to the cores, at most 2 by
    /// default: a learner beside actors on one host has no more to give).
    pub candidates: Vec<i32>,
    /// Updates per block (100).
    pub block_updates: u64,
    /// Blocks per candidate (3).
    pub rounds: usize,
    /// Updates at the first candidate before timing starts (50): the first updates pay
    /// for allocations and a cold cache.
    pub warmup_updates: u64,
    /// A larger count must be this much faster to be chosen (0.03): more threads cost
    /// the actors CPU, so a tie goes to fewer.
    pub margin: f64,
    /// Updates the choice is kept before the next trial (3,000, about a minute at the
    /// fleet's rates; 0: never again). The load changes during a run: early checkpoints
    /// fail slowly, so the evaluator's scoring of one then takes a core for 30–85 s, and
    /// later ones take 3–7 s.
    pub retrial_every: u64,
}

impl Default for ThreadTrial {
    fn default() -> Self {
        Self {
            candidates: candidates(available_cores(), 2),
            block_updates: 100,
            rounds: 3,
            warmup_updates: 50,
            margin: 0.03,
            retrial_every: 3_000,
        }
    }
}

/// The cores this process may run on (1 if unknown).
pub fn available_cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// 1, 2, 4, … up to `min(cores, cap)`.
pub fn candidates(cores: usize, cap: usize) -> Vec<i32> {
    let top = cores.min(cap).max(1);
    std::iter::successors(Some(1usize), |n| Some(n * 2))
        .take_while(|&n| n <= top)
        .map(|n| n as i32)
        .collect()
}

/// What a trial found.
#[derive(Debug, Clone, PartialEq)]
pub struct ThreadChoice {
    pub threads: i32,
    /// Median updates per second of each candidate, in `candidates` order.
    pub rates: Vec<(i32, f64)>,
}

/// Where the tuner is.
#[derive(Debug)]
enum Phase {
    /// Untimed updates at the first candidate.
    Warmup { left: u64 },
    /// Timing blocks; block k runs candidate `k % candidates.len()`.
    Trial {
        block_seconds: Vec<f64>,
        updates_in_block: u64,
        block_start: Option<Instant>,
    },
    /// Running the last choice until the next trial.
    Hold { left: u64 },
}

/// The trials in progress: tell it each finished update, set the thread count it asks.
#[derive(Debug)]
pub struct ThreadTuner {
    trial: ThreadTrial,
    phase: Phase,
    choice: Option<ThreadChoice>,
}

impl ThreadTuner {
    pub fn new(trial: ThreadTrial) -> Self {
        assert!(
            !trial.candidates.is_empty() && trial.block_updates > 0 && trial.rounds > 0,
            "a thread trial needs candidates, blocks and rounds"
        );
        // One candidate needs no trial, ever.
        let (phase, choice) = if trial.candidates.len() == 1 {
            let c = ThreadChoice {
                threads: trial.candidates[0],
                rates: Vec::new(),
            };
            (Phase::Hold { left: u64::MAX }, Some(c))
        } else if trial.warmup_updates > 0 {
            (
                Phase::Warmup {
                    left: trial.warmup_updates,
                },
                None,
            )
        } else {
            (Self::fresh_trial(None), None)
        };
        Self {
            trial,
            phase,
            choice,
        }
    }

    fn fresh_trial(now: Option<Instant>) -> Phase {
        Phase::Trial {
            block_seconds: Vec::new(),
            updates_in_block: 0,
            block_start: now,
        }
    }

    /// The thread count the next update should run with.
    pub fn threads(&self) -> i32 {
        match (&self.phase, &self.choice) {
            (Phase::Trial { block_seconds, .. }, _) => {
                self.trial.candidates[block_seconds.len() % self.trial.candidates.len()]
            }
            (Phase::Hold { .. }, Some(c)) => c.threads,
            _ => self.trial.candidates[0],
        }
    }

    /// The latest trial's choice (none before the first trial ends).
    pub fn choice(&self) -> Option<&ThreadChoice> {
        self.choice.as_ref()
    }

    /// Whether updates are being timed now (or warming up for it).
    pub fn on_trial(&self) -> bool {
        !matches!(self.phase, Phase::Hold { .. })
    }

    /// One update finished now. Returns the choice on the update that ends a trial.
    pub fn update_done(&mut self) -> Option<&ThreadChoice> {
        self.update_done_at(Instant::now())
    }

    /// [`Self::update_done`] at a given instant (tests drive the clock).
    pub fn update_done_at(&mut self, now: Instant) -> Option<&ThreadChoice> {
        match &mut self.phase {
            Phase::Warmup { left } => {
                *left -= 1;
                if *left == 0 {
                    self.phase = Self::fresh_trial(Some(now));
                }
                None
            }
            Phase::Hold { left } => {
                *left = left.saturating_sub(1);
                if *left == 0 {
                    self.phase = Self::fresh_trial(Some(now));
                }
                None
            }
            Phase::Trial {
                block_seconds,
                updates_in_block,
                block_start,
            } => {
                let start = *block_start.get_or_insert(now);
                *updates_in_block += 1;
                if *updates_in_block < self.trial.block_updates {
                    return None;
                }
                block_seconds.push(now.saturating_duration_since(start).as_secs_f64());
                *updates_in_block = 0;
                *block_start = Some(now);
                if block_seconds.len() < self.trial.candidates.len() * self.trial.rounds {
                    return None;
                }
                let choice = decide(&self.trial, block_seconds);
                self.phase = match self.trial.retrial_every {
                    0 => Phase::Hold { left: u64::MAX },
                    n => Phase::Hold { left: n },
                };
                self.choice = Some(choice);
                self.choice.as_ref()
            }
        }
    }
}

/// The candidate with the highest median rate, unless a fewer-thread one is within
/// `margin` of it.
fn decide(trial: &ThreadTrial, block_seconds: &[f64]) -> ThreadChoice {
    let n = trial.candidates.len();
    let rates: Vec<(i32, f64)> = trial
        .candidates
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            let mut secs: Vec<f64> = block_seconds.iter().skip(i).step_by(n).copied().collect();
            secs.sort_by(f64::total_cmp);
            // A block timed at zero (a clock that did not move) must not divide by zero.
            let median = secs[secs.len() / 2].max(1e-9);
            (t, trial.block_updates as f64 / median)
        })
        .collect();
    let best = rates.iter().map(|r| r.1).fold(0.0, f64::max);
    let threads = rates
        .iter()
        .find(|r| r.1 * (1.0 + trial.margin) >= best)
        .map_or(trial.candidates[0], |r| r.0);
    ThreadChoice { threads, rates }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn trial() -> ThreadTrial {
        ThreadTrial {
            candidates: vec![1, 2],
            block_updates: 10,
            rounds: 3,
            warmup_updates: 5,
            margin: 0.03,
            retrial_every: 0,
        }
    }

    /// Drives a tuner whose updates take `secs(threads)` each; returns the choice and
    /// the thread count each update ran with.
    fn drive(trial: ThreadTrial, mut secs: impl FnMut(i32) -> f64) -> (ThreadChoice, Vec<i32>) {
        let mut t = ThreadTuner::new(trial);
        let mut now = Instant::now();
        let mut ran = Vec::new();
        for _ in 0..10_000 {
            let threads = t.threads();
            ran.push(threads);
            now += Duration::from_secs_f64(secs(threads));
            if let Some(c) = t.update_done_at(now) {
                return (c.clone(), ran);
            }
        }
        panic!("the trial never ended");
    }

    #[test]
    fn keeps_the_faster_count_and_alternates_blocks() {
        let (c, ran) = drive(trial(), |t| if t == 2 { 0.006 } else { 0.010 });
        assert_eq!(c.threads, 2);
        assert!((c.rates[0].1 - 100.0).abs() < 1e-6, "{:?}", c.rates);
        assert!((c.rates[1].1 - 1000.0 / 6.0).abs() < 1e-6, "{:?}", c.rates);
        // Warm-up at 1, then blocks of 10 taking turns: 1, 2, 1, 2, 1, 2.
        assert_eq!(ran.len(), 5 + 6 * 10);
        assert!(ran[..15].iter().all(|&t| t == 1));
        assert!(ran[15..25].iter().all(|&t| t == 2));
        assert!(ran[25..35].iter().all(|&t| t == 1));
        let (c, _) = drive(trial(), |t| if t == 2 { 0.012 } else { 0.010 });
        assert_eq!(c.threads, 1);
    }

    #[test]
    fn a_near_tie_goes_to_fewer_threads_and_a_clear_win_does_not() {
        // Two threads 2 % faster: inside the 3 % margin.
        let (c, _) = drive(trial(), |t| if t == 2 { 0.0098 } else { 0.010 });
        assert_eq!(c.threads, 1, "{:?}", c.rates);
        let (c, _) = drive(trial(), |t| if t == 2 { 0.0090 } else { 0.010 });
        assert_eq!(c.threads, 2, "{:?}", c.rates);
    }

    #[test]
    fn the_median_block_ignores_one_stall() {
        // Update 20 falls in the first two-thread block (updates 15..25) and stalls for
        // 2 s (a checkpoint, a tier switch): the median still sees two threads as faster.
        let mut i = 0;
        let (c, _) = drive(trial(), |t| {
            i += 1;
            let stall = if i == 21 { 2.0 } else { 0.0 };
            stall + if t == 2 { 0.005 } else { 0.010 }
        });
        assert_eq!(c.threads, 2, "{:?}", c.rates);
    }

    #[test]
    fn a_later_trial_follows_a_change_of_load() {
        // Two threads win while the machine is quiet; after the first trial a neighbour
        // takes a core and one thread wins: the next trial, 20 updates on, sees it.
        let mut t = ThreadTuner::new(ThreadTrial {
            retrial_every: 20,
            ..trial()
        });
        let mut now = Instant::now();
        let mut choices = Vec::new();
        for _ in 0..250 {
            let busy = !choices.is_empty();
            let secs = match (t.threads(), busy) {
                (2, false) => 0.005,
                (2, true) => 0.030,
                _ => 0.010,
            };
            now += Duration::from_secs_f64(secs);
            if let Some(c) = t.update_done_at(now) {
                choices.push(c.threads);
            }
        }
        // Warm-up 5 + trial 60, then hold 20 + trial 60 each: 3 trials in 225 updates.
        assert_eq!(choices, vec![2, 1, 1]);
    }

    #[test]
    fn one_candidate_needs_no_trial() {
        let mut t = ThreadTuner::new(ThreadTrial {
            candidates: vec![1],
            ..trial()
        });
        assert_eq!(t.choice().map(|c| c.threads), Some(1));
        for _ in 0..1_000 {
            assert!(t.update_done().is_none());
        }
        assert_eq!(t.threads(), 1);
        assert!(!t.on_trial());
    }

    #[test]
    fn candidates_double_up_to_the_cores_and_the_cap() {
        assert_eq!(candidates(1, 2), vec![1]);
        assert_eq!(candidates(2, 2), vec![1, 2]);
        assert_eq!(candidates(16, 2), vec![1, 2]);
        assert_eq!(candidates(16, 8), vec![1, 2, 4, 8]);
        assert_eq!(candidates(6, 8), vec![1, 2, 4]);
        assert_eq!(candidates(0, 8), vec![1]);
    }
}
