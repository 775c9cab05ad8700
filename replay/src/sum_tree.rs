//! A sum tree (and a parallel min tree) over priorities: O(log n) update, prefix-sum
//! search and minimum, as prioritized experience replay needs.

#[derive(Debug, Clone)]
pub struct SumTree {
    leaves: usize,
    sum: Vec<f64>,
    min: Vec<f64>,
}

impl SumTree {
    pub fn new(capacity: usize) -> Self {
        let leaves = capacity.next_power_of_two().max(1);
        Self {
            leaves,
            sum: vec![0.0; 2 * leaves],
            min: vec![f64::INFINITY; 2 * leaves],
        }
    }

    /// Sets leaf `i` to priority `p` (≥ 0).
    pub fn set(&mut self, i: usize, p: f64) {
        debug_assert!(p >= 0.0 && p.is_finite());
        let mut n = i + self.leaves;
        self.sum[n] = p;
        self.min[n] = p;
        while n > 1 {
            n /= 2;
            self.sum[n] = self.sum[2 * n] + self.sum[2 * n + 1];
            self.min[n] = self.min[2 * n].min(self.min[2 * n + 1]);
        }
    }

    pub fn get(&self, i: usize) -> f64 {
        self.sum[i + self.leaves]
    }

    pub fn total(&self) -> f64 {
        self.sum[1]
    }

    /// Smallest priority among set leaves (∞ when none is set).
    pub fn min(&self) -> f64 {
        self.min[1]
    }

    /// The leaf whose cumulative interval holds `mass` ∈ [0, total).
    pub fn find(&self, mut mass: f64) -> usize {
        let mut n = 1;
        while n < self.leaves {
            let left = self.sum[2 * n];
            if mass < left || self.sum[2 * n + 1] == 0.0 {
                n *= 2;
            } else {
                mass -= left;
                n = 2 * n + 1;
            }
        }
        n - self.leaves
    }
}

impl SumTree {
    /// [`find`](Self::find) for many masses at once, walking the tree level by level
    /// across all queries so that their cache misses overlap instead of queueing.
    /// `nodes` is scratch space; on return `out[i]` is the leaf for `masses[i]`.
    pub fn find_batch(&self, masses: &mut [f64], nodes: &mut Vec<usize>, out: &mut Vec<usize>) {
        nodes.clear();
        nodes.resize(masses.len(), 1);
        let mut width = 1;
        while width < self.leaves {
            for (n, mass) in nodes.iter_mut().zip(masses.iter_mut()) {
                let left = self.sum[2 * *n];
                if *mass < left || self.sum[2 * *n + 1] == 0.0 {
                    *n *= 2;
                } else {
                    *mass -= left;
                    *n = 2 * *n + 1;
                }
            }
            width *= 2;
        }
        out.clear();
        out.extend(nodes.iter().map(|n| n - self.leaves));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefix_search_and_min() {
        let mut t = SumTree::new(5);
        for (i, p) in [1.0, 2.0, 3.0, 4.0, 0.5].into_iter().enumerate() {
            t.set(i, p);
        }
        assert_eq!(t.total(), 10.5);
        assert_eq!(t.min(), 0.5);
        assert_eq!(t.find(0.0), 0);
        assert_eq!(t.find(0.99), 0);
        assert_eq!(t.find(1.0), 1);
        assert_eq!(t.find(5.99), 2);
        assert_eq!(t.find(6.0), 3);
        assert_eq!(t.find(10.2), 4);
        let mut masses = vec![0.0, 0.99, 1.0, 5.99, 6.0, 10.2];
        let (mut nodes, mut out) = (Vec::new(), Vec::new());
        t.find_batch(&mut masses, &mut nodes, &mut out);
        assert_eq!(out, vec![0, 0, 1, 2, 3, 4]);
        t.set(4, 7.0);
        assert_eq!(t.min(), 1.0);
        assert_eq!(t.total(), 17.0);
    }
}
