"""deadend.benchmark: the evaluator's trials for a Policy and for any callable, the same
as `deadend-eval` writes them."""

import json
import pathlib
import subprocess

import numpy as np
import pytest

import deadend

REPO = pathlib.Path(__file__).resolve().parents[3]
SHIPPED = REPO / "deploy" / "pretrained"
# Wall-clock fields: the only ones two runs of the same trials may differ in.
TIMES = ("planning_ms_mean", "planning_ms_max")


def without_times(trials):
    return [{k: v for k, v in t.items() if k not in TIMES} for t in trials]


@pytest.fixture(scope="module")
def policy() -> deadend.Policy:
    return deadend.Policy(SHIPPED)


def test_the_shipped_policy_gives_the_evaluators_trials(policy, eval_bin, tmp_path):
    ours = tmp_path / "python"
    result = deadend.benchmark(policy, seed=5, per_cell=2, out=ours)
    theirs = tmp_path / "eval"
    subprocess.run(
        [str(eval_bin), "run", "--method", "sac", "--checkpoint", str(SHIPPED), "--seed", "5",
         "--per-cell", "2", "--no-progress", "--out", str(theirs)],
        check=True, capture_output=True,
    )
    expected = json.loads((theirs / "trials.json").read_text())
    got = json.loads((ours / "trials.json").read_text())
    assert len(got) == 60
    assert without_times(got) == without_times(expected)
    assert without_times(result.trials) == without_times(expected)
    # Every byte of the files but the planning times: the CSV without its two time
    # columns, the report's tables without theirs.
    def csv_rows(path):
        lines = path.read_text().splitlines()
        keep = [i for i, c in enumerate(lines[0].split(",")) if c not in TIMES]
        return [[row.split(",")[i] for i in keep] for row in lines]
    assert csv_rows(ours / "trials.csv") == csv_rows(theirs / "trials.csv")
    assert "| sac |" in (ours / "report.md").read_text()
    assert result.success_rate == sum(t["success"] for t in expected) / 60


def test_a_callable_plays_the_same_episodes_as_the_policy_it_wraps(policy):
    native = deadend.benchmark(policy, seed=5, per_cell=1)
    calls = []

    def act(obs):
        calls.append(obs.shape)
        return policy.act(obs[None])[0]

    wrapped = deadend.benchmark(act, observation=policy.observation, seed=5, per_cell=1)
    assert set(calls) == {(46,)}
    assert len(calls) == sum(t["steps"] for t in native.trials)
    strip = lambda ts: [{k: v for k, v in t.items() if k != "method"} for t in without_times(ts)]
    assert strip(wrapped.trials) == strip(native.trials)
    assert {t["method"] for t in wrapped.trials} == {"python"}
    # A list or a tuple is an action too; a policy that stands still reaches nothing.
    still = deadend.benchmark(lambda obs: (0.0, 0.0), seed=5, per_cell=1, method="still")
    assert still.success_rate == 0.0
    assert "| still |" in still.report


def test_a_sweep_for_a_callable(policy, tmp_path):
    result = deadend.benchmark(
        lambda obs: policy.act(obs[None])[0],
        observation=policy.observation,
        seed=5,
        per_cell=1,
        sweep=["actuation-delay"],
        out=tmp_path,
    )
    values = sorted({t["value"] for t in result.trials})
    assert values == [0.0, 1.0, 2.0, 3.0]
    assert len(result.trials) == 4 * 30
    assert (tmp_path / "sweep.md").is_file() and (tmp_path / "sweep.csv").is_file()
    assert "actuation" in result.report.lower()


def test_bad_policies_and_arguments_are_refused_by_name(policy):
    def broken(obs):
        raise RuntimeError("the robot's driver is down")

    with pytest.raises(RuntimeError, match="driver is down"):
        deadend.benchmark(broken, per_cell=1)
    with pytest.raises(ValueError, match="two numbers"):
        deadend.benchmark(lambda obs: "forward", per_cell=1)
    with pytest.raises(ValueError, match="3 numbers"):
        deadend.benchmark(lambda obs: np.zeros(3), per_cell=1)
    with pytest.raises(ValueError, match="callable"):
        deadend.benchmark(42, per_cell=1)
    with pytest.raises(ValueError, match="trained on"):
        deadend.benchmark(policy, observation="paper", per_cell=1)
    with pytest.raises(ValueError, match="randomise"):
        deadend.benchmark(policy, conditions={"randomise": True, "actuation_delay": 2}, per_cell=1)
    with pytest.raises(ValueError, match="clearance"):
        deadend.benchmark(policy, sweep=["clearance"], per_cell=1)
    with pytest.raises(ValueError, match="per_cell"):
        deadend.benchmark(policy, per_cell=31)
