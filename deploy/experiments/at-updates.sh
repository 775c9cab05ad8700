#!/usr/bin/env bash
# deploy/experiments/at-updates.sh NAME UPDATES: a finished real-robot run (issue 37) scored
# as if it had stopped at UPDATES learner updates, for comparing runs whose learners ran at
# different speeds: runs/exp/NAME/at-UPDATES/run/learner links the run's checkpoints of at most
# UPDATES updates, and robot-finish.sh's selection, benchmarks and sweeps run on that folder
# (the selection's top 5 by validation among them; report only, as there). BIN names the
# binaries (default target/release). Then `python3 deploy/experiments/robot_row.py
# NAME/at-UPDATES` prints its row.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
name=${1:?usage: deploy/experiments/at-updates.sh NAME UPDATES}
limit=${2:?usage: deploy/experiments/at-updates.sh NAME UPDATES}
src=runs/exp/$name/run/learner
[[ -d "$src" ]] || { echo "no $src" >&2; exit 2; }
out=runs/exp/$name/at-$limit
rm -rf "$out"
mkdir -p "$out/run/learner"
n=0
for d in "$src"/step-*; do
    u=$((10#${d##*/step-}))
    if (( u <= limit )); then
        ln -s "$(realpath "$d")" "$out/run/learner/${d##*/}"
        n=$((n + 1))
    fi
done
(( n > 0 )) || { echo "no checkpoint of at most $limit updates in $src" >&2; exit 2; }
echo "$0 $*" > "$out/command.txt"
deploy/experiments/robot-finish.sh "$name/at-$limit"
