#!/usr/bin/env bash
# Runs every check of the project on a fresh machine: setup (idempotent), formatting,
# clippy with warnings as errors, and the whole test suite.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
# The Python package's venv with Stable-Baselines3, for its training test.
DEADEND_PYTHON_SB3=1 bash deploy/setup.sh
export PATH="$HOME/.cargo/bin:$PATH"
# A fresh clone gains nothing from incremental caches; they cost about 1 GB of disk.
if [[ -n "${CI:-}" ]]; then export CARGO_INCREMENTAL=0; fi
# In CI the build's target folder lives in the cache that already holds libtorch, keyed
# by what decides the dependencies' artefacts (Cargo.lock, the profiles, rustc), so a
# fresh clone recompiles only what its own path reaches: the workspace's crates and
# those under the patched zenoh-link-tls.
# DEADEND_TARGET_CACHE=0 builds in ./target as before.
cargo_config=()
if [[ -n "${CI:-}" && -z "${CARGO_TARGET_DIR:-}" && "${DEADEND_TARGET_CACHE:-1}" != 0 ]]; then
    key=$( { cat Cargo.lock; sed -n '/^\[profile/,$p' Cargo.toml; rustc -vV; } | sha256sum | cut -c1-16)
    targets="${DEADEND_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/deadend}/target"
    mkdir -p "$targets"
    # A new key starts from the newest older folder rather than cold: cargo's own
    # fingerprints rebuild what the change reaches (a new dependency, a new profile),
    # the key only keeps one folder per state. The others go.
    if [[ ! -d "$targets/$key" ]]; then
        newest=$(ls -1t "$targets" | head -n 1)
        if [[ -n "$newest" ]]; then mv "$targets/$newest" "$targets/$key"; fi
    fi
    find "$targets" -mindepth 1 -maxdepth 1 -type d ! -name "$key" -exec rm -rf {} +
    export CARGO_TARGET_DIR="$targets/$key"
    # Each clone's own artefacts stay behind (their names carry its path): past 8 GB
    # the folder starts again cold.
    if [[ -d "$CARGO_TARGET_DIR" ]] && (( $(du -sm "$CARGO_TARGET_DIR" | cut -f1) > 8000 )); then
        rm -rf "$CARGO_TARGET_DIR"
    fi
    # tch's build script reruns when LIBTORCH changes: give it the cache's own path,
    # the same from every clone, rather than this clone's .deps link.
    export LIBTORCH="$(readlink -f .deps/libtorch)"
    echo "test.sh: target folder $CARGO_TARGET_DIR"
    # The vendored zenoh-link-tls (Cargo.toml's [patch.crates-io]) is a path crate, which
    # cargo fingerprints by its files' mtimes, and a fresh clone's are all new: it and
    # the zenoh crates above it (113 s of compilation on the build's critical path,
    # before deadend-common can start) were rebuilt in every clone. A copy in the cache,
    # one folder per content, keeps its mtimes from run to run, and a config patch (which
    # cargo prefers to the manifest's) builds from it: the same bytes, the same crate.
    vendored=common/third_party/zenoh-link-tls
    sum=$(git ls-files -z -- "$vendored" | xargs -0 sha256sum | sha256sum | cut -c1-16)
    tls_copies="$(dirname "$targets")/zenoh-link-tls"
    if [[ ! -d "$tls_copies/$sum" ]]; then
        rm -rf "$tls_copies/.new" && mkdir -p "$tls_copies/.new"
        git ls-files -z -- "$vendored" | tar --null -T - -cf - | tar -xf - -C "$tls_copies/.new"
        mv "$tls_copies/.new/$vendored" "$tls_copies/$sum" && rm -rf "$tls_copies/.new"
    fi
    find "$tls_copies" -mindepth 1 -maxdepth 1 ! -name "$sum" -exec rm -rf {} +
    cargo_config=(--config "patch.crates-io.zenoh-link-tls.path=\"$tls_copies/$sum\"")
    echo "test.sh: zenoh-link-tls built from $tls_copies/$sum"
fi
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
# In CI the build also writes its timing report (cargo-timings/ in the target folder),
# what a shorter build starts from.
cargo test --workspace --lib --tests --benches --examples --locked --no-run ${CI:+--timings} "${cargo_config[@]}"
stage "clippy and the build"
# The Python package (common/python), built by deploy/setup.sh into its own venv: its
# tests include the byte-for-byte parity with the Rust rollout example built above, and
# deadend.benchmark's trials against those of the deadend-eval binary the tests ran.
# They need only those two binaries, so they run beside the Rust tests, not after them,
# niced so that they take the cores' idle time rather than slow the Rust tests that
# bound their stop times. SB3's training (about 110 s of one core, the longest) runs as
# a process of its own beside the others, so that it starts with them rather than last
# and is not what the run waits for after the Rust tests.
# The rollout example's binary: the build above has linked the examples already (this
# is then a no-op); across the workspace, so the features unify as in the builds above
# (`-p deadend-common` alone recompiled it: 115 s).
cargo build --workspace --examples --locked "${cargo_config[@]}"
py_logs=()
py_pids=()
for part in "--ignore=common/python/tests/test_sb3.py common/python/tests" \
    common/python/tests/test_sb3.py; do
    log=$(mktemp)
    py_logs+=("$log")
    DEADEND_ROLLOUT="${CARGO_TARGET_DIR:-target}/debug/examples/rollout" \
    DEADEND_EVAL="${CARGO_TARGET_DIR:-target}/debug/deadend-eval" \
        nice -n 10 .deps/deadend-python/bin/python -m pytest -q -p no:cacheprovider \
        --durations=5 $part > "$log" 2>&1 &
    py_pids+=($!)
done
# cargo-nextest runs each test in its own process and keeps both cores busy across test
# binaries (.config/nextest.toml); plain cargo test where it is not installed. The
# workspace has no doctests (its code blocks are text), so nothing is skipped.
rust=0
if cargo nextest --version >/dev/null 2>&1; then
    cargo nextest run --workspace --locked "${cargo_config[@]}" || rust=$?
else
    cargo test --workspace --locked "${cargo_config[@]}" || rust=$?
fi
stage "the tests"
py=0
for i in "${!py_pids[@]}"; do
    wait "${py_pids[$i]}" || py=$?
done
echo "--- the Python package's tests (common/python/tests) ---"
cat "${py_logs[@]}"
rm -f "${py_logs[@]}"
stage "the Python package's tests"
df -h . | sed 's/^/disk after tests: /'
if (( rust != 0 || py != 0 )); then
    echo "test.sh: failed (Rust tests: exit $rust, Python tests: exit $py)" >&2
    exit 1
fi
