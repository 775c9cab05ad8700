//! How a role process talks to whoever started it: one JSON line on stdout when it is
//! up (`{"event":"ready",...}`, with its metrics address) and one after it stopped
//! (`{"event":"stopped",...}`, with its totals), and the stop flag that SIGTERM and
//! Ctrl-C set. The supervisor (`deadend-fleet`) and the tests read the same types.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;

/// One lifecycle line: `R` is the role's ready payload, `S` its stopped payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "lowercase")]
pub enum Event<R, S> {
    Ready(R),
    Stopped(S),
}

/// What every ready line carries; the supervisor needs nothing else from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Up {
    /// The role's Prometheus `/metrics` address.
    pub metrics: SocketAddr,
}

/// Any role's line, as a supervisor that does not know the role reads it: the ready
/// line's address, the stopped line as it came.
pub type AnyEvent = Event<Up, serde_json::Value>;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActorReady {
    pub actor: u32,
    pub metrics: SocketAddr,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActorStopped {
    pub actor: u32,
    pub env_steps: u64,
    pub episodes: u64,
    pub goals: u64,
    pub batches_sent: u64,
    pub batches_undelivered: u64,
    pub policy_version: u64,
    pub tier: String,
    /// MCAP files recorded.
    pub recorded: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardReady {
    pub shard: u32,
    pub metrics: SocketAddr,
    /// Transitions restored from the shard's checkpoint.
    pub restored: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardStopped {
    pub shard: u32,
    pub size: usize,
    pub inserts: u64,
    pub samples: u64,
    pub checkpoints: u64,
    /// Transition batches taken in, and batches lost between the actors and the shard
    /// (sequence gaps).
    #[serde(default)]
    pub batches: u64,
    #[serde(default)]
    pub dropped_batches: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnerReady {
    pub metrics: SocketAddr,
    /// Updates done before this start (a resume's count).
    pub updates: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnerStopped {
    pub updates: u64,
    pub policy_version: u64,
    /// The last checkpoint written.
    pub checkpoint: Option<PathBuf>,
    /// libtorch threads at the end: the start-up trial's choice under `threads = 0`
    /// (absent from older learners).
    #[serde(default)]
    pub threads: Option<i32>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluatorReady {
    pub metrics: SocketAddr,
    /// Validation instances each checkpoint is scored on.
    pub instances: usize,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluatorStopped {
    /// Checkpoints scored.
    pub evaluated: usize,
    /// The best validation success rate among them (0 when none).
    pub best: f64,
}

pub type ActorEvent = Event<ActorReady, ActorStopped>;
pub type ShardEvent = Event<ShardReady, ShardStopped>;
pub type LearnerEvent = Event<LearnerReady, LearnerStopped>;
pub type EvaluatorEvent = Event<EvaluatorReady, EvaluatorStopped>;

/// Prints `event` as one line on stdout and flushes it, so a supervisor reading the pipe
/// sees it at once.
pub fn announce<R: Serialize, S: Serialize>(event: &Event<R, S>) {
    let line = serde_json::to_string(event).expect("lifecycle lines serialise");
    let mut out = std::io::stdout().lock();
    // A closed stdout (the supervisor is gone) is no reason to fail the role.
    let _ = writeln!(out, "{line}").and_then(|_| out.flush());
}

/// The lifecycle event on `line`, if it is one (other output is not).
pub fn parse<R: DeserializeOwned, S: DeserializeOwned>(line: &str) -> Option<Event<R, S>> {
    serde_json::from_str(line).ok()
}

/// Reads a role's stdout up to its ready line (earlier lines are skipped) and returns
/// the payload; an error when the stream ends first or the line is not `R`'s shape.
pub fn await_ready<R: DeserializeOwned>(out: &mut impl std::io::BufRead) -> std::io::Result<R> {
    let mut line = String::new();
    loop {
        line.clear();
        if out.read_line(&mut line)? == 0 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::UnexpectedEof,
                "the process ended before its ready line",
            ));
        }
        let v: serde_json::Value = match serde_json::from_str(&line) {
            Ok(v) => v,
            Err(_) => continue,
        };
        if v["event"] == "ready" {
            return match serde_json::from_value::<Event<R, serde_json::Value>>(v) {
                Ok(Event::Ready(r)) => Ok(r),
                _ => Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!("unexpected ready line {}", line.trim()),
                )),
            };
        }
    }
}

/// The first stopped payload among `lines`.
pub fn stopped_in<S: DeserializeOwned>(lines: &str) -> Option<S> {
    lines
        .lines()
        .find_map(|l| match parse::<serde_json::Value, S>(l)? {
            Event::Stopped(s) => Some(s),
            Event::Ready(_) => None,
        })
}

/// A number for this process start that rises with every restart: its start time in
/// milliseconds since 1970. Learner weights and tier announcements carry it beside their
/// own sequence numbers, so a restarted sender, counting from 1 again, still wins.
pub fn incarnation_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// A flag that SIGTERM and SIGINT (Ctrl-C) set: every role's loop polls it and stops
/// cleanly, writing its last checkpoint and its stopped line.
#[cfg(feature = "net")]
pub fn stop_on_signals() -> std::io::Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, std::sync::Arc::clone(&stop))?;
    }
    Ok(stop)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_keep_the_shape_supervisors_read() {
        let addr: SocketAddr = "127.0.0.1:9100".parse().unwrap();
        let ready = ShardEvent::Ready(ShardReady {
            shard: 1,
            metrics: addr,
            restored: 7,
        });
        let line = serde_json::to_string(&ready).unwrap();
        assert_eq!(
            line,
            r#"{"event":"ready","shard":1,"metrics":"127.0.0.1:9100","restored":7}"#
        );
        // A supervisor that knows only `Up` reads the address from any role's line.
        assert_eq!(
            parse::<Up, serde_json::Value>(&line),
            Some(AnyEvent::Ready(Up { metrics: addr }))
        );
        assert_eq!(parse::<ShardReady, ShardStopped>(&line), Some(ready));
        let stopped = LearnerEvent::Stopped(LearnerStopped {
            updates: 5,
            policy_version: 2,
            checkpoint: None,
            threads: Some(2),
        });
        let text = format!("log line\n{}\n", serde_json::to_string(&stopped).unwrap());
        assert_eq!(
            stopped_in::<LearnerStopped>(&text).map(|s| s.updates),
            Some(5)
        );
        // Not a lifecycle line: no event, or an unknown one.
        assert!(parse::<Up, serde_json::Value>(r#"{"metrics":"127.0.0.1:1"}"#).is_none());
        assert!(parse::<Up, serde_json::Value>(r#"{"event":"paused"}"#).is_none());
    }
}
