//! The integration tests of `common`, one binary of modules (one link instead of one
//! per file; the test runner still runs each test in its own process).

mod fuzz;
mod generator;
#[cfg(feature = "net")]
mod python_interop;
#[cfg(feature = "net")]
mod replay_client;
mod robot_conditions;
mod simulator;
#[cfg(feature = "net")]
mod transport;
mod world_cli;
