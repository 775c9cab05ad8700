//! Actor processes (issue 5): vectorised simulators, the pure-Rust policy, transitions out.
