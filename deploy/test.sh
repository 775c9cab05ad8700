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
cargo fmt --all -- --check
cargo clippy --workspace --all-targets --locked -- -D warnings
cargo test --workspace --locked
df -h . | sed 's/^/disk after tests: /'
