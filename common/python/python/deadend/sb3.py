"""N dead ends stepped together in Rust, as a Stable-Baselines3 ``VecEnv``.

SB3 wraps a single Gymnasium environment in its ``DummyVecEnv``, a Python loop over
envs; this class hands SB3 the whole vector from one Rust call instead::

    from stable_baselines3 import SAC
    from deadend.sb3 import DeadEndSB3VecEnv
    env = DeadEndSB3VecEnv(16, tier="easy", seed=0)
    SAC("MlpPolicy", env).learn(50_000)

Importing this module imports Stable-Baselines3 (and so PyTorch).
"""

from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from deadend._settings import Conditions, SimulatorOwner, make_simulator


class DeadEndSB3VecEnv(SimulatorOwner, VecEnv):
    """`num_envs` dead-end environments for Stable-Baselines3: SB3's ``dones`` and
    per-env ``infos`` (``terminal_observation``, ``TimeLimit.truncated``, ``episode``,
    ``is_success``), the episodes of a run reproducible from `seed` (or
    ``env.seed(s)`` before a reset) exactly as the Rust ``VecEnv``'s."""

    def __init__(
        self,
        num_envs: int,
        tier: Optional[str] = None,
        observation: Optional[str] = None,
        conditions: Conditions = None,
        *,
        seed: Optional[int] = None,
        split: str = "training",
        instances: Optional[int] = None,
        instance_seed: Optional[int] = None,
        config: Optional[dict] = None,
        render_mode: Optional[str] = None,
    ):
        self._sim, observation_space, action_space = make_simulator(
            num_envs, tier, observation, conditions, split, instances, instance_seed, config, render_mode
        )
        self.render_mode = render_mode
        super().__init__(int(num_envs), observation_space, action_space)
        self._next_seed = seed
        self._actions: Optional[np.ndarray] = None

    def seed(self, seed: Optional[int] = None) -> Sequence[Optional[int]]:
        """The seed of the next ``reset()`` (env i's episodes derive from it)."""
        self._next_seed = seed
        return [seed] * self.num_envs

    def reset(self) -> np.ndarray:
        seed = self._next_seed
        if seed is None:
            seed = int(np.random.default_rng().integers(2**63))
        self._next_seed = None
        self._reset_seeds()
        self._reset_options()
        return self._sim.reset(int(seed))

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, 2)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        obs, rewards, terminated, truncated, final, _ended, episodes = self._sim.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for env, instance, ret, steps, collisions, goal, _crashed, trunc in episodes:
            infos[env] = {
                "terminal_observation": final[env].copy(),
                "TimeLimit.truncated": bool(trunc),
                "episode": {"r": ret, "l": steps},
                "is_success": bool(goal),
                "collisions": collisions,
                "instance": instance,
            }
        return obs, rewards, dones, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode":
            return [getattr(self, "render_mode", None)] * len(list(self._get_indices(indices)))
        raise AttributeError(f"deadend environments have no attribute {attr_name!r}")

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"deadend environments have no settable attribute {attr_name!r}")

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        raise AttributeError(f"deadend environments have no method {method_name!r}")

    def env_is_wrapped(self, wrapper_class, indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))

    def get_images(self) -> Sequence[Optional[np.ndarray]]:
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return [self._sim.render(i) for i in range(self.num_envs)]
