#!/usr/bin/env bash
# deploy/score-checkpoints.sh RUN_DIR [BENCHMARK_DIR]: scores every checkpoint of a
# finished run (RUN_DIR/learner/step-*) on the held-out benchmark (default
# runs/benchmark), for the report only: the time-to-target curve. Nothing here feeds
# back into training or the choice of checkpoint (that is the validation slice's job).
# Writes RUN_DIR/benchmark-curve.jsonl (one line per checkpoint: updates, success rate,
# mean collisions, mean steps of successful episodes) and redraws the curves
# (RUN_DIR/curves-benchmark.png). BIN names the binaries (default target/release).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
run=${1:?usage: deploy/score-checkpoints.sh RUN_DIR [BENCHMARK_DIR]}
bench=${2:-runs/benchmark}
bin=${BIN:-target/release}
[[ -d "$run/learner" ]] || { echo "no $run/learner: not a run folder" >&2; exit 2; }
[[ -d "$bench" ]] || { echo "no benchmark at $bench (deadend-world benchmark --out $bench)" >&2; exit 2; }
out="$run/benchmark-curve.jsonl"
: > "$out"
for ckpt in "$run"/learner/step-*/; do
    ckpt=${ckpt%/}
    [[ -f "$ckpt/meta.json" ]] || continue
    updates=$((10#${ckpt##*step-}))
    tmp=$(mktemp -d)
    "$bin/deadend-eval" run --method sac --checkpoint "$ckpt" --benchmark "$bench" \
        --out "$tmp" --no-progress > /dev/null 2>&1
    awk -F, -v u="$updates" 'NR > 1 { n++; s += $8; c += $12; if ($8 == 1) { ss += $11; k++ } }
        END { printf "{\"updates\":%d,\"success_rate\":%.6f,\"mean_collisions\":%.6f,\"mean_success_steps\":%.3f,\"trials\":%d}\n",
              u, s / n, c / n, (k ? ss / k : 0), n }' "$tmp/trials.csv" >> "$out"
    rm -rf "$tmp"
    tail -1 "$out"
done
"$bin/deadend-plot" "$run"
