"""A real client trains on the simulator: Stable-Baselines3's SAC through the SB3
VecEnv, beyond a random policy (the negative control), where Stable-Baselines3 (and so
PyTorch) is installed: deploy/test.sh installs it (DEADEND_PYTHON_SB3=1)."""

import os

import numpy as np
import pytest

sb3 = pytest.importorskip(
    "stable_baselines3",
    reason="Stable-Baselines3 (and PyTorch) not installed: DEADEND_PYTHON_SB3=1 deploy/setup.sh",
)

from deadend import DeadEndEnv  # noqa: E402
from deadend.sb3 import DeadEndSB3VecEnv  # noqa: E402
from test_env import scripted  # noqa: E402


def test_sb3_vecenv_steps_and_reports_episodes():
    env = DeadEndSB3VecEnv(4, tier="easy", instances=4, seed=0, config={"max_steps": 5})
    obs = env.reset()
    assert obs.shape == (4, 46)
    for t in range(5):
        obs, rewards, dones, infos = env.step(scripted(t, 4))
    assert dones.all()
    assert all(i["TimeLimit.truncated"] and i["episode"]["l"] == 5 for i in infos)
    assert all(i["terminal_observation"].shape == (46,) for i in infos)


def test_sb3_check_env_passes_on_the_single_env():
    from stable_baselines3.common.env_checker import check_env

    check_env(DeadEndEnv(tier="easy", instances=2))


def success_rate(act, episodes=60):
    """Goal rate of `act(obs) → actions` over `episodes` easy instances the training
    never saw (another instance seed)."""
    env = DeadEndSB3VecEnv(episodes, tier="easy", instances=episodes, instance_seed=1, seed=5)
    obs = env.reset()
    done = np.zeros(episodes, bool)
    success = np.zeros(episodes, bool)
    while not done.all():
        obs, _, dones, infos = env.step(act(obs))
        for i in np.flatnonzero(dones & ~done):
            success[i] = infos[i]["is_success"]
        done |= dones
    return success.mean()


def test_sb3_sac_learns_the_easy_tier_beyond_a_random_policy():
    import torch
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import Logger

    # One thread: the test shares the cores with the Rust suite, and a second bought 9 %
    # of wall time for 74 % more CPU (99 s and 190 s of CPU against 108 s and 109 s alone).
    torch.set_num_threads(int(os.environ.get("DEADEND_SB3_THREADS", "1")))
    env = DeadEndSB3VecEnv(8, tier="easy", instances=128, seed=0)
    model = SAC("MlpPolicy", env, learning_rate=1e-3, learning_starts=2_000, batch_size=256, seed=0, device="cpu", verbose=0)
    # A logger with no outputs: SB3's default makes an empty /tmp/SB3-<time> folder per run.
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(total_timesteps=int(os.environ.get("DEADEND_SB3_STEPS", "40000")))
    trained = success_rate(lambda obs: model.predict(obs, deterministic=True)[0])
    rng = np.random.default_rng(0)
    random = success_rate(lambda obs: rng.uniform(-1, 1, (len(obs), 2)).astype(np.float32))
    print(f"SB3 SAC: {trained:.1%} of 60 unseen easy instances; a random policy: {random:.1%}")
    assert random < 0.3, "the negative control: a random policy rarely escapes"
    assert trained >= random + 0.4, (trained, random)
