//! Fixed-capacity storage with FIFO eviction: the newest `capacity` transitions.

use deadend_common::wire::TransitionRecord;

/// The ring of one shard. Slots are reused oldest-first; every insert gets a key
/// (its insert number) so late priority updates for an evicted item are recognised.
#[derive(Debug, Clone)]
pub struct ReplayRing {
    records: Vec<TransitionRecord>,
    keys: Vec<u64>,
    capacity: usize,
    next_slot: usize,
    inserted: u64,
}

impl ReplayRing {
    pub fn new(capacity: usize) -> Self {
        assert!(capacity > 0, "a replay ring needs a positive capacity");
        Self {
            records: Vec::with_capacity(capacity),
            keys: Vec::with_capacity(capacity),
            capacity,
            next_slot: 0,
            inserted: 0,
        }
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }
    pub fn len(&self) -> usize {
        self.records.len()
    }
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }
    /// Transitions ever inserted (the next insert's key).
    pub fn inserted(&self) -> u64 {
        self.inserted
    }

    /// Stores a record, evicting the oldest when full; returns (slot, key).
    pub fn push(&mut self, r: TransitionRecord) -> (usize, u64) {
        let key = self.inserted;
        let slot = self.next_slot;
        if self.records.len() < self.capacity {
            self.records.push(r);
            self.keys.push(key);
        } else {
            self.records[slot] = r;
            self.keys[slot] = key;
        }
        self.next_slot = (slot + 1) % self.capacity;
        self.inserted += 1;
        (slot, key)
    }

    pub fn get(&self, slot: usize) -> &TransitionRecord {
        &self.records[slot]
    }
    pub fn key(&self, slot: usize) -> u64 {
        self.keys[slot]
    }

    /// The slot holding `key`, if it has not been evicted.
    pub fn slot_of(&self, key: u64) -> Option<usize> {
        if key >= self.inserted || self.inserted - key > self.records.len() as u64 {
            return None;
        }
        let slot = (key % self.capacity as u64) as usize;
        (self.keys[slot] == key).then_some(slot)
    }

    /// Raw parts, for checkpoints.
    pub(crate) fn parts(&self) -> (&[TransitionRecord], &[u64], usize, u64) {
        (&self.records, &self.keys, self.next_slot, self.inserted)
    }

    pub(crate) fn from_parts(
        capacity: usize,
        records: Vec<TransitionRecord>,
        keys: Vec<u64>,
        next_slot: usize,
        inserted: u64,
    ) -> Self {
        Self {
            records,
            keys,
            capacity,
            next_slot,
            inserted,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(step: u32) -> TransitionRecord {
        let mut r = TransitionRecord::zeroed();
        r.step = step;
        r
    }

    #[test]
    fn fifo_eviction() {
        let mut ring = ReplayRing::new(3);
        for s in 0..5 {
            ring.push(rec(s));
        }
        assert_eq!(ring.len(), 3);
        let mut steps: Vec<u32> = (0..3).map(|i| ring.get(i).step).collect();
        steps.sort();
        assert_eq!(steps, vec![2, 3, 4]);
        assert_eq!(ring.slot_of(1), None, "evicted");
        assert_eq!(ring.get(ring.slot_of(4).unwrap()).step, 4);
        assert_eq!(ring.slot_of(5), None, "not inserted yet");
    }
}
