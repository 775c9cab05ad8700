//! Which stored transitions a learner gets: uniformly (the paper's) or by priority
//! (Schaul et al. 2016): P(i) = p_i^α / Σ_k p_k^α, importance weight
//! w_i = (N·P(i))^−β / max_j w_j. New items enter at the largest priority seen.

use crate::ring::ReplayRing;
use crate::sum_tree::SumTree;
use rand::Rng;

pub use deadend_common::config::replay::SamplerConfig;

/// One sampled transition's bookkeeping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampledItem {
    pub slot: usize,
    /// Insert key, echoed back with priority updates.
    pub key: u64,
    /// Probability it had of being drawn.
    pub probability: f64,
    /// Importance-sampling weight (1 for uniform).
    pub weight: f32,
}

#[derive(Debug, Clone)]
pub enum Sampler {
    Uniform,
    Prioritized {
        alpha: f64,
        beta: f64,
        epsilon: f64,
        tree: SumTree,
        max_priority: f64,
    },
}

impl Sampler {
    /// Whether items are drawn by priority (and priority updates are wanted).
    pub fn is_prioritized(&self) -> bool {
        matches!(self, Sampler::Prioritized { .. })
    }

    /// Prioritized replay's β; 0 for uniform sampling.
    pub fn beta(&self) -> f64 {
        match self {
            Sampler::Uniform => 0.0,
            Sampler::Prioritized { beta, .. } => *beta,
        }
    }

    pub fn new(cfg: SamplerConfig, capacity: usize) -> Self {
        match cfg {
            SamplerConfig::Uniform => Sampler::Uniform,
            SamplerConfig::Prioritized {
                alpha,
                beta,
                epsilon,
            } => Sampler::Prioritized {
                alpha,
                beta,
                epsilon,
                tree: SumTree::new(capacity),
                max_priority: 1.0,
            },
        }
    }

    /// Registers a newly written slot.
    pub fn on_insert(&mut self, slot: usize) {
        if let Sampler::Prioritized {
            tree,
            max_priority,
            alpha,
            ..
        } = self
        {
            tree.set(slot, max_priority.powf(*alpha));
        }
    }

    /// Draws `n` items (with replacement) from a non-empty ring.
    pub fn sample<R: Rng>(
        &self,
        ring: &ReplayRing,
        n: usize,
        rng: &mut R,
        out: &mut Vec<SampledItem>,
    ) {
        out.clear();
        let len = ring.len();
        assert!(len > 0, "sampling an empty ring");
        match self {
            Sampler::Uniform => {
                let p = 1.0 / len as f64;
                for _ in 0..n {
                    let slot = rng.random_range(0..len);
                    out.push(SampledItem {
                        slot,
                        key: ring.key(slot),
                        probability: p,
                        weight: 1.0,
                    });
                }
            }
            Sampler::Prioritized { beta, tree, .. } => {
                let total = tree.total();
                // w_i = (N·P(i))^−β / max_j w_j, and max_j w_j belongs to the least likely
                // item, so w_i = (p_i / p_min)^−β.
                let p_min = tree.min();
                let mut masses: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..total)).collect();
                let (mut nodes, mut slots) = (Vec::with_capacity(n), Vec::with_capacity(n));
                tree.find_batch(&mut masses, &mut nodes, &mut slots);
                for slot in slots {
                    let slot = slot.min(len - 1);
                    let p = tree.get(slot);
                    out.push(SampledItem {
                        slot,
                        key: ring.key(slot),
                        probability: p / total,
                        weight: (p / p_min).powf(-beta) as f32,
                    });
                }
            }
        }
    }

    /// Sets priorities |δ| + ε for items still stored (stale keys are ignored);
    /// returns how many were applied.
    pub fn update(&mut self, ring: &ReplayRing, updates: &[(u64, f64)]) -> usize {
        let Sampler::Prioritized {
            alpha,
            epsilon,
            tree,
            max_priority,
            ..
        } = self
        else {
            return 0;
        };
        let mut applied = 0;
        for &(key, td) in updates {
            if !td.is_finite() {
                continue;
            }
            if let Some(slot) = ring.slot_of(key) {
                let p = td.abs() + *epsilon;
                *max_priority = max_priority.max(p);
                tree.set(slot, p.powf(*alpha));
                applied += 1;
            }
        }
        applied
    }

    /// Priorities of slots `0..len` (already raised to α), for checkpoints.
    pub(crate) fn priorities(&self, len: usize) -> Option<(Vec<f64>, f64)> {
        match self {
            Sampler::Uniform => None,
            Sampler::Prioritized {
                tree, max_priority, ..
            } => Some(((0..len).map(|i| tree.get(i)).collect(), *max_priority)),
        }
    }

    pub(crate) fn restore_priorities(&mut self, pri: &[f64], max: f64) {
        if let Sampler::Prioritized {
            tree, max_priority, ..
        } = self
        {
            for (i, &p) in pri.iter().enumerate() {
                tree.set(i, p);
            }
            *max_priority = max;
        }
    }
}
