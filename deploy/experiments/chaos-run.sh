#!/usr/bin/env bash
# deploy/experiments/chaos-run.sh NAME SEED [KILL_AT_S]: the main job (its budget) under
# chaos (issue 39, docs/experiments/2026-12-24-chaos.md) into runs/exp/NAME: the fleet of
# deploy/experiments/c-ledger.toml (the shards' write-ahead log and ledger on) with
# `--chaos SEED --seed SEED`, and once, KILL_AT_S seconds in (default: drawn from the
# seed, 300-779 s), the supervisor itself killed with SIGKILL, as a crashed host
# supervisor would be. The kernel stops its children (PR_SET_PDEATHSIG); the script then
# starts the same command again on the same run folder, which resumes it (the learner from
# its newest checkpoint) for the rest of the budget. The kill and the time until the
# resumed fleet reported progress again go into the run's chaos.jsonl and restarts.jsonl,
# so `deadend-fleet chaos-report RUN` tables it beside the schedule's kills.
# Run from the repository root; BIN names the binaries (default target/release).
set -uo pipefail
name=$1
seed=$2
kill_at=${3:-$((300 + (seed * 211 + 97) % 480))}
bin=${BIN:-target/release}
cfg=deploy/experiments/c-ledger.toml
dir=runs/exp/$name
run=$dir/run
mkdir -p "$dir"
cp "$cfg" "$dir/fleet.toml"
# Both starts run one resolved copy: the second must not read files edited since the first.
"$bin/deadend-fleet" print-config --config "$cfg" > "$dir/resolved.toml"
cfg=$dir/resolved.toml
# The main job's budget, as the resolved file states it (1,800 s since 4f71879).
budget=$(sed -n '/^\[budget\]/,/^\[/s/^seconds = \([0-9]*\).*/\1/p' "$cfg" | head -n 1)
budget=${budget:-1800}
git rev-parse HEAD > "$dir/commit.txt"
git diff --stat >> "$dir/commit.txt"
# The clock alone ends a chaos run (`--env-steps none`): the resumed fleet counts its env
# steps afresh, and the kills cost time, not data.
fleet() {
    echo "$bin/deadend-fleet run --config $cfg --run-dir $run --no-progress --chaos $seed --seed $seed --env-steps none --seconds $1" >> "$dir/command.txt"
    "$bin/deadend-fleet" run --config "$cfg" --run-dir "$run" --no-progress \
        --chaos "$seed" --seed "$seed" --env-steps none --seconds "$1" >> "$dir/fleet.log" 2>&1 &
    pid=$!
}
# The run's own clock: the newest progress sample's t (a resumed run goes on from it).
run_clock() { tail -n 1 "$run/progress.jsonl" 2>/dev/null | sed -n 's/.*"t":\([0-9.]*\).*/\1/p'; }
lines() { wc -l < "$run/progress.jsonl" 2>/dev/null || echo 0; }
mine() { pgrep -fc -- "$run/roles/"; }

fleet "$budget"
started=$(date +%s)
sleep "$kill_at"
t_kill=$(run_clock)
kill -9 "$pid"
wait "$pid" 2>/dev/null
killed=$(date +%s.%N)
echo "{\"t_s\":${t_kill:-0},\"role\":\"deadend-fleet\",\"kind\":\"supervisor\",\"pid\":$pid}" >> "$run/chaos.jsonl"
# Its children stop on their own (SIGTERM from the kernel, then their own shutdown).
for _ in $(seq 1 120); do
    [ "$(mine)" -eq 0 ] && break
    sleep 1
done
left=$(mine)
echo "after the supervisor's kill: $left processes of the run left after $(($(date +%s) - ${killed%.*})) s" >> "$dir/fleet.log"
before=$(lines)
fleet $((budget - $(date +%s) + started))
until [ "$(lines)" -gt "$before" ] || ! kill -0 "$pid" 2>/dev/null; do sleep 0.2; done
down=$(echo "$(date +%s.%N) - $killed" | bc)
echo "{\"t_s\":${t_kill:-0},\"role\":\"deadend-fleet\",\"down_s\":$down}" >> "$run/restarts.jsonl"
wait "$pid"
echo "rc=$?" >> "$dir/fleet.log"
