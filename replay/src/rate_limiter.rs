//! Reverb's `SampleToInsertRatio` rate limiter: sampling waits until `min_size_to_sample`
//! items were inserted, then inserts and samples are kept near `samples_per_insert`
//! samples per insert, within ± `error_buffer`:
//! diff = inserts·spi − samples; an insert may proceed while (inserts+1)·spi − samples
//! ≤ max_diff, a sample while inserts ≥ min_size and inserts·spi − (samples+1) ≥ min_diff,
//! with min_diff = min_size·spi − error_buffer and max_diff = min_size·spi + error_buffer.

pub use deadend_common::config::replay::RateLimiterConfig;

/// A configuration under which inserts and samples could block each other forever.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimiterConfigError {
    #[error(
        "error_buffer {buffer} is too small for samples_per_insert {spi} and sample batches of {batch}: \
         when inserts are blocked a whole batch must still be allowed, which needs error_buffer ≥ \
         (spi + batch)/2 = {need}; otherwise inserts and samples can block each other forever"
    )]
    Deadlock {
        buffer: f64,
        spi: f64,
        batch: usize,
        need: f64,
    },
    #[error("samples_per_insert must be positive and finite, got {0}")]
    BadRatio(f64),
    #[error(
        "min_size_to_sample {min} exceeds the shard capacity {capacity}: sampling would never start"
    )]
    MinSizeAboveCapacity { min: u64, capacity: usize },
}

#[derive(Debug, Clone)]
pub struct SampleToInsertLimiter {
    cfg: RateLimiterConfig,
    inserts: u64,
    samples: u64,
    min_diff: f64,
    max_diff: f64,
}

impl SampleToInsertLimiter {
    /// Validates the configuration for batches of `batch` samples and a shard of
    /// `capacity` items.
    pub fn new(
        cfg: RateLimiterConfig,
        batch: usize,
        capacity: usize,
    ) -> Result<Self, LimiterConfigError> {
        let spi = cfg.samples_per_insert;
        if !(spi.is_finite() && spi > 0.0) {
            return Err(LimiterConfigError::BadRatio(spi));
        }
        if cfg.min_size_to_sample as usize > capacity {
            return Err(LimiterConfigError::MinSizeAboveCapacity {
                min: cfg.min_size_to_sample,
                capacity,
            });
        }
        // Inserts blocked ⇒ diff > max_diff − spi; a batch may go once diff − batch ≥
        // min_diff. Both hold together iff 2·error_buffer ≥ spi + batch.
        let need = (spi + batch as f64) / 2.0;
        if cfg.error_buffer < need {
            return Err(LimiterConfigError::Deadlock {
                buffer: cfg.error_buffer,
                spi,
                batch,
                need,
            });
        }
        let centre = cfg.min_size_to_sample as f64 * spi;
        Ok(Self {
            cfg,
            inserts: 0,
            samples: 0,
            min_diff: centre - cfg.error_buffer,
            max_diff: centre + cfg.error_buffer,
        })
    }

    fn diff(&self) -> f64 {
        self.inserts as f64 * self.cfg.samples_per_insert - self.samples as f64
    }

    /// Whether `n` more inserts may proceed now.
    pub fn can_insert(&self, n: u64) -> bool {
        self.inserts < self.cfg.min_size_to_sample
            || (self.inserts + n) as f64 * self.cfg.samples_per_insert - self.samples as f64
                <= self.max_diff
    }

    /// Whether `n` more samples may be drawn now.
    pub fn can_sample(&self, n: u64) -> bool {
        self.inserts >= self.cfg.min_size_to_sample && self.diff() - n as f64 >= self.min_diff
    }

    pub fn record_insert(&mut self, n: u64) {
        self.inserts += n;
    }
    pub fn record_sample(&mut self, n: u64) {
        self.samples += n;
    }
    pub fn inserts(&self) -> u64 {
        self.inserts
    }
    pub fn samples(&self) -> u64 {
        self.samples
    }
    pub(crate) fn restore_counts(&mut self, inserts: u64, samples: u64) {
        self.inserts = inserts;
        self.samples = samples;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reverb_semantics() {
        let cfg = RateLimiterConfig {
            min_size_to_sample: 10,
            samples_per_insert: 2.0,
            error_buffer: 4.0,
        };
        let mut l = SampleToInsertLimiter::new(cfg, 4, 100).unwrap();
        assert!(!l.can_sample(1), "below min size");
        l.record_insert(10);
        // diff = 20, min_diff = 16, max_diff = 24
        assert!(l.can_sample(4));
        assert!(!l.can_sample(5));
        assert!(l.can_insert(2)); // (12·2) − 0 = 24 ≤ 24
        assert!(!l.can_insert(3));
        l.record_sample(4);
        assert!(!l.can_sample(1)); // 20 − 4 − 1 < 16
        assert!(l.can_insert(4)); // 28 − 4 = 24
        l.record_insert(4);
        assert!(l.can_sample(8));
    }

    #[test]
    fn deadlocking_configs_are_refused() {
        let cfg = RateLimiterConfig {
            min_size_to_sample: 10,
            samples_per_insert: 8.0,
            error_buffer: 131.0,
        };
        let e = SampleToInsertLimiter::new(cfg, 256, 1000).unwrap_err();
        assert!(e.to_string().contains("block each other forever"), "{e}");
        let cfg = RateLimiterConfig {
            min_size_to_sample: 5000,
            ..RateLimiterConfig::default()
        };
        assert!(matches!(
            SampleToInsertLimiter::new(cfg, 256, 1000),
            Err(LimiterConfigError::MinSizeAboveCapacity { .. })
        ));
    }

    /// Any interleaving that always does what is allowed never gets stuck.
    #[test]
    fn valid_configs_never_deadlock() {
        for (spi, buffer, batch) in [
            (1.0, 1.0, 1usize),
            (8.0, 132.0, 256),
            (0.5, 16.25, 32),
            (32.0, 24.0, 16),
        ] {
            let cfg = RateLimiterConfig {
                min_size_to_sample: 50,
                samples_per_insert: spi,
                error_buffer: buffer,
            };
            let mut l = SampleToInsertLimiter::new(cfg, batch, 10_000).unwrap();
            for _ in 0..10_000 {
                let ins = l.can_insert(1);
                let smp = l.can_sample(batch as u64);
                assert!(
                    ins || smp,
                    "stuck at spi {spi}, buffer {buffer}, batch {batch}"
                );
                if smp {
                    l.record_sample(batch as u64);
                } else {
                    l.record_insert(1);
                }
            }
        }
    }
}
