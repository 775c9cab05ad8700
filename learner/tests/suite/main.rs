//! The integration tests of `learner`, one binary of modules (one link instead of one
//! per file; the test runner still runs each test in its own process).

mod checkpoint;
mod checkpoint_faults;
mod learnability;
mod lr_schedule;
mod pendulum;
mod policy_parity;
mod privileged_critic;
mod probe_binary;
mod train_service;
