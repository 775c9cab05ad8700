"""Types of the Rust extension module ``deadend._native``."""

import os
from typing import Any, Dict, List, Optional, Tuple, Union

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
    def ranges(self, env: int) -> npt.NDArray[np.float32]: ...
    def measured_twist(self, env: int) -> Tuple[float, float]: ...
    def blocked_steps(self, env: int) -> int: ...
    def goal(self, env: int) -> Tuple[float, float]: ...
    def render(self, env: int = 0, scale: float = 1.0) -> npt.NDArray[np.uint8]: ...

class Policy:
    """The deterministic actor tanh(mu(s)) of a learner checkpoint folder."""

    def __init__(self, checkpoint: Union[str, os.PathLike], pick: str = "auto") -> None: ...
    @property
    def observation(self) -> str: ...
    @property
    def layout(self) -> str: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def version(self) -> int: ...
    @property
    def checkpoint(self) -> str: ...
    def act(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """Actions (N, 2) for observations (N, >= obs_dim)."""
    def export_onnx(self, path: Union[str, os.PathLike]) -> None:
        """Writes the actor as an ONNX model."""

def onnx_card(path: Union[str, os.PathLike]) -> Dict[str, Any]:
    """An exported model's layout, slots, input width, action scales and metadata."""

def check_onnx(path: Union[str, os.PathLike], observation: str) -> None:
    """Raises ValueError when the model was exported for another observation layout."""

def benchmark(
    policy: Any,
    out: Optional[str] = None,
    method: Optional[str] = None,
    observation: Optional[str] = None,
    conditions: Optional[str] = None,
    conditions_keys: Optional[str] = None,
    seed: Optional[int] = None,
    per_cell: Optional[int] = None,
    sweep: Optional[List[str]] = None,
) -> Tuple[str, str]:
    """(trials as JSON, report) of a Policy or callable on the benchmark."""

class ObservationBuilder:
    """A robot's observation, built from a LaserScan, odometry and the commands sent."""

    def __init__(self, observation: Optional[str] = None, config: Optional[str] = None) -> None: ...
    @property
    def observation(self) -> str: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def action_scale(self) -> Tuple[float, float]: ...
    @property
    def wheelbase(self) -> float: ...
    @property
    def yaw_gain(self) -> float: ...
    def reset(self) -> None: ...
    def sent(self, action: Tuple[float, float]) -> None: ...
    def scan(
        self,
        ranges: npt.NDArray[np.float32],
        angle_min: float,
        angle_increment: float,
        range_min: float = 0.0,
        range_max: float = ...,
    ) -> npt.NDArray[np.float32]: ...
    def build(
        self,
        pose: Tuple[float, float, float],
        goal: Tuple[float, float],
        twist: Tuple[float, float],
        blocked_steps: int = 0,
    ) -> npt.NDArray[np.float32]: ...
