//! A monotone priority queue of `u32` keys (Ahuja, Mehlhorn, Orlin & Tarjan's radix
//! heap): pops the smallest key, provided no key pushed is below the last one popped,
//! which holds in Dijkstra's search with non-negative steps. Each entry moves down
//! through at most 33 buckets, so a push and a pop cost O(1) amortised against a binary
//! heap's O(log n) sifts over scattered memory.

/// Entries in 33 buckets: bucket 0 holds keys equal to the last popped key, bucket
/// i > 0 those whose highest bit differing from it is bit i − 1.
#[derive(Debug, Clone)]
pub struct RadixHeap<V> {
    last: u32,
    len: usize,
    buckets: [Vec<(u32, V)>; 33],
}

impl<V> Default for RadixHeap<V> {
    fn default() -> Self {
        Self {
            last: 0,
            len: 0,
            buckets: std::array::from_fn(|_| Vec::new()),
        }
    }
}

impl<V> RadixHeap<V> {
    fn bucket(&self, key: u32) -> usize {
        (32 - (key ^ self.last).leading_zeros()) as usize
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Adds `value` under `key`, which must not be below the last popped key.
    pub fn push(&mut self, key: u32, value: V) {
        assert!(
            key >= self.last,
            "radix heap: key {key} below the last popped {}",
            self.last
        );
        let b = self.bucket(key);
        self.buckets[b].push((key, value));
        self.len += 1;
    }

    /// The smallest key, without taking its entry.
    pub fn peek_key(&mut self) -> Option<u32> {
        if self.len == 0 {
            return None;
        }
        self.refill();
        Some(self.last)
    }

    /// The entry with the smallest key (any of them among equal keys).
    pub fn pop(&mut self) -> Option<(u32, V)> {
        if self.len == 0 {
            return None;
        }
        self.refill();
        self.len -= 1;
        self.buckets[0].pop()
    }

    /// Empties every entry, keeping the buckets' memory.
    pub fn clear(&mut self) {
        for b in &mut self.buckets {
            b.clear();
        }
        self.len = 0;
        self.last = 0;
    }

    /// With bucket 0 empty, moves the first non-empty bucket's entries down, so that
    /// bucket 0 holds the smallest key's. Needs a non-empty heap.
    fn refill(&mut self) {
        if self.buckets[0].is_empty() {
            let i = (1..33)
                .find(|&i| !self.buckets[i].is_empty())
                .expect("a non-empty heap has a non-empty bucket");
            self.last = self.buckets[i]
                .iter()
                .map(|e| e.0)
                .min()
                .expect("non-empty");
            // Every entry of bucket i now differs from `last` in a lower bit: it lands
            // in a lower bucket (the minimum in bucket 0).
            let mut moved = std::mem::take(&mut self.buckets[i]);
            for (k, v) in moved.drain(..) {
                let b = self.bucket(k);
                self.buckets[b].push((k, v));
            }
            // Keep the emptied bucket's memory for the next time it fills.
            self.buckets[i] = moved;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Popped keys come out sorted while pushes follow Dijkstra's rule (never below
    /// the last popped key), and every entry comes out once.
    #[test]
    fn pops_in_key_order_under_monotone_pushes() {
        let mut h = RadixHeap::default();
        let mut state = 12_345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            (state >> 33) as u32
        };
        for i in 0..100 {
            h.push(next() % 1_000_000, i);
        }
        let (mut last, mut popped, mut pushed) = (0u32, 0usize, 100usize);
        while let Some((k, _)) = h.pop() {
            assert!(k >= last, "{k} after {last}");
            last = k;
            popped += 1;
            if pushed < 5_000 && k % 3 != 0 {
                for _ in 0..2 {
                    h.push(k + next() % 70_000, pushed);
                    pushed += 1;
                }
            }
        }
        assert_eq!(popped, pushed);
        assert!(h.is_empty());
    }

    #[test]
    fn peek_shows_the_next_key_and_clear_empties() {
        let mut h = RadixHeap::default();
        for (k, v) in [(50, 'a'), (7, 'b'), (900, 'c'), (7, 'd')] {
            h.push(k, v);
        }
        assert_eq!(h.peek_key(), Some(7));
        assert_eq!(h.len(), 4);
        assert_eq!(h.pop().map(|e| e.0), Some(7));
        assert_eq!(h.pop().map(|e| e.0), Some(7));
        assert_eq!(h.peek_key(), Some(50));
        h.clear();
        assert!(h.is_empty() && h.peek_key().is_none() && h.pop().is_none());
        h.push(3, 'e');
        assert_eq!(h.pop(), Some((3, 'e')));
    }

    #[test]
    #[should_panic(expected = "below the last popped")]
    fn a_key_below_the_last_popped_is_refused() {
        let mut h = RadixHeap::default();
        h.push(10, ());
        h.pop();
        h.push(9, ());
    }
}
