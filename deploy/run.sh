#!/usr/bin/env bash
# The main job: generate and verify the held-out benchmark (5 × 180 instances, SVGs,
# Gazebo worlds) into runs/benchmark; train with the local fleet of deploy/local.toml
# (2 shards, the learner, 2 actors, the checkpoint evaluator) from an empty run folder
# until its budget is spent (4.8 M env steps, at most 30 minutes); then choose the best checkpoint (the top five
# by the evaluator's validation score, scored again on a larger training-stream slice;
# never by the benchmark) and evaluate it against the baselines on the benchmark and
# print the table, then the same under the `robot` profile.
#
#   deploy/run.sh                 train, then evaluate
#   deploy/run.sh --quick         a few-minute training budget
#   deploy/run.sh --pretrained    no training: evaluate the committed policy
#                                 (deploy/pretrained/, docs/results.md "The shipped policy")
# Other flags go to deadend-fleet, e.g. `--seed 1` or `--seconds 600`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
pretrained=false
fleet_args=()
for a in "$@"; do
    case "$a" in
        --pretrained) pretrained=true ;;
        *) fleet_args+=("$a") ;;
    esac
done
# The main job runs no Python of its own: the package (docs/python.md) is not built here.
DEADEND_PYTHON=0 bash deploy/setup.sh
export PATH="$HOME/.cargo/bin:$PATH"
# The fleet profile (Cargo.toml): optimised, without fat LTO's one-unit links, and the
# evaluator without tract (its `onnx` feature: the main job runs no ONNX file), so that a
# cold build takes about half as long as `--release` (docs/architecture.md "The build").
cargo build --profile fleet --locked -p deadend-common -p deadend-replay -p deadend-learner \
    -p deadend-actor -p deadend-eval -p deadend-fleet --bins \
    --no-default-features --features deadend-eval/net
bin=target/fleet
bench=runs/benchmark
world=$bin/deadend-world
"$world" benchmark --out "$bench" --svg --svg-limit 4 --sdf
"$world" verify "$bench"
echo "SVG drawings: $bench/generation-*/svg/   Gazebo worlds: $bench/generation-*/world.sdf"
if $pretrained; then
    checkpoint=deploy/pretrained
    out=runs/pretrained/eval-benchmark
else
    run_dir=runs/local
    # Training starts from an empty run folder: a previous run is kept beside it (a
    # folder with checkpoints would otherwise be resumed).
    if [[ -e "$run_dir" ]]; then
        kept="$run_dir.$(date +%Y%m%d-%H%M%S)"
        mv "$run_dir" "$kept"
        echo "previous run folder moved to $kept"
    fi
    "$bin"/deadend-fleet --config deploy/local.toml --run-dir "$run_dir" \
        ${fleet_args[@]+"${fleet_args[@]}"}
    checkpoint="$run_dir/learner"
    out="$run_dir/eval-benchmark"
    # The final choice: the checkpoints the evaluator's validation slice ranks highest,
    # scored again on a larger slice of the training stream (docs/eval.md).
    "$bin"/deadend-eval select "$checkpoint"
fi
"$bin"/deadend-eval run --method sac,hybrid-astar,hybrid-astar-oracle,teb,ftg,ftg-goal,seed-replay \
    --checkpoint "$checkpoint" --pick best \
    --benchmark "$bench" --out "$out" --compare-paper --no-progress
# The same instances on a real robot: every condition of the `robot` profile at once
# (docs/simulator.md "The robot profile"), for the policy and every planner alike.
"$bin"/deadend-eval run --method sac,hybrid-astar,hybrid-astar-oracle,teb,ftg-goal \
    --checkpoint "$checkpoint" --pick best --conditions robot \
    --benchmark "$bench" --out "$out-robot" --no-progress
