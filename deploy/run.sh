#!/usr/bin/env bash
# The main job: generate and verify the held-out benchmark (5 × 180 instances, SVGs,
# Gazebo worlds) into runs/benchmark; train with the local fleet of deploy/local.toml
# (2 shards, the learner, 2 actors, the checkpoint evaluator) until its budget is spent;
# then evaluate the newest checkpoint against the baselines on the benchmark and print
# the table. Flags go to deadend-fleet, e.g. `deploy/run.sh --quick` (a few minutes).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash deploy/setup.sh
export PATH="$HOME/.cargo/bin:$PATH"
cargo build --release --locked -p deadend-common -p deadend-replay -p deadend-learner \
    -p deadend-actor -p deadend-fleet --bins
bench=runs/benchmark
world=target/release/deadend-world
"$world" benchmark --out "$bench" --svg --svg-limit 4 --sdf
"$world" verify "$bench"
echo "SVG drawings: $bench/generation-*/svg/   Gazebo worlds: $bench/generation-*/world.sdf"
run_dir=runs/local
target/release/deadend-fleet --config deploy/local.toml --run-dir "$run_dir" "$@"
target/release/deadend-eval --method sac,hybrid-astar,hybrid-astar-oracle,teb,ftg,ftg-goal,seed-replay \
    --checkpoint "$run_dir/learner" \
    --benchmark "$bench" --out "$run_dir/eval-benchmark" --compare-paper --no-progress
