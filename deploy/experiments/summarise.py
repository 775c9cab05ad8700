#!/usr/bin/env python3
"""deploy/experiments/summarise.py NAME [LIMIT_S]: one README row from runs/exp/NAME: per run, the checkpoint the validation slice
chooses (within the first LIMIT seconds for ablations), its benchmark score (from
bench-best/trials.csv, computed by deadend-eval), and the time-to-target from
benchmark-curve.jsonl when it exists."""
import csv, json, os, sys, subprocess
root = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'runs', 'exp')

def progress(run):
    return [json.loads(l) for l in open(os.path.join(run, 'progress.jsonl')) if l.strip()]

def locate(prog, updates):
    for p in prog:
        if p['updates'] >= updates:
            return p
    return prog[-1]

def history(run):
    return [json.loads(l) for l in open(os.path.join(run, 'eval', 'history.jsonl')) if l.strip()]

def best(run, limit=None):
    prog = progress(run)
    cands = []
    for h in history(run):
        at = locate(prog, h['updates'])
        if limit is not None and at['t'] > limit:
            continue
        cands.append((h['success_rate'], -h['mean_collisions'], -h['mean_steps'], h['updates'], h['checkpoint'], at['t']))
    return max(cands) if cands else None

def bench(ckpt, out):
    if not os.path.exists(os.path.join(out, 'trials.csv')):
        subprocess.run(['target/release/deadend-eval', '--method', 'sac', '--checkpoint', ckpt,
                        '--benchmark', 'runs/benchmark', '--out', out, '--no-progress'],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rows = list(csv.DictReader(open(os.path.join(out, 'trials.csv'))))
    n = len(rows)
    succ = [r for r in rows if r['success'] == '1']
    hard = [r for r in rows if r['tier'] == 'hard']
    return dict(success=100 * len(succ) / n, collisions=sum(int(r['collisions']) for r in rows) / n,
                steps=sum(int(r['steps']) for r in succ) / max(1, len(succ)),
                hard=100 * sum(r['success'] == '1' for r in hard) / max(1, len(hard)), n=n)

def summary(run):
    return json.load(open(os.path.join(run, 'summary.json')))

if __name__ == '__main__':
    limit = float(sys.argv[2]) if len(sys.argv) > 2 else None
    name = sys.argv[1]
    run = os.path.join(root, name, 'run')
    b = best(run, limit)
    tag = 'bench-best' if limit is None else f'bench-best-{int(limit)}s'
    r = bench(b[4], os.path.join(root, name, tag))
    s = summary(run)
    print(json.dumps(dict(run=name, limit=limit, val=100 * b[0], val_collisions=-b[1], ckpt=b[4], at_min=b[5] / 60,
                          updates=s['updates'], ups=s['updates_per_second'], env_steps=s['env_steps'],
                          tier_changes=s['tier_changes'], **r)))
