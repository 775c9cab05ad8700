"""deadend: narrow dead ends for car-like robots, from Python.

The Rust simulator of https://example.invalid/deadend (Ackermann kinematics, a 360°
LiDAR, the paper's observation and reward, guaranteed-escapable dead ends) as

- ``DeadEndEnv``, a Gymnasium environment: ``gymnasium.make("deadend/DeadEnd-v0", tier="easy")``;
- ``DeadEndVectorEnv``, a Gymnasium vector environment stepping N envs in one Rust call:
  ``gymnasium.make_vec("deadend/DeadEnd-v0", num_envs=64, vectorization_mode="vector_entry_point")``;
- ``deadend.sb3.DeadEndSB3VecEnv``, the same for Stable-Baselines3;
- ``deadend.Policy``, a trained checkpoint (``deploy/pretrained``) acting, and its ONNX
  export (``export_onnx``, ``onnx_card``, ``check_onnx``);
- ``deadend.benchmark(policy)``, the held-out benchmark for a Policy or any callable,
  written as ``deadend-eval`` writes it;
- ``deadend.ObservationBuilder`` and ``deadend.ros.DeadEndController``, the observation
  a robot builds from its LaserScan and odometry and a ROS 2 node's logic around it.

Importing the package registers the environment id with Gymnasium.
"""

from deadend._native import (
    BENCHMARK_SEED,
    OBS_DIM,
    ObservationBuilder,
    Policy,
    VecSimulator,
    __version__,
    check_onnx,
    condition_profile,
    observation_layouts,
    onnx_card,
)
from deadend.benchmark import BenchmarkResult, benchmark
from deadend.env import DeadEndEnv
from deadend.vector import DeadEndVectorEnv

ENV_ID = "deadend/DeadEnd-v0"

__all__ = [
    "BENCHMARK_SEED",
    "BenchmarkResult",
    "ENV_ID",
    "OBS_DIM",
    "ObservationBuilder",
    "DeadEndEnv",
    "DeadEndVectorEnv",
    "Policy",
    "VecSimulator",
    "__version__",
    "benchmark",
    "check_onnx",
    "condition_profile",
    "observation_layouts",
    "onnx_card",
]


def _register() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="deadend.env:DeadEndEnv",
            vector_entry_point="deadend.vector:DeadEndVectorEnv",
        )


_register()
