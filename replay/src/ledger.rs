//! The acknowledged-transition ledger (issue 39, `[shards] ledger`): the evidence that a
//! shard killed with kill -9 loses nothing it acknowledged. Before a shard acknowledges
//! a batch it appends one line to `DIR/ledger-I/epoch-E.log` (E: the shard process's
//! epoch, the one its acknowledgements carry): the sender, the batch number, the
//! insertion keys its records got and a CRC-32 of their bytes. A restarted shard reads
//! every earlier incarnation's lines and checks them against what it restored:
//!
//! ```text
//!  key < inserted − len          evicted (the ring is FIFO: it dropped them on purpose)
//!  key ≥ inserted                lost    (the restored shard never got that far)
//!  otherwise, CRC of the records equal?   present : altered (other records in their place)
//! ```
//!
//! and writes the verdict beside them (`verdict-E.json`, E: the checking incarnation's
//! epoch) with the records it holds twice (same actor, episode, env and step: actors
//! put their incarnation into episode ids so that a restarted actor's records differ).
//! The lines are written with one `write` each and no buffer in this process, so a
//! SIGKILL cannot drop a line whose batch was acknowledged; a torn last line is skipped.

use crate::ring::ReplayRing;
use deadend_common::wire::RECORD_SIZE;
use std::collections::HashSet;
use std::io::Write;
use std::path::{Path, PathBuf};

/// One acknowledged batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LedgerEntry {
    pub actor: u32,
    pub seq: u32,
    /// The insertion key of the batch's first stored record; the rest follow it.
    pub first_key: u64,
    pub count: u32,
    /// CRC-32 of the stored records' bytes, in key order.
    pub crc: u32,
}

impl LedgerEntry {
    fn line(&self) -> String {
        format!(
            "{} {} {} {} {:08x}\n",
            self.actor, self.seq, self.first_key, self.count, self.crc
        )
    }

    fn parse(line: &str) -> Option<Self> {
        let mut f = line.split(' ');
        let e = Self {
            actor: f.next()?.parse().ok()?,
            seq: f.next()?.parse().ok()?,
            first_key: f.next()?.parse().ok()?,
            count: f.next()?.parse().ok()?,
            crc: u32::from_str_radix(f.next()?, 16).ok()?,
        };
        f.next().is_none().then_some(e)
    }
}

/// What a restarted shard found of its predecessors' acknowledged records.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Verdict {
    /// The checking incarnation's epoch.
    pub epoch: u64,
    /// Earlier incarnations' ledgers read.
    pub ledgers: u64,
    pub acked_batches: u64,
    pub acked_records: u64,
    /// Acknowledged records found, byte for byte.
    pub present: u64,
    /// Acknowledged records the FIFO ring had evicted.
    pub evicted: u64,
    /// Acknowledged records past the end of what was restored.
    pub lost: u64,
    /// Acknowledged records whose keys hold other bytes.
    pub altered: u64,
    /// Records the restored ring holds more than once.
    pub duplicates: u64,
    /// Ledger lines that did not parse (a torn last line of a killed shard).
    pub torn_lines: u64,
}

impl Verdict {
    /// Nothing acknowledged is missing or changed, and nothing is held twice.
    pub fn clean(&self) -> bool {
        self.lost == 0 && self.altered == 0 && self.duplicates == 0
    }
}

/// The folder of shard `shard`'s ledgers in checkpoint folder `dir`.
pub fn ledger_dir(dir: &Path, shard: u32) -> PathBuf {
    dir.join(format!("ledger-{shard}"))
}

/// This incarnation's ledger file, appended to as batches are acknowledged.
pub struct Ledger {
    file: std::fs::File,
    path: PathBuf,
}

impl Ledger {
    pub fn create(dir: &Path, epoch: u64) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let path = dir.join(format!("epoch-{epoch}.log"));
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)?;
        Ok(Self { file, path })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Notes the `count` records a batch of `actor` numbered `seq` got from `first_key`
    /// on; call it after the batch is stored and logged, before it is acknowledged.
    pub fn append(
        &mut self,
        ring: &ReplayRing,
        actor: u32,
        seq: u32,
        first_key: u64,
        count: u32,
    ) -> std::io::Result<()> {
        let crc = crc_of(ring, first_key, count).unwrap_or(0);
        let e = LedgerEntry {
            actor,
            seq,
            first_key,
            count,
            crc,
        };
        self.file.write_all(e.line().as_bytes())
    }
}

/// CRC-32 of the records at keys `first..first + count`, when the ring holds them all.
fn crc_of(ring: &ReplayRing, first: u64, count: u32) -> Option<u32> {
    let mut h = crc32fast::Hasher::new();
    let mut bytes = [0u8; RECORD_SIZE];
    for key in first..first + count as u64 {
        ring.get(ring.slot_of(key)?).write_to(&mut bytes);
        h.update(&bytes);
    }
    Some(h.finalize())
}

/// Checks every ledger in `dir` but `current`'s against `ring`, and writes the verdict
/// to `verdict-{current}.json`. No ledger there (a first start): no verdict.
pub fn check_restored(
    dir: &Path,
    current: u64,
    ring: &ReplayRing,
) -> std::io::Result<Option<Verdict>> {
    let Ok(listing) = std::fs::read_dir(dir) else {
        return Ok(None);
    };
    let mut v = Verdict {
        epoch: current,
        ..Verdict::default()
    };
    for item in listing {
        let path = item?.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if !name.starts_with("epoch-") || name == format!("epoch-{current}.log") {
            continue;
        }
        v.ledgers += 1;
        let text = String::from_utf8_lossy(&std::fs::read(&path)?).into_owned();
        for line in text.lines() {
            match LedgerEntry::parse(line) {
                Some(e) => tally(&mut v, ring, &e),
                None => v.torn_lines += 1,
            }
        }
    }
    if v.ledgers == 0 {
        return Ok(None);
    }
    v.duplicates = duplicates(ring);
    deadend_common::atomic_file::write_json_atomic(
        &dir.join(format!("verdict-{current}.json")),
        &v,
    )?;
    Ok(Some(v))
}

fn tally(v: &mut Verdict, ring: &ReplayRing, e: &LedgerEntry) {
    let n = e.count as u64;
    v.acked_batches += 1;
    v.acked_records += n;
    let oldest = ring.inserted() - ring.len() as u64;
    if e.first_key + n > ring.inserted() {
        v.lost += n;
    } else if e.first_key < oldest {
        // Wholly or partly evicted: a batch at the ring's tail counts as evicted whole.
        v.evicted += n;
    } else if crc_of(ring, e.first_key, e.count) == Some(e.crc) {
        v.present += n;
    } else {
        v.altered += n;
    }
}

/// Records held more than once, by (actor, episode, env, step).
fn duplicates(ring: &ReplayRing) -> u64 {
    let mut seen = HashSet::with_capacity(ring.len());
    (0..ring.len())
        .map(|slot| ring.get(slot))
        .filter(|r| !seen.insert((r.actor_id, r.episode_id, r.env_id, r.step)))
        .count() as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use deadend_common::wire::TransitionRecord;

    fn ring_of(n: u32, capacity: usize) -> ReplayRing {
        let mut ring = ReplayRing::new(capacity);
        for i in 0..n {
            ring.push(deadend_common::testkit::record(i));
        }
        ring
    }

    /// A ledger of batches of 10 written as the ring filled, then checked against
    /// `restored`.
    fn verdict_of(restored: &ReplayRing, acked: &ReplayRing, batches: u32) -> Verdict {
        let dir = tempfile::tempdir().unwrap();
        let mut ledger = Ledger::create(dir.path(), 1).unwrap();
        for b in 0..batches {
            ledger.append(acked, 7, b, b as u64 * 10, 10).unwrap();
        }
        check_restored(dir.path(), 2, restored).unwrap().unwrap()
    }

    #[test]
    fn a_faithful_restore_is_clean_and_the_file_says_so() {
        let ring = ring_of(100, 1000);
        let v = verdict_of(&ring, &ring, 10);
        assert_eq!(
            (v.acked_records, v.present, v.lost, v.altered),
            (100, 100, 0, 0)
        );
        assert!(v.clean());
    }

    #[test]
    fn a_restore_short_of_the_acknowledged_counts_the_rest_lost() {
        let acked = ring_of(100, 1000);
        let v = verdict_of(&ring_of(70, 1000), &acked, 10);
        assert_eq!((v.present, v.lost), (70, 30));
        assert!(!v.clean());
    }

    #[test]
    fn other_records_under_the_same_keys_are_altered_and_eviction_is_not_loss() {
        let acked = ring_of(100, 1000);
        // The same count, but batch 5's records replaced.
        let mut changed = ReplayRing::new(1000);
        for i in 0..100 {
            let mut r: TransitionRecord = deadend_common::testkit::record(i);
            if (50..60).contains(&i) {
                r.reward += 1.0;
            }
            changed.push(r);
        }
        let v = verdict_of(&changed, &acked, 10);
        assert_eq!((v.present, v.altered), (90, 10));
        // A ring of 40 keeps the newest 40: the first 60 were evicted, nothing lost.
        let small = ring_of(100, 40);
        let v = verdict_of(&small, &small, 10);
        assert_eq!((v.present, v.evicted, v.lost), (40, 60, 0));
        assert!(v.clean());
    }

    #[test]
    fn records_held_twice_are_counted_and_torn_lines_skipped() {
        let mut ring = ring_of(20, 1000);
        ring.push(deadend_common::testkit::record(3));
        let dir = tempfile::tempdir().unwrap();
        let mut ledger = Ledger::create(dir.path(), 1).unwrap();
        ledger.append(&ring, 7, 0, 0, 10).unwrap();
        ledger.file.write_all(b"7 1 10 1").unwrap(); // killed mid-line
        let v = check_restored(dir.path(), 2, &ring).unwrap().unwrap();
        assert_eq!((v.duplicates, v.torn_lines, v.present), (1, 1, 10));
        assert!(!v.clean());
        let written: Verdict =
            serde_json::from_slice(&std::fs::read(dir.path().join("verdict-2.json")).unwrap())
                .unwrap();
        assert_eq!(written, v);
        // The checking incarnation's own ledger is not checked; no other: no verdict.
        let alone = tempfile::tempdir().unwrap();
        Ledger::create(alone.path(), 5).unwrap();
        assert!(check_restored(alone.path(), 5, &ring).unwrap().is_none());
    }
}
