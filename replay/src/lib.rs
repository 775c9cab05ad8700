//! Sharded replay service (issue 3): ring storage, samplers, rate limiting.
