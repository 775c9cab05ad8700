"""Types of the Rust extension module ``deadend._native``."""

from typing import List, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str
OBS_DIM: int
BENCHMARK_SEED: int

# (env, instance index, return, steps, collisions, reached the goal, crashed, truncated)
Ended = Tuple[int, int, float, int, int, bool, bool, bool]

def observation_layouts() -> List[Tuple[str, str, int]]:
    """(variant name, layout name, inputs) of every observation layout."""

def condition_profile(name: str) -> str:
    """The conditions of profile `name` (``ideal``, ``robot``) as JSON."""

class VecSimulator:
    """N dead-end environments stepped in one call into NumPy arrays it owns."""

    def __init__(
        self,
        num_envs: int,
        seed: int = 0,
        tier: Optional[str] = None,
        split: str = "training",
        instances: Optional[int] = None,
        instance_seed: Optional[int] = None,
        observation: Optional[str] = None,
        conditions: Optional[str] = None,
        conditions_keys: Optional[str] = None,
        config: Optional[str] = None,
        track_paths: bool = False,
    ) -> None: ...
    def reset(self, seed: int) -> npt.NDArray[np.float32]: ...
    def step(
        self, actions: npt.NDArray[np.float32]
    ) -> Tuple[
        npt.NDArray[np.float32],
        npt.NDArray[np.float32],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        npt.NDArray[np.float32],
        npt.NDArray[np.bool_],
        List[Ended],
    ]: ...
    def next_episode(self, env: int) -> npt.NDArray[np.float32]: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def layout(self) -> str: ...
    @property
    def observation(self) -> str: ...
    @property
    def num_instances(self) -> int: ...
    def config_json(self) -> str: ...
    def instance_index(self, env: int) -> int: ...
    def instance_json(self, index: int) -> str: ...
    def pose(self, env: int) -> Tuple[float, float, float]: ...
    def odometry(self, env: int) -> Tuple[float, float, float]: ...
    def render(self, env: int = 0, scale: float = 1.0) -> npt.NDArray[np.uint8]: ...
