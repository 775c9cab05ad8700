#!/usr/bin/env python3
"""deploy/experiments/robot_row.py NAME...: one row per run of the real-robot study
(docs/experiments/2026-12-23-robot.md) from what run-one.sh and robot-finish.sh left in
runs/exp/NAME: updates, the final selection (worse of the two robots), the held-out
benchmark on the ideal robot and under the `robot` profile (success %, collisions), and
the sweep slice's values the study's tables quote. Reads files only; prints a Markdown
table (a missing file gives a dash, so a run still finishing prints what it has)."""
import csv
import glob
import json
import os
import re
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', 'runs', 'exp')


def updates(run):
    try:
        with open(os.path.join(run, 'run', 'summary.json')) as f:
            s = json.load(f)
    except OSError:
        # An at-updates.sh folder: no summary, its newest linked checkpoint instead.
        linked = glob.glob(os.path.join(run, 'run', 'learner', 'step-*'))
        steps = [int(os.path.basename(d)[len('step-'):]) for d in linked]
        return f'≤ {max(steps):,}' if steps else '–'
    u = s.get('updates')
    return f'{u:,}' if isinstance(u, int) else '–'


def selection(run):
    """The chosen row of select.txt: selection % (worse of two), ideal %, robot %."""
    try:
        text = open(os.path.join(run, 'select.txt')).read()
    except OSError:
        return '–'
    for line in text.splitlines():
        if line.startswith('| step-') and '**yes**' in line:
            cells = [c.strip() for c in line.strip('|').split('|')]
            pct = lambda c: c.split()[0]
            return f'{pct(cells[3])} ({pct(cells[4])} / {pct(cells[5])})'
    return '–'


def bench(run, which):
    path = os.path.join(run, which, 'trials.csv')
    try:
        rows = list(csv.DictReader(open(path)))
    except OSError:
        return '–'
    rows = [r for r in rows if r['method'] == 'sac']
    if not rows:
        return '–'
    ok = sum(int(r['success']) for r in rows)
    coll = sum(float(r['collisions']) for r in rows) / len(rows)
    return f'{100 * ok / len(rows):.2f} ({coll:.2f})'


def sweep(run, folder):
    """{(condition, value): success %} of one sweep folder's sweep.csv."""
    try:
        rows = list(csv.DictReader(open(os.path.join(run, folder, 'sweep.csv'))))
    except OSError:
        return {}
    return {(r['condition'], r['value']): 100 * float(r['success_rate'])
            for r in rows if r['method'] == 'sac'}


def values(table, condition, keys):
    got = [table.get((condition, k)) for k in keys]
    return ' / '.join('–' if g is None else f'{g:.1f}' for g in got)


COLUMNS = ['run', 'updates', 'selection (ideal / robot)', 'bench ideal (coll.)',
           'bench robot (coll.)', 'delay 1 / 2 / 3', 'lag 1 / 2', 'full lock 0.15 / 0.3 / 0.6 s',
           'σ 0.05 / dropout 20 / drift 3', 'profile', 'clearance easy … extreme']


def row(name):
    run = os.path.join(ROOT, name)
    s = sweep(run, 'sweep')
    r = sweep(run, 'sweep-robot')
    c = sweep(run, 'sweep-clearance')
    clear = sorted(((float(v), p) for (k, v), p in c.items() if k == 'clearance'), reverse=True)
    return [name, updates(run), selection(run), bench(run, 'bench-ideal'),
            bench(run, 'bench-robot'),
            values(s, 'actuation-delay', ['1', '2', '3']),
            values(s, 'steering-lag', ['1', '2']),
            values(s, 'steering-slew', ['0.15', '0.3', '0.6']),
            ' / '.join([values(s, 'lidar-noise', ['0.05']), values(s, 'beam-dropout', ['0.2']),
                        values(s, 'odometry-drift', ['0.03'])]),
            values(r, 'robot', ['1']),
            ' / '.join(f'{p:.1f}' for _, p in clear) or '–']


def main(names):
    if not names:
        sys.exit(__doc__)
    print('| ' + ' | '.join(COLUMNS) + ' |')
    print('|' + '---|' * len(COLUMNS))
    for n in names:
        if not re.fullmatch(r'[\w.-]+(/at-\d+)?', n):
            sys.exit(f'{n!r}: not a run name under runs/exp')
        print('| ' + ' | '.join(row(n)) + ' |')


if __name__ == '__main__':
    main(sys.argv[1:])
