"""The keyword arguments every deadend environment takes, turned into the simulator's."""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Optional, Tuple, Union

import numpy as np
from gymnasium import spaces

from deadend import _native

Conditions = Union[None, str, "os.PathLike[str]", Mapping[str, Any]]


def make_simulator(
    num_envs: int,
    tier: Optional[str],
    observation: Optional[str],
    conditions: Conditions,
    split: str,
    instances: Optional[int],
    instance_seed: Optional[int],
    config: Optional[Mapping[str, Any]],
    render_mode: Optional[str],
) -> Tuple["_native.VecSimulator", spaces.Box, spaces.Box]:
    """The Rust simulator of `num_envs` envs and one env's observation and action
    spaces: the layout's width of float32, and (v̂, δ̂) in [−1, 1]²."""
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode {render_mode!r}: use None or 'rgb_array'")
    # `conditions`: a profile name, a TOML file, or a mapping of the same keys.
    kw: dict = {
        "tier": tier,
        "split": split,
        "instances": instances,
        "instance_seed": instance_seed,
        "observation": observation,
        "config": None if config is None else json.dumps(dict(config)),
    }
    if conditions is None:
        pass
    elif isinstance(conditions, Mapping):
        kw["conditions_keys"] = json.dumps(dict(conditions))
    elif isinstance(conditions, (str, os.PathLike)):
        kw["conditions"] = os.fspath(conditions)
    else:
        raise TypeError(
            "conditions: a profile name, a TOML file or a mapping of condition keys, "
            f"not {type(conditions).__name__}"
        )
    sim = _native.VecSimulator(int(num_envs), **kw, track_paths=render_mode == "rgb_array")
    observation_space = spaces.Box(-np.inf, np.inf, (sim.obs_dim,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    return sim, observation_space, action_space


class SimulatorOwner:
    """What every deadend environment tells about the simulator underneath."""

    _sim: "_native.VecSimulator"

    @property
    def layout(self) -> str:
        """The observation layout's name, as checkpoints and ONNX models record it."""
        return self._sim.layout

    @property
    def simulator(self) -> "_native.VecSimulator":
        """The Rust simulator underneath (poses, instances, settings)."""
        return self._sim
