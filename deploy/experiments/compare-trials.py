"""Compares two deadend-eval trials.csv trial by trial (same method and scenario): how
many differ, in what, and the aggregate of each. `python3 deploy/experiments/compare-trials.py OLD/trials.csv NEW/trials.csv [-v]`."""
import csv, sys
def load(p):
    return {(r['method'], r['scenario']): r for r in csv.DictReader(open(p))}
a, b = load(sys.argv[1]), load(sys.argv[2])
assert a.keys() == b.keys(), "different trials"
same = outcome = 0
rows = []
for k in sorted(a):
    x, y = a[k], b[k]
    fields = ('success', 'crashed', 'truncated', 'steps', 'collisions')
    if all(x[f] == y[f] for f in fields):
        same += 1
        continue
    if x['success'] != y['success'] or x['crashed'] != y['crashed'] or x['truncated'] != y['truncated']:
        outcome += 1
    rows.append((k, [(f, x[f], y[f]) for f in fields if x[f] != y[f]], x['tier'], x['style'], x['exit']))
n = len(a)
def rate(d): return 100 * sum(int(r['success']) for r in d.values()) / len(d)
def mean(d, f, ok=False):
    v = [float(r[f]) for r in d.values() if not ok or r['success'] == '1']
    return sum(v) / len(v)
print(f"{n} trials: {same} identical in outcome, steps and collisions; {n-same} differ, {outcome} in outcome")
print(f"success {rate(a):.2f} -> {rate(b):.2f} %; steps (successful) {mean(a,'steps',True):.1f} -> {mean(b,'steps',True):.1f}; collisions {mean(a,'collisions'):.3f} -> {mean(b,'collisions'):.3f}")
print(f"planning ms mean {mean(a,'planning_ms_mean'):.3f} -> {mean(b,'planning_ms_mean'):.3f}")
for k, d, tier, style, exit in rows:
    if any(f in ('success','crashed','truncated') for f, _, _ in d) or '-v' in sys.argv:
        print(k[1], tier, style, exit, d)
