"""The robot side: the on-board observation builder on a ROS-shaped LaserScan, and the
ROS 2 node's logic (deadend.ros.DeadEndController) driven by fake LaserScan and
Odometry messages made from the simulator's own sensors: the same observations and the
same commands as the Rust policy on the simulator's."""

import math
from types import SimpleNamespace

import numpy as np
import onnxruntime as ort
import pytest

import deadend
from deadend.ros import DeadEndController

import pathlib

SHIPPED = pathlib.Path(__file__).resolve().parents[3] / "deploy" / "pretrained"
BEAM = 2 * math.pi / 360


def laser_scan(ranges: np.ndarray) -> SimpleNamespace:
    """The simulator's 360 beams as a typical ROS driver publishes them: from -pi,
    counter-clockwise, with its range limits."""
    return SimpleNamespace(
        angle_min=-math.pi,
        angle_max=math.pi - BEAM,
        angle_increment=BEAM,
        range_min=0.04,
        range_max=12.0,
        ranges=list(np.roll(ranges, -180)),
    )


def odometry(pose, twist) -> SimpleNamespace:
    x, y, theta = pose
    q = SimpleNamespace(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2))
    return SimpleNamespace(
        pose=SimpleNamespace(pose=SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=0.0), orientation=q)),
        twist=SimpleNamespace(twist=SimpleNamespace(linear=SimpleNamespace(x=twist[0]), angular=SimpleNamespace(z=twist[1]))),
    )


@pytest.fixture(scope="module")
def policy() -> deadend.Policy:
    return deadend.Policy(SHIPPED)


def test_the_builder_rebuilds_the_simulators_observation_from_a_laserscan(policy):
    sim = deadend.VecSimulator(4, observation=policy.observation, tier="hard", conditions="robot")
    # One builder per env, told each command it sent, as the robot's node is.
    builders = [deadend.ObservationBuilder(observation=policy.observation) for _ in range(4)]
    assert builders[0].obs_dim == 46 and builders[0].action_scale == (1.0, 0.645)
    obs = sim.reset(3)
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(60):
        for i in range(4):
            scan = laser_scan(sim.ranges(i))
            resampled = builders[i].scan(np.asarray(scan.ranges, np.float32), scan.angle_min,
                                         scan.angle_increment, scan.range_min, scan.range_max)
            np.testing.assert_array_equal(resampled, sim.ranges(i))
            got = builders[i].build(sim.odometry(i), sim.goal(i), sim.measured_twist(i), sim.blocked_steps(i))
            np.testing.assert_array_equal(got, obs[i, :46])
            compared += 1
        actions = np.clip(policy.act(obs) + rng.normal(0, 0.3, (4, 2)), -1, 1).astype(np.float32)
        obs, _rewards, _terminated, _truncated, _final, ended, _episodes = sim.step(actions)
        for i in range(4):
            if ended[i]:
                builders[i].reset()
            else:
                builders[i].sent((float(actions[i, 0]), float(actions[i, 1])))
    assert compared == 240


@pytest.mark.parametrize("runner", ["policy", "onnx"])
def test_the_node_logic_commands_what_the_policy_commands(policy, runner, tmp_path):
    if runner == "onnx":
        model = tmp_path / "policy.onnx"
        policy.export_onnx(model)
        deadend.check_onnx(model, policy.observation)
        acting = ort.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    else:
        acting = policy
    sim = deadend.VecSimulator(1, observation=policy.observation, tier="medium", instances=8)
    obs = sim.reset(5)
    node = DeadEndController(acting, goal=sim.goal(0), observation=policy.observation)
    episodes, steps, worst = 0, 0, 0.0
    while episodes < 4 and steps < 2000:
        node.on_scan(laser_scan(sim.ranges(0)))
        node.on_odom(odometry(sim.odometry(0), sim.measured_twist(0)))
        cmd = node.step()
        assert node.blocked_steps == sim.blocked_steps(0)
        np.testing.assert_allclose(node.observation, obs[0, :46], atol=1e-6)
        expected = policy.act(obs)[0]
        worst = max(worst, abs(cmd.v_hat - expected[0]), abs(cmd.steer_hat - expected[1]))
        assert cmd.speed == pytest.approx(cmd.v_hat * 1.0)
        assert cmd.steering_angle == pytest.approx(cmd.steer_hat * 0.645)
        assert cmd.angular_z == pytest.approx(cmd.speed * math.tan(cmd.steering_angle) / 0.21)
        obs, _, _, _, _, ended, _ = sim.step(np.array([[cmd.v_hat, cmd.steer_hat]], np.float32))
        steps += 1
        if ended[0]:
            episodes += 1
            node.reset(goal=sim.goal(0))
    assert episodes == 4, f"{episodes} episodes in {steps} steps"
    assert worst <= 1e-5, worst


def test_bad_scans_and_early_steps_are_refused(policy):
    builder = deadend.ObservationBuilder()
    with pytest.raises(ValueError, match="angle_increment"):
        builder.scan(np.ones(10, np.float32), 0.0, 0.0)
    node = DeadEndController(policy, goal=(1.0, 0.0))
    with pytest.raises(RuntimeError, match="first scan"):
        node.step()
    with pytest.raises(ValueError, match="paper-45"):
        model = SHIPPED / "policy.onnx"
        deadend.check_onnx(model, "paper")
