#!/usr/bin/env bash
# deploy/experiments/run-one.sh NAME FLEET_TOML [deadend-fleet flags...]: one training
# run into runs/exp/NAME, with its fleet file, command and commit kept there; the fleet
# writes the fully resolved config into runs/exp/NAME/run/config.toml (re-run it with
# `deadend-fleet --config runs/exp/NAME/run/config.toml --run-dir NEW`). Run from the
# repository root after `cargo build --release` (BIN=target/debug runs the debug build).
set -euo pipefail
name=$1; cfg=$2; shift 2
bin=${BIN:-target/release}
dir=runs/exp/$name
mkdir -p "$dir"
cp "$cfg" "$dir/fleet.toml"
# The file is run where it is, so that its `extends` path resolves; the copy is the record.
echo "$bin/deadend-fleet --config $cfg --run-dir $dir/run --no-progress $*" > "$dir/command.txt"
git rev-parse HEAD > "$dir/commit.txt"; git diff --stat >> "$dir/commit.txt"
"$bin/deadend-fleet" --config "$cfg" --run-dir "$dir/run" --no-progress "$@" > "$dir/fleet.log" 2>&1
echo "rc=$?" >> "$dir/fleet.log"
