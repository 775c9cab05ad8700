//! The integration tests of `replay`, one binary of modules (one link instead of one
//! per file; the test runner still runs each test in its own process).

mod durability;
mod hostile_peers;
mod service;
mod shard;
