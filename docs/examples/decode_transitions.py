#!/usr/bin/env python3
"""Subscribe to a live deadend transition stream over zenoh and decode it with NumPy.

An independent reader of the layout in docs/wire.md: it shares no code with the Rust
side. The Rust test `python_interop` runs it against a live publisher.

    decode_transitions.py --connect tcp/127.0.0.1:7447 --key deadend/transitions/0 --batches 5

Prints one JSON object: batches and records decoded, and a few fields per batch.
"""
import argparse
import json

import numpy as np
import zenoh

HEADER = 24
RECORD = np.dtype([
    ("episode_id", "<u8"), ("policy_version", "<u8"), ("actor_id", "<u4"),
    ("env_id", "<u4"), ("step", "<u4"), ("obs", "<f4", 46), ("action", "<f4", 2),
    ("reward", "<f4"), ("next_obs", "<f4", 46), ("terminated", "u1"),
    ("truncated", "u1"), ("privileged", "u1", 6),
])
assert RECORD.itemsize == 416


def decode(batch: bytes):
    """Header checks first: a batch of another layout is refused, never misread."""
    if len(batch) < HEADER or batch[:8] != b"DEADTRNS":
        raise ValueError("not a deadend transition batch")
    version, obs_dim, action_dim, record_size = np.frombuffer(batch, "<u2", 4, 8)
    count, seq = np.frombuffer(batch, "<u4", 2, 16)
    if version not in (3, 4) or (obs_dim, action_dim, record_size) != (46, 2, 416):
        raise ValueError(f"layout {version, obs_dim, action_dim, record_size} is not schema 3 or 4")
    if len(batch) != HEADER + 416 * int(count):
        raise ValueError("length does not match the header's count")
    return int(seq), np.frombuffer(batch, RECORD, int(count), HEADER)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", required=True, help="zenoh endpoint of the publisher")
    ap.add_argument("--key", required=True, help="topic, e.g. deadend/transitions/0")
    ap.add_argument("--batches", type=int, default=5, help="batches to decode, then exit")
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds to wait per batch")
    a = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    out = {"batches": 0, "records": 0, "seqs": [], "first": None, "obs0_sum": 0.0,
           "actions": [], "refused": 0}
    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(a.key)
        while out["batches"] < a.batches:
            sample = sub.recv()
            try:
                seq, recs = decode(sample.payload.to_bytes())
            except ValueError:
                out["refused"] += 1
                continue
            out["batches"] += 1
            out["records"] += len(recs)
            out["seqs"].append(seq)
            out["obs0_sum"] += float(recs["obs"][:, 0].astype(np.float64).sum())
            out["actions"].append(recs["action"][0].tolist())
            if out["first"] is None:
                r = recs[0]
                out["first"] = {k: (r[k].tolist() if hasattr(r[k], "tolist") else r[k])
                                for k in ("episode_id", "policy_version", "actor_id",
                                          "env_id", "step", "reward", "terminated",
                                          "truncated")}
                out["first"]["next_obs"] = r["next_obs"].tolist()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
