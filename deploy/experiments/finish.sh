#!/usr/bin/env bash
# deploy/experiments/finish.sh NAME: after run-one.sh, the steps every run in the README
# had: the final selection (select.txt), then, for the report only, the chosen
# checkpoint on the held-out benchmark (bench-best/) and every minute's checkpoint on it
# (run/benchmark-curve.jsonl, the time-to-target curve). Nothing here feeds back into
# the choice: the selection has been made before the benchmark runs. BIN names the
# binaries (default target/release).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
name=${1:?usage: deploy/experiments/finish.sh NAME}
dir=runs/exp/$name
bin=${BIN:-target/release}
[[ -d "$dir/run/learner" ]] || { echo "no $dir/run/learner: run run-one.sh first" >&2; exit 2; }
"$bin/deadend-eval" select "$dir/run/learner" > "$dir/select.txt" 2>&1
"$bin/deadend-eval" run --method sac --checkpoint "$dir/run/learner" --pick best \
    --benchmark runs/benchmark --out "$dir/bench-best" --no-progress > /dev/null 2>&1
BIN=$bin deploy/score-checkpoints.sh "$dir/run" > /dev/null
grep -A8 '^| checkpoint' "$dir/select.txt"
