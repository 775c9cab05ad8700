//! Every message layout deadend puts on the wire or in a file another process reads,
//! one file per message, in the order of `docs/wire.md`:
//!
//! | message | magic | from → to |
//! |---|---|---|
//! | [`transition`] batch | `DEADTRNS` | actor → shard |
//! | [`sample_batch`] | `DEADSMPL` | shard → learner |
//! | [`credit`] | `DEADCRED` | learner → shard |
//! | [`priority_update`] | `DEADPRIO` | learner → shard |
//! | [`insert_ack`] | `DEADACKS` | shard → actors |
//! | [`policy_weights`] | `DEADWGTS` | learner → actors, evaluators |
//! | [`episode_report`] | `DEADEPIS` | actor → coordinator |
//! | [`tier_announcement`] | `DEADTIER` | coordinator → actors |
//! | [`checkpoint_bundle`] | `DEADCKPT` | learner → evaluator (a pulled checkpoint) |
//! | [`validation_score`] | `DEADSCOR` | evaluator → learner (a pulled checkpoint's score) |
//!
//! All little-endian. Each starts with an 8-byte magic; all but the bundle follow it with
//! a u16 format version. One header reader ([`read_header`]) checks both, one set of
//! field readers ([`le`]) reads the rest, and every message implements [`WireMessage`].

pub mod checkpoint_bundle;
pub mod credit;
pub mod episode_report;
pub mod insert_ack;
pub mod policy_weights;
pub mod priority_update;
pub mod sample_batch;
pub mod tier_announcement;
pub mod transition;
pub mod validation_score;

pub use transition::*;

/// One message's encoding: its name, magic and format version, and the two directions.
/// Decoding refuses anything that is not exactly one well-formed message; it never
/// allocates more than the message's own length justifies.
pub trait WireMessage: Sized {
    /// What the message is called in errors and metrics.
    const WHAT: &'static str;
    const MAGIC: [u8; 8];
    /// Bumped on any change of the layout.
    const VERSION: u16;
    type Error;
    fn encode(&self) -> Vec<u8>;
    fn decode(bytes: &[u8]) -> Result<Self, Self::Error>;
}

/// Why a message's first ten bytes were refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum HeaderError {
    #[error("{what}: message of {len} bytes is shorter than its {min}-byte header")]
    Truncated {
        what: &'static str,
        len: usize,
        min: usize,
    },
    #[error("{what}: bad magic {found:?}")]
    BadMagic { what: &'static str, found: [u8; 8] },
    #[error("{what}: format version {found}, this build speaks {expected}")]
    Version {
        what: &'static str,
        found: u16,
        expected: u16,
    },
}

/// Checks that `b` holds at least `min` bytes and starts with `M`'s magic and version.
pub fn read_header<M: WireMessage>(b: &[u8], min: usize) -> Result<(), HeaderError> {
    let what = M::WHAT;
    if b.len() < min.max(10) {
        return Err(HeaderError::Truncated {
            what,
            len: b.len(),
            min: min.max(10),
        });
    }
    let found: [u8; 8] = b[..8].try_into().unwrap();
    if found != M::MAGIC {
        return Err(HeaderError::BadMagic { what, found });
    }
    let v = le::u16_at(b, 8);
    if v != M::VERSION {
        return Err(HeaderError::Version {
            what,
            found: v,
            expected: M::VERSION,
        });
    }
    Ok(())
}

/// The first ten bytes of `M`: its magic and version.
pub fn header_bytes<M: WireMessage>() -> [u8; 10] {
    let mut h = [0u8; 10];
    h[..8].copy_from_slice(&M::MAGIC);
    h[8..].copy_from_slice(&M::VERSION.to_le_bytes());
    h
}

/// Little-endian field access at byte offsets (the caller has checked the length).
pub mod le {
    pub fn u16_at(b: &[u8], o: usize) -> u16 {
        u16::from_le_bytes([b[o], b[o + 1]])
    }
    pub fn u32_at(b: &[u8], o: usize) -> u32 {
        u32::from_le_bytes(b[o..o + 4].try_into().unwrap())
    }
    pub fn u64_at(b: &[u8], o: usize) -> u64 {
        u64::from_le_bytes(b[o..o + 8].try_into().unwrap())
    }
    pub fn f32_at(b: &[u8], o: usize) -> f32 {
        f32::from_le_bytes(b[o..o + 4].try_into().unwrap())
    }
    pub fn f64_at(b: &[u8], o: usize) -> f64 {
        f64::from_le_bytes(b[o..o + 8].try_into().unwrap())
    }
    pub fn put_u16(b: &mut [u8], o: usize, v: u16) {
        b[o..o + 2].copy_from_slice(&v.to_le_bytes());
    }
    pub fn put_u32(b: &mut [u8], o: usize, v: u32) {
        b[o..o + 4].copy_from_slice(&v.to_le_bytes());
    }
    pub fn put_u64(b: &mut [u8], o: usize, v: u64) {
        b[o..o + 8].copy_from_slice(&v.to_le_bytes());
    }
    pub fn put_f32(b: &mut [u8], o: usize, v: f32) {
        b[o..o + 4].copy_from_slice(&v.to_le_bytes());
    }
    pub fn put_f64(b: &mut [u8], o: usize, v: f64) {
        b[o..o + 8].copy_from_slice(&v.to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Probe;
    impl WireMessage for Probe {
        const WHAT: &'static str = "probe";
        const MAGIC: [u8; 8] = *b"DEADTEST";
        const VERSION: u16 = 3;
        type Error = HeaderError;
        fn encode(&self) -> Vec<u8> {
            header_bytes::<Self>().to_vec()
        }
        fn decode(b: &[u8]) -> Result<Self, HeaderError> {
            read_header::<Self>(b, 10).map(|_| Probe)
        }
    }

    #[test]
    fn the_header_reader_refuses_short_foreign_and_other_version_messages() {
        assert!(Probe::decode(&Probe.encode()).is_ok());
        assert!(matches!(
            Probe::decode(b"DEADTE"),
            Err(HeaderError::Truncated { len: 6, .. })
        ));
        let mut foreign = Probe.encode();
        foreign[..8].copy_from_slice(b"NOTDEADX");
        assert!(matches!(
            Probe::decode(&foreign),
            Err(HeaderError::BadMagic { .. })
        ));
        let mut old = Probe.encode();
        old[8] = 2;
        assert_eq!(
            Probe::decode(&old).err(),
            Some(HeaderError::Version {
                what: "probe",
                found: 2,
                expected: 3
            })
        );
    }
}
