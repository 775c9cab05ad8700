#!/usr/bin/env bash
# deploy/experiments/robot-finish.sh NAME: after run-one.sh of a real-robot run (issue 37,
# docs/experiments/2026-12-23-robot.md), every step its report has, in this order: the
# final selection (select.txt: the worse of the ideal robot and the robot the evaluator
# recorded, on the selection slice), then, for the report only, the chosen checkpoint on
# the held-out benchmark on the ideal robot (bench-ideal/) and under the `robot` profile
# (bench-robot/), every real-robot condition one at a time and the whole profile on the
# sweep slice (sweep/, sweep-robot/: 300 instances a point) and the clearance tiers
# (sweep-clearance/: 300 a tier). Nothing here feeds back into the choice. Makes
# runs/benchmark and runs/benchmark-sweep when they are missing. BIN names the binaries
# (default target/release); every command and its seconds go to
# runs/exp/NAME/finish-commands.txt.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
name=${1:?usage: deploy/experiments/robot-finish.sh NAME}
bin=${BIN:-target/release}
dir=runs/exp/$name
ckpt=$dir/run/learner
[[ -d "$ckpt" ]] || { echo "no $ckpt: run run-one.sh first" >&2; exit 2; }
step() {
    local t0=$SECONDS
    echo "$*" >> "$dir/finish-commands.txt"
    "$@"
    echo "# $((SECONDS - t0)) s" >> "$dir/finish-commands.txt"
}
[[ -d runs/benchmark ]] || step "$bin/deadend-world" benchmark --out runs/benchmark
[[ -d runs/benchmark-sweep ]] || step "$bin/deadend-world" benchmark --sweep --out runs/benchmark-sweep
step "$bin/deadend-eval" select "$ckpt" > "$dir/select.txt" 2>&1
run() { step "$bin/deadend-eval" run --method sac --checkpoint "$ckpt" --pick best \
    --benchmark runs/benchmark --no-progress "$@"; }
run --out "$dir/bench-ideal" > /dev/null 2>&1
run --conditions robot --out "$dir/bench-robot" > /dev/null 2>&1
sweep() { step "$bin/deadend-eval" sweep "$@" --method sac --checkpoint "$ckpt" --pick best --no-progress; }
sweep --benchmark runs/benchmark --per-cell 10 --out "$dir/sweep" > /dev/null 2>&1
sweep robot --benchmark runs/benchmark --per-cell 10 --out "$dir/sweep-robot" > /dev/null 2>&1
sweep clearance --benchmark runs/benchmark-sweep --out "$dir/sweep-clearance" > /dev/null 2>&1
grep -A8 '^| checkpoint' "$dir/select.txt"
