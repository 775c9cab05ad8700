#!/usr/bin/env python3
"""The report of deploy/experiments/fan-in.sh: fan_in_report.py RUN_DIR ACTORS.

Reads RUN_DIR/samples.txt (one scrape a minute: "t role metric value") and the trainer's
progress.jsonl, and writes Markdown to stdout: per shard and minute the insert and
sample rates, the batches lost in transit (sequence gaps at the shard, of them those its
full queue dropped) and RSS; the learner's updates minute by minute (a stalled session
shows as a flat line); and the totals at the last sample taken while the shards ran.
"""
import collections
import json
import sys

RECORD_BYTES = 416  # common/src/wire/transition.rs RECORD_SIZE


def main(d, actors):
    rows = collections.defaultdict(dict)  # t -> (role, metric) -> value
    for line in open(f"{d}/samples.txt"):
        t, role, metric, v = line.split()
        rows[int(t)][(role, metric)] = float(v)

    def total(t, prefix, metric):
        return sum(v for (r, m), v in rows[t].items() if r.startswith(prefix) and m.endswith(metric))

    # Samples taken while both shards answered (the last scrape may follow their stop).
    live = [t for t in sorted(rows)
            if all((s, "deadend_replay_inserts_total") in rows[t] for s in ("shard-0", "shard-1"))]
    print(f"# Fan-in: {actors} actors into 2 shards over zenoh, one sample a minute\n")
    print("| minute | shard | stored/s | sampled/s | lost in transit (gaps, total) | of them: queue full | RSS MiB |")
    print("|---|---|---|---|---|---|---|")
    for a, b in zip(live, live[1:]):
        for s in ("shard-0", "shard-1"):
            def get(t, m):
                return rows[t].get((s, m), 0.0)
            dt = b - a
            print(f"| {round(b / 60)} | {s} "
                  f"| {(get(b, 'deadend_replay_inserts_total') - get(a, 'deadend_replay_inserts_total')) / dt:.0f} "
                  f"| {(get(b, 'deadend_replay_samples_total') - get(a, 'deadend_replay_samples_total')) / dt:.0f} "
                  f"| {get(b, 'deadend_replay_dropped_batches_total'):.0f} "
                  f"| {get(b, 'deadend_replay_queue_overflow_batches_total'):.0f} "
                  f"| {get(b, 'rss_kib') / 1024:.0f} |")

    # No stalled session: the learner's updates and the shards' stored count by minute.
    progress = [json.loads(line) for line in open(f"{d}/trainer/progress.jsonl")]
    print("\n| minute | learner updates | stored (both shards) | policy version |")
    print("|---|---|---|---|")
    for m in range(1, int(progress[-1]["t"] // 60) + 1):
        p = min(progress, key=lambda r: abs(r["t"] - 60 * m))
        print(f"| {m} | {p['updates']} | {p['stored']} | {p['policy_version']} |")

    last = live[-1]
    sent = total(last, "actor", "batches_sent_total")
    undelivered = total(last, "actor", "batches_undelivered_total")
    lost = total(last, "shard", "dropped_batches_total")
    given_up = total(last, "actor", "batches_lost_total")
    size = total(last, "shard", "deadend_replay_size")
    with_rss = [t for t in live if all((s, "rss_kib") in rows[t] for s in ("shard-0", "shard-1"))]
    rss = total(with_rss[-1], "shard", "rss_kib") / 1024 if with_rss else 0.0
    print(f"\nAt the last sample while the shards ran (minute {round(last / 60)}): the actors had sent "
          f"{sent:.0f} batches and dropped {undelivered:.0f} on purpose (back-pressure, "
          f"send_wait_max_s); the shards found {lost:.0f} lost in transit (sequence gaps): "
          f"{100 * lost / max(sent, 1):.2f} % of those sent. The actors gave up {given_up:.0f} that a "
          f"caught-up shard never stored ({100 * given_up / max(sent, 1):.2f} %; a lost batch is seen "
          f"as a gap, or given up, or both). The shards held {size:.0f} records in {rss:.0f} MiB of "
          f"RSS ({RECORD_BYTES} bytes a record: {size * RECORD_BYTES / 2**20:.0f} MiB).")
    versions = [json.loads(line) for line in open(f"{d}/actors/progress.jsonl")][-1]
    print(f"At the end the learner was at version {progress[-1]['policy_version']}; the actors "
          f"acted with {versions['actor_version_min']}–{versions['actor_version_max']}.")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
