"""The shipped policy from Python and its ONNX export read by ONNX Runtime, a reader
nobody here wrote: the same actions as the Rust policy on observations of real
episodes, and a model for another observation layout refused."""

import pathlib

import gymnasium as gym
import numpy as np
import onnxruntime as ort
import pytest

import deadend

REPO = pathlib.Path(__file__).resolve().parents[3]
SHIPPED = REPO / "deploy" / "pretrained"


@pytest.fixture(scope="module")
def policy() -> deadend.Policy:
    return deadend.Policy(SHIPPED)


def test_the_shipped_policy_loads_and_acts(policy):
    assert policy.observation == "clearance-commands"
    assert policy.layout == "clearance36-commands2-contact-46"
    assert policy.obs_dim == 46
    assert policy.version > 0
    obs = np.zeros((3, deadend.OBS_DIM), dtype=np.float32)
    actions = policy.act(obs)
    assert actions.shape == (3, 2) and actions.dtype == np.float32
    assert np.all(np.abs(actions) <= 1.0)
    with pytest.raises(ValueError, match="46"):
        policy.act(np.zeros((1, 20), dtype=np.float32))
    with pytest.raises(ValueError, match="pick"):
        deadend.Policy(SHIPPED, pick="newest")
    with pytest.raises(ValueError):
        deadend.Policy(REPO / "no-such-checkpoint")


def episode_observations(policy: deadend.Policy, steps: int = 96) -> np.ndarray:
    """Observations of 48 envs driven by the policy with noise added, so that episodes
    pass through states the policy's own actions lead to and states they do not."""
    envs = gym.make_vec(
        deadend.ENV_ID,
        num_envs=48,
        vectorization_mode="vector_entry_point",
        observation=policy.observation,
    )
    rng = np.random.default_rng(3)
    obs, _ = envs.reset(seed=11)
    seen = []
    for _ in range(steps):
        seen.append(obs.copy())
        noise = rng.normal(0.0, 0.4, size=(obs.shape[0], 2)).astype(np.float32)
        obs, *_ = envs.step(np.clip(policy.act(obs) + noise, -1.0, 1.0))
    envs.close()
    return np.concatenate(seen)


def test_onnx_runtime_acts_as_the_rust_policy(policy, tmp_path):
    model = tmp_path / "policy.onnx"
    policy.export_onnx(model)
    assert model.read_bytes() == (SHIPPED / "policy.onnx").read_bytes()
    card = deadend.onnx_card(model)
    assert card["layout"] == "clearance36-commands2-contact-46"
    assert card["observation"] == "clearance-commands"
    assert len(card["slots"]) == card["obs_dim"] == 46
    assert card["slots"][40:] == ["goal_distance", "goal_cos", "goal_sin", "v_measured", "omega_measured", "blocked_steps_over_limit"]
    assert (card["v_max"], card["steer_max"]) == (1.0, 0.645)
    deadend.check_onnx(model, "clearance-commands")
    with pytest.raises(ValueError, match="paper-45"):
        deadend.check_onnx(model, "paper")

    session = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    (inp,) = session.get_inputs()
    assert inp.name == "observation" and inp.shape[1] == 46
    meta = session.get_modelmeta().custom_metadata_map
    assert meta["deadend.observation.layout"] == "clearance36-commands2-contact-46"

    obs = episode_observations(policy)
    assert len(obs) >= 4096
    (onnx_actions,) = session.run(["action"], {"observation": obs[:, :46]})
    rust_actions = policy.act(obs)
    worst = float(np.max(np.abs(onnx_actions - rust_actions)))
    assert worst <= 1e-5, f"{len(obs)} observations: largest difference {worst:.3e}"
    # One row at a time, as a robot runs it.
    (one,) = session.run(["action"], {"observation": obs[:1, :46]})
    assert np.max(np.abs(one - rust_actions[:1])) <= 1e-5


def test_a_damaged_model_is_refused(tmp_path):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes((SHIPPED / "policy.onnx").read_bytes()[:1000])
    with pytest.raises(ValueError, match="bad.onnx"):
        deadend.onnx_card(bad)
    with pytest.raises(OSError):
        deadend.onnx_card(tmp_path / "missing.onnx")
