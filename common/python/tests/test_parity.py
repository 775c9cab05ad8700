"""The same seed gives the same episodes in Python and in Rust: a scripted rollout
through DeadEndVectorEnv against the Rust VecEnv's (common/examples/rollout.rs), byte
for byte, across episode ends, observation layouts and the robot profile."""

import subprocess

import numpy as np
import pytest

from deadend import DeadEndVectorEnv

from test_env import scripted


def python_rollout(n, steps, seed, tier, observation, conditions, instances, instance_seed):
    venv = DeadEndVectorEnv(
        n,
        tier=None if tier == "any" else tier,
        observation=observation,
        conditions=None if conditions == "ideal" else conditions,
        instances=instances,
        instance_seed=instance_seed,
        config={"max_steps": 500},
    )
    obs, _ = venv.reset(seed=seed)
    out, endings = [obs.tobytes()], 0
    for t in range(steps):
        obs, rew, term, trunc, info = venv.step(scripted(t, n))
        ended = info.get("_final_obs", np.zeros(n, bool))
        out += [obs.tobytes(), rew.tobytes(), term.astype(np.uint8).tobytes(), trunc.astype(np.uint8).tobytes(), ended.astype(np.uint8).tobytes()]
        out += [info["final_obs"][i].tobytes() for i in np.flatnonzero(ended)]
        endings += int(ended.sum())
    return b"".join(out), endings


@pytest.mark.parametrize(
    "case",
    [
        (4, 620, 7, "easy", "paper", "ideal", 5, 0),
        (3, 540, 123456789, "any", "clearance-commands", "robot", 4, 9),
        (2, 510, 1, "hard", "contact", "robot", 2, 3),
    ],
)
def test_python_plays_the_rust_episodes_byte_for_byte(rollout_bin, case):
    rust = subprocess.run([str(rollout_bin), *map(str, case)], check=True, capture_output=True, timeout=120).stdout
    python, endings = python_rollout(*case)
    assert endings >= 1, "the rollout covers an episode's end and the same-step reset"
    assert len(python) == len(rust)
    assert python == rust
