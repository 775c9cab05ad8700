//! What tests and benches of every crate share (feature `testkit`, a dev-dependency
//! feature, so it never reaches a release binary): loopback endpoints on free ports,
//! namespaces no other test run uses, and a small deterministic policy.

use crate::policy::{Dense, PolicyWeights};

/// A TCP port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free loopback port")
        .port()
}

/// A zenoh endpoint on loopback at a free port, `tcp/127.0.0.1:PORT`.
pub fn free_endpoint() -> String {
    format!("tcp/127.0.0.1:{}", free_port())
}

/// A topic namespace unique to this process and moment, so concurrent test runs on one
/// host never hear each other.
pub fn unique_namespace(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("test-{tag}-{}-{nanos}", std::process::id())
}

/// A small actor network for the 45-D observation, `obs → hidden… → 2 + 2`, with
/// weights from a fixed pattern (`mix` varies it) scaled by `scale` (the log σ head by a
/// quarter of it): deterministic, finite, and far from the zero network.
pub fn small_policy(
    incarnation: u64,
    version: u64,
    hidden: &[usize],
    mix: usize,
    scale: f32,
) -> PolicyWeights {
    let dense = |i: usize, o: usize, s: f32| Dense {
        inputs: i,
        outputs: o,
        weight: (0..i * o)
            .map(|k| ((k * mix % 97) as f32 / 97.0 - 0.5) * s)
            .collect(),
        bias: (0..o).map(|k| k as f32 * 0.01).collect(),
    };
    let obs = crate::sim::observation::OBS_DIM;
    let mut layers = Vec::new();
    let mut width = obs;
    for &h in hidden {
        layers.push(dense(width, h, scale));
        width = h;
    }
    PolicyWeights {
        incarnation,
        version,
        obs_dim: obs,
        act_dim: 2,
        hidden: layers,
        mean: dense(width, 2, scale),
        log_std: dense(width, 2, scale / 4.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixtures_are_usable() {
        let w = small_policy(1, 7, &[16, 8], 7919, 0.3);
        w.validate().unwrap();
        assert_eq!((w.version, w.hidden.len(), w.hidden[1].inputs), (7, 2, 16));
        assert_ne!(
            unique_namespace("a"),
            unique_namespace("a").replace('-', "_")
        );
        assert!(free_endpoint().starts_with("tcp/127.0.0.1:"));
    }
}
