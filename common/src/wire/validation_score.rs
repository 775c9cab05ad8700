//! Validation scores (evaluator → learner, issue 39): an evaluator on another host scores
//! the checkpoints it pulled into its own folder, and publishes each score so that the
//! learner records it into its own checkpoint's `meta.json`, where `best`, `--pick best`
//! and the final selection look. The slice the score was measured on travels with it
//! (as JSON: the validation seed, instance count, last tier and robot conditions), and
//! the learner ranks only scores of its run's slice (docs/eval.md "Remote scores").
//!
//! Layout: magic `DEADSCOR`, version u16, zero u16, slice length u32, updates u64,
//! policy version u64, success rate f64, mean collisions f64, mean steps f64 (56 bytes),
//! then the slice's JSON (at most [`MAX_SLICE_BYTES`]).

use super::le::{f64_at, u32_at, u64_at};
use super::sample_batch::{PROTOCOL_VERSION, ProtocolError};
use super::{WireMessage, header_bytes, le, read_header};

pub const VALIDATION_SCORE_MAGIC: [u8; 8] = *b"DEADSCOR";
const HEADER_SIZE: usize = 56;
/// The longest slice description a score may carry.
pub const MAX_SLICE_BYTES: usize = 4096;

/// One checkpoint's validation score.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationScore {
    /// The checkpoint's update count (its folder is `step-N`).
    pub updates: u64,
    pub policy_version: u64,
    pub success_rate: f64,
    pub mean_collisions: f64,
    pub mean_steps: f64,
    /// The slice, as JSON ([`crate::config::evaluator::WatchSettings::slice`]).
    pub slice: String,
}

impl ValidationScore {
    pub fn to_bytes(&self) -> Vec<u8> {
        let slice = self.slice.as_bytes();
        let mut b = vec![0u8; HEADER_SIZE + slice.len()];
        b[..10].copy_from_slice(&header_bytes::<Self>());
        le::put_u32(&mut b, 12, slice.len() as u32);
        le::put_u64(&mut b, 16, self.updates);
        le::put_u64(&mut b, 24, self.policy_version);
        le::put_f64(&mut b, 32, self.success_rate);
        le::put_f64(&mut b, 40, self.mean_collisions);
        le::put_f64(&mut b, 48, self.mean_steps);
        b[HEADER_SIZE..].copy_from_slice(slice);
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, ProtocolError> {
        const WHAT: &str = ValidationScore::WHAT;
        read_header::<Self>(b, HEADER_SIZE)?;
        let n = u32_at(b, 12);
        let expected = HEADER_SIZE + n as usize;
        let bad_length = ProtocolError::Length {
            what: WHAT,
            count: n,
            expected,
            actual: b.len(),
        };
        if n as usize > MAX_SLICE_BYTES || b.len() != expected {
            return Err(bad_length);
        }
        let slice = std::str::from_utf8(&b[HEADER_SIZE..]).map_err(|_| bad_length)?;
        let score = Self {
            updates: u64_at(b, 16),
            policy_version: u64_at(b, 24),
            success_rate: f64_at(b, 32),
            mean_collisions: f64_at(b, 40),
            mean_steps: f64_at(b, 48),
            slice: slice.to_owned(),
        };
        // A rate outside [0, 1] or a negative or non-finite mean is no score.
        let finite = [score.mean_collisions, score.mean_steps]
            .iter()
            .all(|x| x.is_finite() && *x >= 0.0);
        if !(0.0..=1.0).contains(&score.success_rate) || !finite {
            return Err(ProtocolError::Value {
                what: WHAT,
                detail: format!(
                    "success rate {}, mean collisions {}, mean steps {}: not a score",
                    score.success_rate, score.mean_collisions, score.mean_steps
                ),
            });
        }
        Ok(score)
    }
}

impl WireMessage for ValidationScore {
    const WHAT: &'static str = "validation score";
    const MAGIC: [u8; 8] = VALIDATION_SCORE_MAGIC;
    const VERSION: u16 = PROTOCOL_VERSION;
    type Error = ProtocolError;
    fn encode(&self) -> Vec<u8> {
        self.to_bytes()
    }
    fn decode(b: &[u8]) -> Result<Self, ProtocolError> {
        Self::from_bytes(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_score_round_trips_and_damaged_ones_are_refused() {
        let s = ValidationScore {
            updates: 12_000,
            policy_version: 1_200,
            success_rate: 0.97,
            mean_collisions: 0.05,
            mean_steps: 21.5,
            slice: r#"{"validation_seed":7777}"#.into(),
        };
        assert_eq!(ValidationScore::decode(&s.encode()).unwrap(), s);
        let b = s.to_bytes();
        assert!(ValidationScore::decode(&b[..b.len() - 1]).is_err());
        let mut long = b.clone();
        long.push(b'}');
        assert!(ValidationScore::decode(&long).is_err());
        let mut rate = s.clone();
        rate.success_rate = 1.5;
        assert!(ValidationScore::decode(&rate.encode()).is_err());
        let mut nan = s.clone();
        nan.mean_steps = f64::NAN;
        assert!(ValidationScore::decode(&nan.encode()).is_err());
        let mut huge = b;
        le::put_u32(&mut huge, 12, u32::MAX);
        assert!(ValidationScore::decode(&huge).is_err());
    }
}
