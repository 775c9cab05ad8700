"""The logic of a ROS 2 node that drives a robot with a deadend policy, without ROS:
LaserScan and Odometry messages in (anything with their fields), a drive command out.

``DeadEndController`` holds the on-board observation builder (``deadend.ObservationBuilder``,
the code the simulator builds every observation with), counts the blocked steps, and
acts with a ``deadend.Policy``, an ONNX Runtime session or any callable obs -> action.
docs/python.md "On a robot" shows the rclpy node around it; that node was not run
against ROS 2 here.
"""

import math
from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

from deadend import _native

Act = Callable[[npt.NDArray[np.float32]], Sequence[float]]


@dataclass
class DriveCommand:
    """One control period's command: the policy's (v_hat, steer_hat) in [-1, 1], the
    speed (m/s) and steering angle (rad) they stand for (an AckermannDrive), and the
    same as a body twist (v, omega) for robots driven by Twist."""

    v_hat: float
    steer_hat: float
    speed: float
    steering_angle: float
    linear_x: float
    angular_z: float


def yaw_of(q: Any) -> float:
    """The yaw of a geometry_msgs/Quaternion (x, y, z, w)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def onnx_act(session: Any) -> Act:
    """An ONNX Runtime session of a model `deadend-eval onnx` wrote, as an act callable."""
    width = session.get_inputs()[0].shape[1]

    def act(obs: npt.NDArray[np.float32]) -> Sequence[float]:
        (a,) = session.run(["action"], {"observation": obs[None, :width].astype(np.float32)})
        return a[0]

    return act


class DeadEndController:
    """Scan and odometry in, a drive command per control period out.

    ``policy`` is a ``deadend.Policy`` (its observation is used), an ONNX Runtime
    session (``observation`` must name its layout; ``deadend.check_onnx`` refuses a
    mismatch first), or a callable obs -> (v_hat, steer_hat). ``goal`` is (x, y) in the
    odometry frame. ``config`` takes simulator keys (``{"lidar": {"mount_x": 0.1}}``,
    ``{"robot": {...}}``) for a robot that differs from the simulated JetAcker. A step is
    counted as blocked when the last command asked for at least ``blocked_speed`` m/s
    and odometry measured less than ``blocked_speed`` / 4 (a bumper's signal, where the
    robot has one, is better: set ``blocked_steps`` yourself).
    """

    def __init__(
        self,
        policy: Union["_native.Policy", Act, Any],
        goal: Tuple[float, float],
        observation: Optional[str] = None,
        config: Optional[str] = None,
        blocked_speed: float = 0.02,
    ) -> None:
        if isinstance(policy, _native.Policy):
            observation = observation or policy.observation
            self._act: Act = lambda obs: policy.act(obs[None])[0]
        elif hasattr(policy, "run") and hasattr(policy, "get_inputs"):
            self._act = onnx_act(policy)
        else:
            self._act = policy
        self.builder = _native.ObservationBuilder(observation=observation, config=config)
        self.goal = (float(goal[0]), float(goal[1]))
        self.blocked_speed = blocked_speed
        self.blocked_steps = 0
        self.pose: Optional[Tuple[float, float, float]] = None
        self.twist = (0.0, 0.0)
        self._scanned = False
        self._last_speed = 0.0
        self.observation: Optional[npt.NDArray[np.float32]] = None

    @property
    def ready(self) -> bool:
        """Whether a scan and an odometry message have arrived, so step() can act."""
        return self.pose is not None and self._scanned

    def reset(self, goal: Optional[Tuple[float, float]] = None) -> None:
        """A new episode (a new goal): no command sent, no blocked step."""
        if goal is not None:
            self.goal = (float(goal[0]), float(goal[1]))
        self.builder.reset()
        self.blocked_steps = 0
        self._last_speed = 0.0

    def on_scan(self, msg: Any) -> None:
        """A sensor_msgs/LaserScan (angle_min, angle_increment, range_min, range_max, ranges)."""
        self.builder.scan(
            np.asarray(msg.ranges, dtype=np.float32),
            float(msg.angle_min),
            float(msg.angle_increment),
            float(msg.range_min),
            float(msg.range_max),
        )
        self._scanned = True

    def on_odom(self, msg: Any) -> None:
        """A nav_msgs/Odometry: its pose (the rear axle's, in the goal's frame) and the
        twist it measured."""
        p = msg.pose.pose
        self.pose = (float(p.position.x), float(p.position.y), yaw_of(p.orientation))
        self.twist = (float(msg.twist.twist.linear.x), float(msg.twist.twist.angular.z))

    def step(self) -> DriveCommand:
        """The command for this control period, from the latest scan and odometry."""
        if not self.ready:
            raise RuntimeError("step() before the first scan and odometry message")
        if abs(self._last_speed) >= self.blocked_speed and abs(self.twist[0]) < self.blocked_speed / 4:
            self.blocked_steps += 1
        obs = self.builder.build(self.pose, self.goal, self.twist, self.blocked_steps)
        self.observation = obs
        a = np.clip(np.nan_to_num(np.asarray(self._act(obs), dtype=np.float64), nan=0.0), -1.0, 1.0)
        v_hat, steer_hat = float(a[0]), float(a[1])
        self.builder.sent((v_hat, steer_hat))
        v_max, steer_max = self.builder.action_scale
        speed, steering = v_hat * v_max, steer_hat * steer_max
        self._last_speed = speed
        # The simulator's action map: omega = k_p v tan(delta) / H.
        wheelbase, yaw_gain = self.builder.wheelbase, self.builder.yaw_gain
        return DriveCommand(
            v_hat=v_hat,
            steer_hat=steer_hat,
            speed=speed,
            steering_angle=steering,
            linear_x=speed,
            angular_z=yaw_gain * speed * math.tan(steering) / wheelbase,
        )
