#!/usr/bin/env bash
# deploy/experiments/run-one.sh NAME FLEET_TOML [deadend-fleet flags...]: one training
# run into runs/exp/NAME, with its fleet file, command and commit kept there. Run from
# the repository root after `cargo build --release`.
set -euo pipefail
name=$1; cfg=$2; shift 2
dir=runs/exp/$name
mkdir -p "$dir"
cp "$cfg" "$dir/fleet.toml"
echo "target/release/deadend-fleet --config $dir/fleet.toml --run-dir $dir/run --no-progress $*" > "$dir/command.txt"
git rev-parse HEAD > "$dir/commit.txt"; git diff --stat >> "$dir/commit.txt"
target/release/deadend-fleet --config "$dir/fleet.toml" --run-dir "$dir/run" --no-progress "$@" > "$dir/fleet.log" 2>&1
echo "rc=$?" >> "$dir/fleet.log"
