"""N dead ends stepped together in Rust, as a Gymnasium vector environment.

``gymnasium.make_vec("deadend/DeadEnd-v0", num_envs=64, vectorization_mode="vector_entry_point")``
or ``DeadEndVectorEnv(64, ...)``. One call steps every env; an env whose episode ends
resets in the same step (``AutoresetMode.SAME_STEP``): ``obs[i]`` is already the next
episode's first observation and ``info["final_obs"][i]`` the terminal one.

The arrays a step returns are the simulator's own, written in place: two sets used in
turn, so a step's arrays stay valid through the next step and are overwritten by the
one after (``copy=True`` returns fresh copies instead).
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from deadend._settings import Conditions, SimulatorOwner, make_simulator


class DeadEndVectorEnv(SimulatorOwner, VectorEnv):
    """`num_envs` dead-end environments over one list of instances: env i's k-th
    episode plays instance (i + k·N) mod T with noise seed mix(seed, i, k), as the Rust
    ``VecEnv`` does, so a run is reproducible from its reset seed."""

    metadata = {
        "autoreset_mode": AutoresetMode.SAME_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": 10,
    }

    def __init__(
        self,
        num_envs: int,
        tier: Optional[str] = None,
        observation: Optional[str] = None,
        conditions: Conditions = None,
        *,
        split: str = "training",
        instances: Optional[int] = None,
        instance_seed: Optional[int] = None,
        config: Optional[dict] = None,
        render_mode: Optional[str] = None,
        copy: bool = False,
    ):
        self._sim, self.single_observation_space, self.single_action_space = make_simulator(
            num_envs, tier, observation, conditions, split, instances, instance_seed, config, render_mode
        )
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.copy = copy
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._started = False

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        if isinstance(seed, (list, tuple)):
            raise ValueError(
                "seed: one integer for all envs (env i's episodes derive from it), not a list"
            )
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**63))
        obs = self._sim.reset(int(seed))
        self._started = True
        return (obs.copy() if self.copy else obs), {}

    def step(self, actions):
        if not self._started:
            raise RuntimeError("step() before reset()")
        a = np.ascontiguousarray(actions, dtype=np.float32).reshape(self.num_envs, 2)
        obs, rewards, terminated, truncated, final, ended, episodes = self._sim.step(a)
        infos: dict = {}
        if episodes:
            mask = ended.copy()
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(mask):
                final_obs[i] = final[i].copy()
            ret = np.zeros(self.num_envs)
            length = np.zeros(self.num_envs, dtype=np.int64)
            success = np.zeros(self.num_envs, dtype=bool)
            collisions = np.zeros(self.num_envs, dtype=np.int64)
            for env, _instance, r, steps, coll, goal, _crashed, _trunc in episodes:
                ret[env], length[env], success[env], collisions[env] = r, steps, goal, coll
            infos = {
                "final_obs": final_obs,
                "_final_obs": mask,
                "final_info": {"is_success": success, "_is_success": mask},
                "_final_info": mask,
                "episode": {"r": ret, "l": length, "collisions": collisions, "_r": mask, "_l": mask, "_collisions": mask},
                "_episode": mask,
            }
        if self.copy:
            obs, rewards, terminated, truncated = (x.copy() for x in (obs, rewards, terminated, truncated))
        return obs, rewards, terminated, truncated, infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return tuple(self._sim.render(i) for i in range(self.num_envs))
