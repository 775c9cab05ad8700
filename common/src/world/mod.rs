//! The dead ends: a scenario's format ([`scenario`], [`scenario_io`]), the generator of
//! guaranteed-escapable instances around a seed trajectory ([`generator`]), their
//! verification ([`verify`]) and what each tier produced ([`tier_report`]), the seeds of the training stream and the benchmark
//! ([`seeds`]), the exports for Gazebo and for people ([`export`]), and the
//! `deadend-world` command line ([`world_cli`]).

pub mod export;
pub mod generator;
pub mod scenario;
pub mod scenario_io;
pub mod seeds;
pub mod tier_report;
pub mod verify;
pub mod world_cli;
