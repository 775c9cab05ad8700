//! The actor role: steps simulators on training scenarios with the pure-Rust policy
//! and ships transitions to the replay shards ([`service`]); its settings ([`config`]),
//! its scenarios ([`pool`]), its metrics ([`metrics`]) and episode recording
//! ([`recorder`]). No libtorch here: the policy runs in `deadend_common::policy`. The
//! evaluator is the crate beside it (`actor/eval`, `deadend-eval`), the classical
//! planners another (`actor/planners`, `deadend-planners`).

#![forbid(unsafe_code)]

pub mod cli;
pub mod config;
pub mod metrics;
pub mod pool;
pub mod recorder;
pub mod sender;
pub mod service;
