//! Policy weights (learner → actors and evaluators): the actor network's parameters
//! with the policy version and the learner's incarnation.
//!
//! magic, version u16, zero u16, obs u32, act u32, hidden layers u32, policy version
//! u64, parameter count u64, incarnation u64 (48 bytes); hidden widths u32 each; then
//! every layer's W (`[outputs][inputs]`) and b as f32.

use super::{HeaderError, WireMessage, header_bytes, le, read_header};
use crate::policy::{Dense, PolicyError, PolicyWeights};

pub const WEIGHTS_MAGIC: [u8; 8] = *b"DEADWGTS";
/// 2: the learner's incarnation beside the policy version (header 48 bytes).
pub const WEIGHTS_VERSION: u16 = 2;
const WEIGHTS_HEADER: usize = 48;

impl PolicyWeights {
    /// Serialises for broadcast: header, hidden widths, then every layer's W and b.
    pub fn to_bytes(&self) -> Vec<u8> {
        let layers: Vec<&Dense> = self
            .hidden
            .iter()
            .chain([&self.mean, &self.log_std])
            .collect();
        let params: usize = layers.iter().map(|l| l.weight.len() + l.bias.len()).sum();
        let mut b = Vec::with_capacity(WEIGHTS_HEADER + 4 * self.hidden.len() + 4 * params);
        b.extend_from_slice(&header_bytes::<Self>());
        b.extend_from_slice(&[0, 0]);
        b.extend_from_slice(&(self.obs_dim as u32).to_le_bytes());
        b.extend_from_slice(&(self.act_dim as u32).to_le_bytes());
        b.extend_from_slice(&(self.hidden.len() as u32).to_le_bytes());
        b.extend_from_slice(&self.version.to_le_bytes());
        b.extend_from_slice(&(params as u64).to_le_bytes());
        b.extend_from_slice(&self.incarnation.to_le_bytes());
        for l in &self.hidden {
            b.extend_from_slice(&(l.outputs as u32).to_le_bytes());
        }
        for l in layers {
            for x in l.weight.iter().chain(&l.bias) {
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
        b
    }

    pub fn from_bytes(b: &[u8]) -> Result<Self, PolicyError> {
        let bad = |m: &str| PolicyError::Malformed(m.into());
        read_header::<Self>(b, WEIGHTS_HEADER).map_err(|e| match e {
            HeaderError::Version { found, .. } => bad(&format!(
                "format version {found}, expected {WEIGHTS_VERSION}"
            )),
            _ => bad("not a deadend weights message"),
        })?;
        let u32_at = |o: usize| le::u32_at(b, o) as usize;
        let u64_at = |o: usize| le::u64_at(b, o);
        let (obs_dim, act_dim, n_hidden) = (u32_at(12), u32_at(16), u32_at(20));
        let policy_version = u64_at(24);
        let params = u64_at(32) as usize;
        let incarnation = u64_at(40);
        if n_hidden > 16 || obs_dim == 0 || act_dim == 0 {
            return Err(bad("implausible shape"));
        }
        let widths_end = WEIGHTS_HEADER + 4 * n_hidden;
        // A count from the peer: checked, never trusted to size anything.
        if params
            .checked_mul(4)
            .and_then(|n| n.checked_add(widths_end))
            != Some(b.len())
        {
            return Err(bad(&format!(
                "{} bytes, header promises {}",
                b.len(),
                widths_end.saturating_add(params.saturating_mul(4))
            )));
        }
        let widths: Vec<usize> = (0..n_hidden)
            .map(|i| u32_at(WEIGHTS_HEADER + 4 * i))
            .collect();
        let mut floats = b[widths_end..].chunks_exact(4).map(|c| le::f32_at(c, 0));
        let mut take = |inputs: usize, outputs: usize| -> Result<Dense, PolicyError> {
            let weight: Vec<f32> = floats.by_ref().take(inputs * outputs).collect();
            let bias: Vec<f32> = floats.by_ref().take(outputs).collect();
            if weight.len() != inputs * outputs || bias.len() != outputs {
                return Err(bad("parameter count does not match the widths"));
            }
            Ok(Dense {
                inputs,
                outputs,
                weight,
                bias,
            })
        };
        let mut hidden = Vec::new();
        let mut width = obs_dim;
        for &w in &widths {
            hidden.push(take(width, w)?);
            width = w;
        }
        let mean = take(width, act_dim)?;
        let log_std = take(width, act_dim)?;
        let p = Self {
            incarnation,
            version: policy_version,
            obs_dim,
            act_dim,
            hidden,
            mean,
            log_std,
        };
        p.validate()?;
        Ok(p)
    }
}

impl WireMessage for PolicyWeights {
    const WHAT: &'static str = "policy weights";
    const MAGIC: [u8; 8] = WEIGHTS_MAGIC;
    const VERSION: u16 = WEIGHTS_VERSION;
    type Error = PolicyError;
    fn encode(&self) -> Vec<u8> {
        self.to_bytes()
    }
    fn decode(b: &[u8]) -> Result<Self, PolicyError> {
        Self::from_bytes(b)
    }
}
