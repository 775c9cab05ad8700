#!/usr/bin/env bash
# deploy/experiments/fan-in.sh NAME ACTORS SECONDS [PACE]: fan-in at scale (issue 39, Deliver 4,
# docs/experiments/2026-12-24-chaos.md) into runs/exp/NAME. Two hosts as Linux network
# namespaces on one bridge (10.231.S.0/24, nothing else reachable): `trainer` runs the
# zenoh router, both shards and the learner; `actors` runs ACTORS actors of one env
# each, every batch over zenoh through the router. No evaluator (it would only compete
# for the two cores). The trainer's budget is SECONDS plus 3 s an actor, the time the
# fleet takes to start them one after another. Each minute the script scrapes every shard's and actor's
# /metrics inside its namespace and the shards' RSS, into NAME/samples.jsonl; at the
# end NAME/report.md: per shard the insert and sample rates, the batches lost in transit
# (sequence gaps at the shard) against the batches the actors dropped on purpose after
# send_wait_max_s (back-pressure), and RSS over time. Needs root and iproute2.
# PACE: each actor's env steps a second at most ([actors] max_steps_per_s; none: unpaced).
# Run from the repository root; BIN names the binaries (default target/release).
set -uo pipefail
name=$1
actors=$2
seconds=$3
pace=${4:-}
budget=$((seconds + 3 * actors))
bin=$(realpath "${BIN:-target/release}")
dir=runs/exp/$name
mkdir -p "$dir"
dir=$(realpath "$dir")
tag=fi$(($$ % 10000))
sub=$((10 + $$ % 240))
sw=$tag-sw
hosts=("$tag-trainer" "$tag-actors")
cleanup() {
    for p in "${pids[@]:-}"; do kill -TERM -- "-$p" 2>/dev/null; done
    sleep 5
    for p in "${pids[@]:-}"; do kill -KILL -- "-$p" 2>/dev/null; done
    for ns in "${hosts[@]}" "$sw"; do ip netns delete "$ns" 2>/dev/null; done
}
trap cleanup EXIT
trap 'exit 1' INT TERM
ip netns add "$sw"
ip -n "$sw" link add br0 type bridge
ip -n "$sw" link set br0 up
for i in 0 1; do
    ns=${hosts[$i]}
    ip netns add "$ns"
    ip -n "$sw" link add "${tag}h$i" type veth peer name "${tag}s$i"
    ip -n "$sw" link set "${tag}h$i" netns "$ns"
    ip -n "$sw" link set "${tag}s$i" master br0
    ip -n "$sw" link set "${tag}s$i" up
    ip -n "$ns" link set lo up
    ip -n "$ns" link set "${tag}h$i" name eth0
    ip -n "$ns" addr add "10.231.$sub.$((i + 1))/24" dev eth0
    ip -n "$ns" link set eth0 up
done
a0=10.231.$sub.1
a1=10.231.$sub.2
list=$(seq -s, 0 $((actors - 1)))
# An overlay of the main job's fleet file: the keys this study changes.
cat > "$dir/fleet.toml" <<EOF
extends = "$(realpath deploy/local.toml)"
namespace = "fan-in-$$"
[budget]
seconds = $budget
[actors]
count = $actors
envs = 1
record_every = 0
${pace:+max_steps_per_s = $pace}
[actors.pool]
size = 16                       # the fleet starts actors one after another: a small pool
                                # each keeps 128 of them from taking minutes to come up
[evaluator]
enabled = false
[network]
router = "tcp/$a0:7447"
[[network.hosts]]
name = "trainer"
address = "$a0"
roles = ["router", "shards", "learner"]
[[network.hosts]]
name = "actors"
address = "$a1"
actors = [$list]
EOF
git rev-parse HEAD > "$dir/commit.txt"
pids=()
start() { # host index, host name
    echo "ip netns exec ${hosts[$1]} $bin/deadend-fleet run --config $dir/fleet.toml --host $2 --run-dir $dir/$2 --bin-dir $bin --no-progress" >> "$dir/command.txt"
    setsid ip netns exec "${hosts[$1]}" "$bin/deadend-fleet" run --config "$dir/fleet.toml" \
        --host "$2" --run-dir "$dir/$2" --bin-dir "$bin" --no-progress > "$dir/$2.log" 2>&1 &
    pids+=($!)
}
start 0 trainer
until [ -s "$dir/trainer/progress.jsonl" ]; do sleep 1; done
start 1 actors
# One sample a minute: every role's counters and the shards' RSS.
scrape() { # netns, run folder, role prefix
    python3 - "$2/prometheus-targets.json" "$3" <<'PY' | while read -r role addr; do
import json, sys
# The actors' host writes its targets as its roles start: none yet is no sample, not an error.
try:
    targets = json.load(open(sys.argv[1]))
except (OSError, ValueError):
    targets = []
for t in targets:
    for a in t["targets"]:
        if t["labels"]["instance_name"].startswith(sys.argv[2]):
            print(t["labels"]["instance_name"], a)
PY
        ip netns exec "$1" curl -s --max-time 5 "http://$addr/metrics" |
            awk -v role="$role" '{n = $1; sub(/\{.*/, "", n)}
                n ~ /^deadend_(replay_(inserts_total|samples_total|dropped_batches_total|queue_overflow_batches_total|size)|actor_batches_(sent|undelivered|lost)_total)$/ {print role, n, $NF}'
    done
}
t0=$(date +%s)
: > "$dir/samples.txt"
while kill -0 "${pids[0]}" 2>/dev/null && [ $(($(date +%s) - t0)) -lt $((budget + 120)) ]; do
    sleep 60 & wait $! # in the background, so that INT and TERM reach the cleanup at once
    t=$(($(date +%s) - t0))
    { scrape "${hosts[0]}" "$dir/trainer" shard; scrape "${hosts[1]}" "$dir/actors" actor; } | sed "s/^/$t /" >> "$dir/samples.txt"
    for i in 0 1; do
        pid=$(pgrep -f -- "$dir/trainer/roles/shard-$i.toml" | head -1)
        [ -n "$pid" ] && echo "$t shard-$i rss_kib $(awk '/VmRSS/{print $2}' "/proc/$pid/status")" >> "$dir/samples.txt"
    done
done
wait "${pids[0]}"
python3 "$(dirname "$0")/fan_in_report.py" "$dir" "$actors" > "$dir/report.md"
cat "$dir/report.md"
