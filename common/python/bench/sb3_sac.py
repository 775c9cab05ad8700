"""Stable-Baselines3's SAC trained on deadend through the SB3 VecEnv, as a user would pick
it instead of our fleet: for a wall-clock budget (the main job's 19 minutes by default),
a checkpoint every minute scored on a validation slice of the training stream, the best
by validation scored on the held-out benchmark by `deadend.benchmark` (the evaluator's
own trial loop and instances; reported, never used to choose). Writes
RUN/progress.jsonl (one line a minute), RUN/benchmark/ (trials.json, trials.csv,
report.md, as `deadend-eval run` writes them) and RUN/result.json.

    .deps/deadend-python/bin/python common/python/bench/sb3_sac.py --out runs/sb3-s0 --seed 0
"""

import argparse
import json
import os
import pathlib
import time

import numpy as np
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback

import deadend
from deadend.sb3 import DeadEndSB3VecEnv


def score(model, split, count, instance_seed, seed=5):
    """Goal rate, collisions and steps of the deterministic policy, one episode on each
    of `count` instances of `split`."""
    env = DeadEndSB3VecEnv(count, split=split, instances=count, instance_seed=instance_seed, seed=seed)
    obs = env.reset()
    done = np.zeros(count, bool)
    success, collisions, steps = np.zeros(count, bool), np.zeros(count), np.zeros(count)
    while not done.all():
        obs, _, dones, infos = env.step(model.predict(obs, deterministic=True)[0])
        for i in np.flatnonzero(dones & ~done):
            success[i] = infos[i]["is_success"]
            collisions[i] = infos[i]["collisions"]
            steps[i] = infos[i]["episode"]["l"]
        done |= dones
    return {"success": float(success.mean()), "collisions": float(collisions.mean()), "steps": float(steps[success].mean()) if success.any() else None}


class EveryMinute(BaseCallback):
    """Saves and scores a checkpoint every `every` seconds; stops at the budget."""

    def __init__(self, out, budget, every, validation):
        super().__init__()
        self.out, self.budget, self.every, self.validation = out, budget, every, validation
        self.start = time.monotonic()
        self.next = every
        self.scoring = 0.0

    def _on_step(self) -> bool:
        elapsed = time.monotonic() - self.start - self.scoring
        if elapsed >= self.next or elapsed >= self.budget:
            t0 = time.monotonic()
            path = self.out / f"step-{self.model.num_timesteps:09d}"
            self.model.save(path)
            v = score(self.model, "training", self.validation, 1_000_000)
            line = {"train_seconds": round(elapsed, 1), "env_steps": self.model.num_timesteps, "updates": self.model._n_updates, "checkpoint": str(path) + ".zip", "validation": v}
            with open(self.out / "progress.jsonl", "a") as f:
                f.write(json.dumps(line) + "\n")
            print(json.dumps(line), flush=True)
            self.scoring += time.monotonic() - t0
            self.next += self.every
        return elapsed < self.budget


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=pathlib.Path, required=True, help="run folder (created)")
    ap.add_argument("--seed", type=int, default=0, help="seed of SAC and of the envs")
    ap.add_argument("--minutes", type=float, default=19.0, help="training budget, wall clock, scoring excluded")
    ap.add_argument("--envs", type=int, default=16, help="envs stepped together")
    ap.add_argument("--every", type=float, default=60.0, help="seconds between checkpoints")
    ap.add_argument("--validation", type=int, default=300, help="validation instances (training stream)")
    ap.add_argument("--threads", type=int, default=2, help="torch threads")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(a.threads)
    env = DeadEndSB3VecEnv(a.envs, seed=a.seed)
    # SB3's SAC defaults but the learning rate (1e-3, the fleet's) and no warm-up beyond
    # SB3's 100 random steps; 2×256 networks, batch 256, one update per vector step.
    model = SAC("MlpPolicy", env, learning_rate=1e-3, batch_size=256, seed=a.seed, device="cpu", verbose=0)
    cb = EveryMinute(a.out, a.minutes * 60.0, a.every, a.validation)
    t0 = time.monotonic()
    model.learn(total_timesteps=10**12, callback=cb)
    wall = time.monotonic() - t0 - cb.scoring
    lines = [json.loads(x) for x in open(a.out / "progress.jsonl")]
    best = max(lines, key=lambda x: (x["validation"]["success"], -x["validation"]["collisions"]))
    chosen = SAC.load(best["checkpoint"], device="cpu")
    played = deadend.benchmark(
        lambda obs: chosen.predict(obs, deterministic=True)[0], method="sb3-sac", out=a.out / "benchmark"
    )
    won = [t for t in played.trials if t["success"]]
    bench = {
        "success": played.success_rate,
        "collisions": float(np.mean([t["collisions"] for t in played.trials])),
        "steps": float(np.mean([t["steps"] for t in won])) if won else None,
        "trials": len(played.trials),
    }
    result = {
        "seed": a.seed,
        "envs": a.envs,
        "train_seconds": round(wall, 1),
        "env_steps": model.num_timesteps,
        "updates": model._n_updates,
        "updates_per_s": round(model._n_updates / wall, 1),
        "env_steps_per_s": round(model.num_timesteps / wall, 1),
        "first_validation_95_seconds": next((x["train_seconds"] for x in lines if x["validation"]["success"] >= 0.95), None),
        "chosen": best["checkpoint"],
        "chosen_validation": best["validation"],
        "benchmark": bench,
        "command": "python common/python/bench/sb3_sac.py " + " ".join(f"--{k} {v}" for k, v in vars(a).items()),
        "torch": torch.__version__,
        "pid": os.getpid(),
    }
    (a.out / "result.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
