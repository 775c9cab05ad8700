//! A checkpoint bundle (learner → evaluator on request): one learner checkpoint folder
//! as a single message, so an evaluator on another host can pull it from the learner's
//! zenoh queryable ([`crate::net::checkpoint_store`] reads and writes the folders).
//!
//! magic `DEADCKPT`, version u16, six zero bytes, u64 length of `meta.json` (24 bytes);
//! then `meta.json`, then `model.safetensors`.

use super::{HeaderError, WireMessage, header_bytes, le, read_header};

pub const BUNDLE_MAGIC: [u8; 8] = *b"DEADCKPT";
/// 2: a version word after the magic (1 had none).
pub const BUNDLE_VERSION: u16 = 2;
const BUNDLE_HEADER: usize = 24;

/// One checkpoint's two files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CheckpointBundle {
    pub meta: Vec<u8>,
    pub model: Vec<u8>,
}

/// Why bytes are not a bundle.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BundleError {
    #[error(transparent)]
    Header(#[from] HeaderError),
    #[error("bundle of {len} bytes is shorter than its {meta}-byte meta.json")]
    Short { len: usize, meta: u64 },
}

impl WireMessage for CheckpointBundle {
    const WHAT: &'static str = "checkpoint bundle";
    const MAGIC: [u8; 8] = BUNDLE_MAGIC;
    const VERSION: u16 = BUNDLE_VERSION;
    type Error = BundleError;

    fn encode(&self) -> Vec<u8> {
        let mut b = vec![0u8; BUNDLE_HEADER];
        b[..10].copy_from_slice(&header_bytes::<Self>());
        le::put_u64(&mut b, 16, self.meta.len() as u64);
        b.reserve(self.meta.len() + self.model.len());
        b.extend_from_slice(&self.meta);
        b.extend_from_slice(&self.model);
        b
    }

    fn decode(b: &[u8]) -> Result<Self, BundleError> {
        read_header::<Self>(b, BUNDLE_HEADER)?;
        let meta = le::u64_at(b, 16);
        let rest = &b[BUNDLE_HEADER..];
        // Checked against the message before it becomes a length.
        if meta > rest.len() as u64 {
            return Err(BundleError::Short { len: b.len(), meta });
        }
        let (meta, model) = rest.split_at(meta as usize);
        Ok(Self {
            meta: meta.to_vec(),
            model: model.to_vec(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundle_round_trip_and_refusals() {
        let c = CheckpointBundle {
            meta: br#"{"updates":5}"#.to_vec(),
            model: vec![1, 2, 3, 4],
        };
        let b = c.encode();
        assert_eq!(CheckpointBundle::decode(&b), Ok(c));
        let mut lying = b.clone();
        le::put_u64(&mut lying, 16, u64::MAX);
        assert!(matches!(
            CheckpointBundle::decode(&lying),
            Err(BundleError::Short { .. })
        ));
        assert!(matches!(
            CheckpointBundle::decode(&b[..20]),
            Err(BundleError::Header(HeaderError::Truncated { .. }))
        ));
    }
}
