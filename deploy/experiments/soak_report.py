#!/usr/bin/env python3
"""The report of deploy/experiments/soak.sh: soak_report.py RUN_DIR.

Reads RUN_DIR/samples.csv (each minute, every role's RSS, open file descriptors,
threads and disk) and writes Markdown to stdout: per role and measure the range after
its warm-up and whether it stays within 10 % (threads and descriptors: 10 % + 2; disk:
within 10 % or 10 MiB of its median, since checkpoints come and go).

Warm-up: the first 5 minutes for every role; for a shard, also until its ring is full
(its checkpoint on disk holds `capacity` records of 416 bytes), because until then its
memory and checkpoint grow with what it holds, by design.
"""
import collections
import csv
import re
import statistics
import sys

RECORD_BYTES = 416  # common/src/wire/transition.rs RECORD_SIZE
WARMUP_S = 300


def main(d):
    # A process sampled as it exited reads 0 everywhere: not a measurement.
    rows = [r for r in csv.DictReader(open(f"{d}/samples.csv")) if float(r["rss_kib"]) > 0]
    config = open(f"{d}/run/config.toml").read()
    shards = config[config.index("[shards]"):]
    capacity = int(re.search(r"^capacity = (\d+)", shards, re.M).group(1))
    full_kib = 0.98 * capacity * RECORD_BYTES / 1024
    warm = {}
    for r in rows:
        role, t = r["role"], int(r["t_s"])
        if role.startswith("shard-"):
            if role not in warm and float(r["disk_kib"]) >= full_kib:
                warm[role] = max(t, WARMUP_S)
        else:
            warm.setdefault(role, WARMUP_S)
    by = collections.defaultdict(list)
    for r in rows:
        w = warm.get(r["role"])
        if w is not None and int(r["t_s"]) >= w:
            by[r["role"]].append(r)
    last = max(int(r["t_s"]) for r in rows)
    print(f"# Soak: every role each minute, {last // 60} minutes\n")
    print("| role | from minute | RSS MiB min–max | fds min–max | threads min–max | disk MiB min–max | processes seen | flat |")
    print("|---|---|---|---|---|---|---|---|")
    for role in sorted({r["role"] for r in rows}):
        rs = by.get(role, [])
        if not rs:
            print(f"| {role} | – (ring never full) | | | | | | – |")
            continue

        def rng(v, s=1):
            return f"{min(v) / s:.0f}–{max(v) / s:.0f}"

        verdict = "yes" if is_flat(rs) else "no"
        if verdict == "no":
            # Where it settles, if it does: the first minute from which the rest is flat
            # (at least 5 samples), so that a growth that stops reads apart from one that
            # does not.
            settled = next((int(r["t_s"]) for i, r in enumerate(rs)
                            if len(rs) - i >= 5 and is_flat(rs[i:])), None)
            verdict += f"; flat from minute {settled // 60}" if settled else "; never flat"
        print(f"| {role} | {warm[role] // 60} | {rng(col(rs, 'rss_kib'), 1024)} | {rng(col(rs, 'fds'))} "
              f"| {rng(col(rs, 'threads'))} | {rng(col(rs, 'disk_kib'), 1024)} | {len({r['pid'] for r in rs})} "
              f"| {verdict} |")


def col(rs, k):
    return [float(r[k]) for r in rs]


def is_flat(rs):
    """RSS within 10 %, descriptors and threads within 10 % + 2, disk within 10 % or
    10 MiB of its median."""
    flat = []
    for k in ("rss_kib", "fds", "threads"):
        v = col(rs, k)
        flat.append(max(v) <= 1.1 * min(v) + (2 if k != "rss_kib" else 0))
    disk = col(rs, "disk_kib")
    med = statistics.median(disk)
    flat.append(all(abs(x - med) <= max(0.1 * med, 10 * 1024) for x in disk))
    return all(flat)


if __name__ == "__main__":
    main(sys.argv[1])
