//! The actor role: steps simulators on training scenarios with the pure-Rust policy
//! and ships transitions to the replay shards ([`service`]); its settings ([`config`]),
//! its scenarios ([`pool`]), its metrics ([`metrics`]) and episode recording
//! ([`recorder`]). The evaluator ([`eval`], binary `deadend-eval`) runs the methods of
//! [`methods`] on the held-out benchmark; the planners' parts are in [`planning`]. No libtorch here: the policy runs in
//! `deadend_common::policy`.

#![forbid(unsafe_code)]

pub mod cli;
pub mod config;
pub mod eval;
pub mod eval_cli;
pub mod methods;
pub mod metrics;
pub mod planning;
pub mod pool;
pub mod recorder;
pub mod sender;
pub mod service;
