#!/usr/bin/env bash
# deploy/experiments/soak.sh NAME: the long-run resources soak (issue 39, Deliver 5) into
# runs/exp/NAME: the fleet of deploy/experiments/s-soak.toml (30 minutes, checkpoints 10x
# as often as the default, the retention rule on), and each minute, for every role's
# process and the supervisor's, its RSS, open file descriptors and threads, and the disk of the run folder's
# parts (learner checkpoints, each shard's checkpoint and log), into NAME/samples.csv.
# NAME/report.md (deploy/experiments/soak_report.py) then says, per role and measure,
# the range after the warm-up (minute 5 on; a shard's once its ring is full) and whether
# it stays within 10 % (disk: within 10 % or 10 MiB of its median, since checkpoints come
# and go). Not in CI. BIN names the binaries (default target/release).
set -uo pipefail
name=$1
bin=${BIN:-target/release}
cfg=deploy/experiments/s-soak.toml
dir=runs/exp/$name
run=$dir/run
mkdir -p "$dir"
cp "$cfg" "$dir/fleet.toml"
git rev-parse HEAD > "$dir/commit.txt"
echo "$bin/deadend-fleet run --config $cfg --run-dir $run --no-progress" > "$dir/command.txt"
"$bin/deadend-fleet" run --config "$cfg" --run-dir "$run" --no-progress > "$dir/fleet.log" 2>&1 &
pid=$!
echo "t_s,role,pid,rss_kib,fds,threads,disk_kib" > "$dir/samples.csv"
t0=$(date +%s)
while kill -0 "$pid" 2>/dev/null; do
    sleep 60
    t=$(($(date +%s) - t0))
    # The supervisor (deadend-fleet itself) and every role it started.
    for spec in supervisor "$run"/roles/*.toml; do
        if [ "$spec" = supervisor ]; then
            role=supervisor p=$pid
        else
            role=$(basename "$spec" .toml)
            p=$(pgrep -f -- "$spec" | head -1)
        fi
        [ -z "$p" ] && continue
        rss=$(awk '/^VmRSS/{print $2}' "/proc/$p/status" 2>/dev/null)
        threads=$(awk '/^Threads/{print $2}' "/proc/$p/status" 2>/dev/null)
        fds=$(ls "/proc/$p/fd" 2>/dev/null | wc -l)
        case $role in
            learner) disk=$(du -sk "$run/learner" 2>/dev/null | cut -f1) ;;
            shard-*) disk=$(du -sk "$run/$role" 2>/dev/null | cut -f1) ;;
            *) disk=0 ;;
        esac
        echo "$t,$role,$p,${rss:-0},$fds,${threads:-0},${disk:-0}" >> "$dir/samples.csv"
    done
done
wait "$pid"
echo "rc=$?" >> "$dir/fleet.log"
python3 "$(dirname "$0")/soak_report.py" "$dir" > "$dir/report.md"
cat "$dir/report.md"
