"""The held-out benchmark for any policy: ``deadend.benchmark(policy)``.

It plays the 900 instances ``deadend-eval`` plays (five generations of 180; or the first
``per_cell`` of each tier x realization cell), through the evaluator's own trial loop
and simulator settings, and writes the same trials.json, trials.csv and report.md (or,
with ``sweep=``, the same sweep.md, sweep.csv and plots), so that any method can stand
in our table.
"""

import json
import os
from dataclasses import dataclass
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

from deadend import _native

Action = Union[Sequence[float], npt.NDArray[np.floating]]
PolicyLike = Union["_native.Policy", Callable[[npt.NDArray[np.float32]], Action]]


@dataclass
class BenchmarkResult:
    """The trials (one dict per instance, or per sweep point and instance) and the
    report ``deadend-eval`` would print."""

    trials: List[Dict[str, Any]]
    report: str

    @property
    def success_rate(self) -> float:
        """The share of trials that reached the goal (over every point of a sweep)."""
        if not self.trials:
            return 0.0
        return sum(bool(t["success"]) for t in self.trials) / len(self.trials)


def benchmark(
    policy: PolicyLike,
    *,
    out: Optional[Union[str, os.PathLike]] = None,
    method: Optional[str] = None,
    observation: Optional[str] = None,
    conditions: Optional[Union[str, os.PathLike, Mapping[str, Any]]] = None,
    seed: Optional[int] = None,
    per_cell: Optional[int] = None,
    sweep: Optional[Sequence[str]] = None,
) -> BenchmarkResult:
    """Plays ``policy`` on the held-out benchmark.

    ``policy`` is a ``deadend.Policy`` (run in Rust on every core: the same trials as
    ``deadend-eval run --method sac``) or any callable taking one observation (float32,
    the layout's width) and returning (v_hat, steer_hat) in [-1, 1]; it is called from
    the evaluator's worker threads, one call at a time under the GIL. ``observation``
    is the layout a callable is fed (the actors' ``clearance-commands`` unless named; a
    Policy is fed its own). ``conditions`` is a profile (``robot``), a TOML file or a
    dict of ``RobotConditions`` keys, applied to every instance; ``seed`` the
    benchmark's master seed (``deadend.BENCHMARK_SEED``); ``sweep`` a list of
    conditions to sweep one at a time (``"actuation-delay"``, ``"robot"``, ... as
    ``deadend-eval sweep`` names them). ``method`` names the method in the tables
    (``sac`` for a Policy, ``python`` for a callable). With ``out``, the files go there.
    """
    named: Optional[str] = None
    keys: Optional[str] = None
    if isinstance(conditions, Mapping):
        keys = json.dumps(dict(conditions))
    elif conditions is not None:
        named = os.fspath(conditions)
    trials, report = _native.benchmark(
        policy,
        out=None if out is None else os.fspath(out),
        method=method,
        observation=observation,
        conditions=named,
        conditions_keys=keys,
        seed=seed,
        per_cell=per_cell,
        sweep=None if sweep is None else list(sweep),
    )
    return BenchmarkResult(trials=json.loads(trials), report=report)
