//! Named points where a process can be made to crash on purpose, so that tests (and
//! chaos runs) can kill a role inside a window a SIGKILL from outside would hit only by
//! chance: `DEADEND_FAILPOINTS=replay.before-wal-drop deadend-replay ...` aborts the
//! shard when it reaches that point. Off unless the variable names the point; reading
//! it is one lookup, made once per process.

use std::sync::OnceLock;

/// The environment variable that names the armed points, comma-separated.
pub const ENV: &str = "DEADEND_FAILPOINTS";

fn armed() -> &'static [String] {
    static ARMED: OnceLock<Vec<String>> = OnceLock::new();
    ARMED.get_or_init(|| parse(&std::env::var(ENV).unwrap_or_default()))
}

fn parse(v: &str) -> Vec<String> {
    v.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect()
}

/// Aborts the process (SIGABRT: no destructors, no flushing, as abrupt as kill -9 for
/// what is on disk) if `name` is armed.
pub fn hit(name: &str) {
    if armed().iter().any(|a| a == name) {
        eprintln!("failpoint {name}: aborting on purpose ({ENV})");
        std::process::abort();
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn names_are_comma_separated_and_trimmed() {
        assert_eq!(super::parse(" a.b , c,,"), ["a.b", "c"]);
        assert!(super::parse("").is_empty());
        // Not armed in the test's environment: returns.
        super::hit("nothing.armed-here");
    }
}
