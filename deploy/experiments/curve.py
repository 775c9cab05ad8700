#!/usr/bin/env python3
"""deploy/experiments/curve.py NAME...: the time-to-target figures of runs in runs/exp/,
from RUN/benchmark-curve.jsonl (deploy/score-checkpoints.sh: every minute's checkpoint
scored on the benchmark, for the report only) and RUN/progress.jsonl (wall time and env
steps at each checkpoint's update count). Prints, per run: the benchmark success of the
last checkpoint at or before minutes 5 and 10, and the first minute and env step count
at which a checkpoint reached 95 % and 98 %."""
import json, os, sys
root = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'runs', 'exp')

def lines(path):
    return [json.loads(l) for l in open(path) if l.strip()]

for name in sys.argv[1:]:
    run = os.path.join(root, name, 'run')
    prog = lines(os.path.join(run, 'progress.jsonl'))
    curve = lines(os.path.join(run, 'benchmark-curve.jsonl'))
    def at(updates):
        for p in prog:
            if p['updates'] >= updates:
                return p
        return prog[-1]
    points = [(at(c['updates'])['t'] / 60, at(c['updates'])['env_steps'], 100 * c['success_rate'], c['mean_collisions']) for c in curve]
    def by(minute):
        done = [p for p in points if p[0] <= minute]
        return done[-1] if done else None
    def first(level):
        hit = [p for p in points if p[2] >= level]
        return hit[0] if hit else None
    out = {'run': name}
    for m in (5, 10):
        p = by(m)
        out[f'min{m}'] = None if p is None else {'at_min': round(p[0], 1), 'success': round(p[2], 2)}
    for level in (95, 98):
        p = first(level)
        out[f'first{level}'] = None if p is None else {'min': round(p[0], 1), 'env_steps_M': round(p[1] / 1e6, 2), 'success': round(p[2], 2)}
    out['curve'] = [(round(p[0], 1), round(p[2], 1)) for p in points]
    print(json.dumps(out))
