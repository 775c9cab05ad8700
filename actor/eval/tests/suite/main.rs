//! The integration tests of `deadend-eval`, one binary of modules (one link instead of
//! one per file; the test runner still runs each test in its own process).

mod eval;
mod onnx;
mod shipped_digest;
mod stop;
