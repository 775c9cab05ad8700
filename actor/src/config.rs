//! The actor's settings live in `deadend_common::config::actor` (plain data the fleet
//! writes without linking the actor); re-exported here for the actor's own code.

pub use deadend_common::config::ConfigError;
pub use deadend_common::config::actor::{ActorConfig, RecordConfig};
pub use deadend_common::pool::PoolConfig;
