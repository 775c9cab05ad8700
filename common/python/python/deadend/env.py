"""One dead end at a time, as a Gymnasium environment: ``gymnasium.make("deadend/DeadEnd-v0")``."""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np

from deadend._settings import Conditions, SimulatorOwner, make_simulator


class DeadEndEnv(SimulatorOwner, gym.Env):
    """A car-like robot backed into a narrow dead end, to drive out within 500 steps.

    Observation: the layout `observation` names; by default what the actors train on,
    ``clearance-commands`` (46 numbers: 36 LiDAR bin minima measured from the
    footprint's edge, the commands sent one and two steps ago, goal distance, cos and
    sin of its bearing, the measured (v, ω) of the last step, the blocked steps so far
    over the limit); ``paper`` is the paper's 45. The robot is the ideal one unless
    ``conditions`` names others (the actors' randomised ``robot`` profile ramps in over
    their own steps, which an environment does not count).
    Action: (v̂, δ̂) in [−1, 1], speed v̂·v_max and steering δ̂·0.645 rad. Reward: the
    actors' (``progress``: 10 at the goal, −5 a blocked step, 10 per metre gained, −0.05
    a step). The episode terminates at the goal or at the 10th blocked step (a crash)
    and is truncated at 500 steps.

    ``reset(seed=s)`` starts episode 0 of seed s: instance 0, LiDAR noise seeded from s,
    exactly as the Rust ``VecEnv`` with one env and seed s; each later ``reset()``
    plays the next instance with the next noise seed.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        tier: Optional[str] = None,
        observation: Optional[str] = None,
        conditions: Conditions = None,
        *,
        split: str = "training",
        instances: Optional[int] = None,
        instance_seed: Optional[int] = None,
        config: Optional[dict] = None,
        render_mode: Optional[str] = None,
    ):
        self._sim, self.observation_space, self.action_space = make_simulator(
            1, tier, observation, conditions, split, instances, instance_seed, config, render_mode
        )
        self.render_mode = render_mode
        self._started = False
        self._done = False
        # The next episode's first observation, when the simulator already started it.
        self._next: Optional[np.ndarray] = None

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        super().reset(seed=seed)
        if seed is not None:
            obs = self._sim.reset(int(seed))[0]
        elif not self._started:
            obs = self._sim.reset(int(self.np_random.integers(2**63)))[0]
        elif self._next is not None:
            obs = self._next
        else:
            obs = self._sim.next_episode(0)
        self._started, self._done, self._next = True, False, None
        return np.array(obs, dtype=np.float32), {"instance": self._sim.instance_index(0)}

    def step(self, action):
        if not self._started or self._done:
            raise RuntimeError("step() before reset() or after the episode ended: call reset()")
        a = np.asarray(action, dtype=np.float32).reshape(1, 2)
        obs, rewards, terminated, truncated, final, ended, episodes = self._sim.step(a)
        info: dict[str, Any] = {}
        if ended[0]:
            self._done = True
            self._next = np.array(obs[0])
            out = np.array(final[0])
            _, instance, ret, steps, collisions, goal, crashed, _ = episodes[0]
            info = {
                "instance": instance,
                "is_success": goal,
                "crashed": crashed,
                "collisions": collisions,
                "episode": {"r": ret, "l": steps},
            }
        else:
            out = np.array(obs[0])
        return out, float(rewards[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self._sim.render(0)
