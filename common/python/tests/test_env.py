"""The Gymnasium environment and vector environment: the API checkers, seeding,
the same-step autoreset, the arrays' reuse, rendering and bad arguments."""

import json

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import deadend
from deadend import DeadEndEnv, DeadEndVectorEnv


def scripted(t, n):
    """Env i's action at step t (the parity test's too), computed in float32 as the
    Rust rollout computes it: a float64 k/5 rounds differently."""
    i = np.arange(n)
    f = np.float32
    v = ((7 * t + 3 * i) % 11).astype(f) / f(5.0) - f(1.0)
    steer = ((5 * t + i) % 9).astype(f) / f(4.0) - f(1.0)
    return np.stack([v, steer], axis=1)


def test_gymnasium_make_passes_the_env_checker():
    env = gymnasium.make("deadend/DeadEnd-v0", tier="easy", instances=4)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    # The actors' default layout, clearance-commands.
    assert obs.shape == (46,) and obs.dtype == np.float32
    assert env.unwrapped.layout == "clearance36-commands2-contact-46"
    assert env.observation_space.contains(obs)
    assert info["instance"] == 0


def test_observation_variants_have_their_layout_widths():
    layouts = {name: dim for name, _layout, dim in deadend.observation_layouts()}
    assert layouts["paper"] == 45 and layouts["clearance-commands"] == 46
    for name, layout, dim in deadend.observation_layouts():
        env = DeadEndEnv(tier="easy", instances=2, observation=name)
        assert env.layout == layout
        obs, _ = env.reset(seed=0)
        assert obs.shape == (dim,), name
    # The layout name works too.
    assert DeadEndEnv(instances=1, observation="contact-46").layout == "contact-46"


def test_the_same_seed_gives_the_same_episode_and_another_seed_another():
    def episode(seed):
        env = DeadEndEnv(tier="medium", instances=3, conditions="robot")
        obs, _ = env.reset(seed=seed)
        seen = [obs]
        for t in range(60):
            obs, r, term, trunc, _ = env.step(scripted(t, 1)[0])
            seen.append(obs)
            if term or trunc:
                break
        return np.stack(seen)

    a, b, c = episode(5), episode(5), episode(6)
    assert a.tobytes() == b.tobytes()
    assert a.shape != c.shape or a.tobytes() != c.tobytes()


def test_an_episode_ends_and_reset_moves_to_the_next_instance():
    env = DeadEndEnv(tier="easy", instances=3, config={"max_steps": 5})
    env.reset(seed=0)
    for t in range(5):
        obs, r, term, trunc, info = env.step([0.0, 0.0])
    assert trunc and not term
    assert info["episode"]["l"] == 5 and info["is_success"] is False
    with pytest.raises(RuntimeError, match="reset"):
        env.step([0.0, 0.0])
    _, info = env.reset()
    assert info["instance"] == 1
    # A reset mid-episode abandons it for the next instance.
    env.step([0.5, 0.0])
    _, info = env.reset()
    assert info["instance"] == 2


def test_driving_the_seed_path_reaches_the_goal():
    """The generator's seed trajectory (the instance's proof of escapability) replayed
    as actions escapes: the environment's dynamics are the generator's."""
    env = DeadEndEnv(tier="easy", instances=1)
    env.reset(seed=0)
    scenario = json.loads(env.simulator.instance_json(0))
    done, info = False, {}
    for c in scenario["controls"]:
        _, _, term, trunc, info = env.step([c["v"], c["steer"]])
        if term or trunc:
            done = True
            break
    assert done and info["is_success"], info


def test_vector_env_resets_in_the_same_step_with_the_final_observation():
    n = 4
    venv = DeadEndVectorEnv(n, tier="easy", instances=6, config={"max_steps": 7})
    assert venv.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.SAME_STEP
    single = [DeadEndEnv(tier="easy", instances=6, config={"max_steps": 7}) for _ in range(n)]
    obs, _ = venv.reset(seed=3)
    for t in range(7):
        obs, rew, term, trunc, info = venv.step(scripted(t, n))
    assert trunc.all() and "final_obs" in info and info["_final_obs"].all()
    assert (info["episode"]["l"] == 7).all()
    # Env i's next episode plays instance (i + N) mod T.
    assert [venv.simulator.instance_index(i) for i in range(n)] == [(i + n) % 6 for i in range(n)]
    assert obs.shape == (n, 46) and venv.observation_space.contains(obs)
    assert not np.array_equal(obs[0], info["final_obs"][0])


def test_vector_env_arrays_are_reused_two_steps_apart():
    venv = DeadEndVectorEnv(8, tier="easy", instances=8)
    first, _ = venv.reset(seed=0)
    a = venv.step(scripted(0, 8))
    b = venv.step(scripted(1, 8))
    c = venv.step(scripted(2, 8))
    assert a[0] is not b[0] and a[0] is c[0] and b[0] is first
    copying = DeadEndVectorEnv(8, tier="easy", instances=8, copy=True)
    copying.reset(seed=0)
    assert copying.step(scripted(0, 8))[0] is not copying.step(scripted(1, 8))[0]


def test_make_vec_builds_the_rust_vector_env():
    venv = gymnasium.make_vec("deadend/DeadEnd-v0", num_envs=3, vectorization_mode="vector_entry_point", tier="hard", instances=3)
    assert isinstance(venv.unwrapped, DeadEndVectorEnv) and venv.num_envs == 3
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (3, 46)


def test_render_draws_the_instance_and_the_robot():
    env = DeadEndEnv(tier="easy", instances=1, render_mode="rgb_array")
    env.reset(seed=0)
    before = env.render()
    for _ in range(10):
        env.step([-0.5, 0.3])
    after = env.render()
    assert before.dtype == np.uint8 and before.ndim == 3 and before.shape[2] == 3
    assert max(before.shape[:2]) == 400
    assert before.min() < 100 and before.max() == 255, "walls on white"
    assert not np.array_equal(before, after), "the drawn path grew"
    assert DeadEndEnv(instances=1).render() is None


def test_the_defaults_are_the_actors_training_settings_and_config_merges_over_them():
    cfg = json.loads(DeadEndEnv(instances=1).simulator.config_json())
    assert cfg["observation"] == "clearance-commands"
    assert cfg["reward"]["kind"] == "progress" and cfg["reward"]["collision"] == -5.0
    # The actors' randomised robot ramps in over their own steps: an env starts ideal.
    assert cfg["conditions"]["randomise"] is False and cfg["conditions"]["actuation_delay"] == 0
    cfg = json.loads(DeadEndEnv(instances=1, config={"reward": {"time_penalty": 0.1}}).simulator.config_json())
    assert cfg["reward"]["time_penalty"] == 0.1 and cfg["reward"]["collision"] == -5.0
    assert json.loads(DeadEndEnv(instances=1, observation="paper").simulator.config_json())["observation"] == "paper"


def test_conditions_by_profile_keys_and_file(tmp_path):
    robot = json.loads(deadend.condition_profile("robot"))
    assert robot["actuation_delay"] == 2
    by_keys = DeadEndEnv(instances=1, conditions={"actuation_delay": 3, "beam_dropout": 0.1})
    cfg = json.loads(by_keys.simulator.config_json())
    assert cfg["conditions"]["actuation_delay"] == 3 and cfg["conditions"]["beam_dropout"] == 0.1
    file = tmp_path / "mine.toml"
    file.write_text("steering_slew = 2.15\nsteering_lag = 1\n")
    cfg = json.loads(DeadEndEnv(instances=1, conditions=file).simulator.config_json())
    assert cfg["conditions"]["steering_slew"] == 2.15 and cfg["conditions"]["steering_lag"] == 1
    cfg = json.loads(DeadEndEnv(instances=1, conditions="robot").simulator.config_json())
    assert cfg["conditions"] == robot


def test_a_delay_changes_the_episode_and_nothing_else():
    def run(conditions):
        env = DeadEndEnv(tier="easy", instances=1, conditions=conditions)
        first, _ = env.reset(seed=2)
        obs, *_ = env.step([1.0, 0.0])
        return first, obs
    (f0, o0), (f1, o1) = run(None), run({"actuation_delay": 1})
    assert f0.tobytes() == f1.tobytes(), "the first scan is the same"
    assert o0.tobytes() != o1.tobytes(), "the delayed robot has not moved yet"


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"tier": "impossible"}, "tier \"impossible\""),
        ({"observation": "pixels"}, "observation \"pixels\""),
        ({"conditions": "martian"}, "not a profile"),
        ({"conditions": {"actuation_delay": 99}}, "actuation_delay"),
        ({"conditions": {"no_such_key": 1}}, "no_such_key"),
        ({"config": {"max_stepz": 3}}, "max_stepz"),
        ({"split": "test"}, "split \"test\""),
        ({"split": "benchmark", "tier": "extreme"}, "paper's tiers"),
        ({"instances": 0}, "at least one instance"),
    ],
)
def test_bad_arguments_are_refused_by_name(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DeadEndEnv(**{"instances": 1, **kwargs})


def test_bad_actions_are_refused_with_their_shape():
    venv = DeadEndVectorEnv(2, instances=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"expected \[2, 2\]"):
        venv.simulator.step(np.zeros((3, 2), np.float32))
    # Non-finite actions read as 0 and out-of-range ones are clamped, as in Rust.
    obs, *_ = venv.step(np.array([[np.nan, 5.0], [-7.0, np.inf]]))
    assert np.isfinite(obs).all()


def test_benchmark_split_holds_the_held_out_instances():
    env = DeadEndEnv(split="benchmark", tier="hard", instances=2)
    env.reset(seed=0)
    s = json.loads(env.simulator.instance_json(0))
    assert s["tier"] == "hard" and s["stream"] == "benchmark"
