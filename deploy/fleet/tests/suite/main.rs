//! The integration tests of `deploy/fleet`, one binary of modules (one link instead of one
//! per file; the test runner still runs each test in its own process).

mod access;
mod chaos;
mod docs;
mod e2e;
mod faults;
mod fleet_kill;
mod hosts;
mod k8s;
mod lockfile;
mod netns;
mod operators;
mod prometheus;
mod stall;
mod support;
