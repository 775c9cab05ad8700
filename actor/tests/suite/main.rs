//! The integration tests of `actor`, one binary of modules (one link instead of one
//! per file; the test runner still runs each test in its own process).

mod actor;
