//! At most one log line a period for an event that can repeat at message rate (a lossy
//! link losing batch after batch, a peer sending malformed messages), so a fault does
//! not bury the log; each line says how many were left out before it. The metrics still
//! count every occurrence.

use std::time::{Duration, Instant};

/// Admits one occurrence of an event a period and counts the others.
#[derive(Debug, Clone)]
pub struct LogEvery {
    period: Duration,
    last: Option<Instant>,
    held: u64,
}

impl LogEvery {
    /// One line per `period` at most; the first occurrence is always logged.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            last: None,
            held: 0,
        }
    }

    /// Whether to log the occurrence at `now`: `Some(k)` with the `k` occurrences left
    /// out since the last line, or `None` to leave this one out.
    pub fn admit(&mut self, now: Instant) -> Option<u64> {
        if self
            .last
            .is_some_and(|t| now.saturating_duration_since(t) < self.period)
        {
            self.held += 1;
            return None;
        }
        self.last = Some(now);
        Some(std::mem::take(&mut self.held))
    }
}

impl Default for LogEvery {
    /// Ten seconds: a line for every fault, not for every message of it.
    fn default() -> Self {
        Self::new(Duration::from_secs(10))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn admits_one_occurrence_a_period_and_counts_the_rest() {
        let t0 = Instant::now();
        let ms = |m: u64| t0 + Duration::from_millis(m);
        let mut log = LogEvery::new(Duration::from_secs(1));
        assert_eq!(log.admit(t0), Some(0), "the first is always logged");
        assert_eq!(log.admit(ms(10)), None);
        assert_eq!(log.admit(ms(999)), None);
        assert_eq!(
            log.admit(ms(1000)),
            Some(2),
            "a period later, with the two held"
        );
        assert_eq!(log.admit(ms(1500)), None);
        assert_eq!(log.admit(ms(2600)), Some(1));
        assert_eq!(
            log.admit(ms(5000)),
            Some(0),
            "nothing held since the last line"
        );
        // A clock read before the last line (another thread's Instant) is inside it.
        assert_eq!(log.admit(ms(4000)), None);
    }
}
