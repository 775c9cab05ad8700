//! Seed streams. Every instance draws its randomness from a ChaCha8 generator keyed by
//! (stream, master seed, index). The stream tag occupies its own bytes of the key, so
//! training and benchmark instances come from disjoint key spaces: no choice of seeds
//! makes a training scenario equal a benchmark one.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The documented default seed of the held-out benchmark.
pub const BENCHMARK_SEED: u64 = 20_251_213;

/// Which family of scenarios a seed belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stream {
    Training,
    Benchmark,
}

impl Stream {
    fn tag(self) -> [u8; 8] {
        match self {
            Stream::Training => *b"deTRAIN\0",
            Stream::Benchmark => *b"deBENCH\0",
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Stream::Training => "training",
            Stream::Benchmark => "benchmark",
        }
    }
}

/// The generator for one instance (and, with a `salt`, for sub-draws of it).
pub fn instance_rng(stream: Stream, master: u64, index: u64, salt: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&stream.tag());
    key[8..16].copy_from_slice(&master.to_le_bytes());
    key[16..24].copy_from_slice(&index.to_le_bytes());
    key[24..].copy_from_slice(&salt.to_le_bytes());
    ChaCha8Rng::from_seed(key)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_differ_for_equal_numbers() {
        let a: u64 = instance_rng(Stream::Training, 7, 3, 0).random();
        let b: u64 = instance_rng(Stream::Benchmark, 7, 3, 0).random();
        let c: u64 = instance_rng(Stream::Training, 7, 3, 0).random();
        assert_ne!(a, b);
        assert_eq!(a, c);
    }
}
