#!/usr/bin/env bash
# Runs every check of the project on a fresh machine: setup (idempotent), formatting,
# clippy with warnings as errors, and the whole test suite.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash deploy/setup.sh
export PATH="$HOME/.cargo/bin:$PATH"
# A fresh clone gains nothing from incremental caches; they cost about 1 GB of disk.
if [[ -n "${CI:-}" ]]; then export CARGO_INCREMENTAL=0; fi
df -h . | sed 's/^/disk before build: /'
started=$(date +%s)
stage() { echo "test.sh: $1 after $(( $(date +%s) - started )) s"; }
cargo fmt --all -- --check
# One build serves clippy and the tests: clippy-driver compiles the workspace's own
# crates (libs, the binaries the tests run, tests, benches, examples) with its lints and
# their code, so the dependencies are compiled once rather than once checked for clippy
# and once built for the tests. The warnings-as-errors flag reaches the workspace's
# crates only (cargo-clippy passes it the same way), not the vendored or registry ones.
# --tests rather than --all-targets: the binaries whose main only parses flags have no
# test harness to link (`test = false`).
export RUSTC_WORKSPACE_WRAPPER="$(command -v clippy-driver)"
export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"
# In CI the build also writes its timing report (target/cargo-timings/), what a shorter
# build starts from.
cargo test --workspace --lib --tests --benches --examples --locked --no-run ${CI:+--timings}
stage "clippy and the build"
# cargo-nextest runs each test in its own process and keeps both cores busy across test
# binaries (.config/nextest.toml); plain cargo test where it is not installed. The
# workspace has no doctests (its code blocks are text), so nothing is skipped.
if cargo nextest --version >/dev/null 2>&1; then
    cargo nextest run --workspace --locked
else
    cargo test --workspace --locked
fi
stage "the tests"
df -h . | sed 's/^/disk after tests: /'
