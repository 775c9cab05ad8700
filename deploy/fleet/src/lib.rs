//! `deadend-fleet`: one command that brings up a local training fleet from a TOML file
//! (`deploy/local.toml`), supervises it, shows progress and shuts it down in order
//! ([`fleet`]); the curriculum coordinator ([`coordinator`]) runs inside it.

pub mod chaos;
pub mod chaos_report;
pub mod cli;
pub mod config;
pub mod coordinator;
pub mod fleet;
pub mod hosts;
pub mod plot;
pub mod process;
mod progress;
pub mod role_specs;
mod roles;
pub mod run_folder;
pub mod summary;
