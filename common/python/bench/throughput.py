"""Env steps per second through the deadend package from Python, at 1, 16 and 64 envs:
the Rust vector env (DeadEndVectorEnv, one call per step for all envs) against
Gymnasium's SyncVectorEnv over single DeadEndEnv (a Python loop over envs, what SB3's
DummyVecEnv does too). The same 64 training instances (seed 0, the paper's tiers
drawn per instance) and scripted actions as the Rust criterion group
`vec_env_step_into` (`cargo bench -p deadend-common --bench sim -- vec_env`), the
figure to compare with.

    .deps/deadend-python/bin/python common/python/bench/throughput.py [--seconds 5]
"""

import argparse
import time

import gymnasium
import numpy as np

from deadend import DeadEndEnv, DeadEndVectorEnv


def scripted(t, n):
    i = np.arange(n)
    f = np.float32
    v = ((7 * t + 3 * i) % 11).astype(f) / f(5.0) - f(1.0)
    return np.stack([v, ((5 * t + i) % 9).astype(f) / f(4.0) - f(1.0)], axis=1)


def rate(venv, n, seconds):
    script = [scripted(t, n) for t in range(99)]
    venv.reset(seed=0)
    steps, t, start = 0, 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(50):
            venv.step(script[t % 99])
            t += 1
        steps += 50 * n
    return steps / (time.perf_counter() - start)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="time per measurement, s")
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 16, 64], help="vector sizes to measure")
    a = ap.parse_args()
    print("| envs | DeadEndVectorEnv (Rust, one call) steps/s | SyncVectorEnv over DeadEndEnv (Python loop) steps/s |")
    print("|---|---|---|")
    for n in a.envs:
        rust = rate(DeadEndVectorEnv(n, instances=64, instance_seed=0), n, a.seconds)
        loop = gymnasium.vector.SyncVectorEnv(
            [lambda: DeadEndEnv(instances=64, instance_seed=0) for _ in range(n)],
            autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP,
        )
        py = rate(loop, n, a.seconds)
        print(f"| {n} | {rust:,.0f} | {py:,.0f} |")


if __name__ == "__main__":
    main()
