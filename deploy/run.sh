#!/usr/bin/env bash
# The main job, for now: generate the held-out benchmark (5 × 180 instances), draw a
# few instances of each generation as SVG, write the tiled Gazebo worlds, and verify
# every instance by replaying its seed controls. Output: runs/benchmark (or $1).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
out=${1:-runs/benchmark}
bash deploy/setup.sh
export PATH="$HOME/.cargo/bin:$PATH"
cargo build --release --locked -p deadend-common --bin deadend-world
world=target/release/deadend-world
"$world" benchmark --out "$out" --svg --svg-limit 4 --sdf
"$world" verify "$out"
echo "SVG drawings: $out/generation-*/svg/   Gazebo worlds: $out/generation-*/world.sdf"
