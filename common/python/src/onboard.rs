//! The on-board observation builder for Python (`deadend.ObservationBuilder`): what a
//! robot's node feeds the policy, from a LaserScan, its odometry and the commands it
//! sent, built by the code the simulator builds every observation with.

use crate::settings;
use deadend_common::geometry::{Pose, Vec2};
use deadend_common::sim::kinematics::Twist;
use deadend_common::sim::onboard::{LaserScan, OnBoardObservation, resample_scan};
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// One robot's observation builder: its layout, body, LiDAR mount and collision limit
/// (the simulator's settings, `config` keys over the actors' defaults).
#[pyclass(module = "deadend._native")]
pub struct ObservationBuilder {
    onboard: OnBoardObservation,
    beams: usize,
    ranges: Vec<f32>,
    max_speed: f64,
    max_steer: f64,
    wheelbase: f64,
    yaw_gain: f64,
}

#[pymethods]
impl ObservationBuilder {
    #[new]
    #[pyo3(signature = (observation=None, config=None))]
    fn new(observation: Option<&str>, config: Option<&str>) -> PyResult<Self> {
        let cfg = settings::env_config(observation, None, config).map_err(PyValueError::new_err)?;
        Ok(Self {
            onboard: OnBoardObservation::new(&cfg),
            beams: cfg.lidar.beams,
            ranges: vec![f32::INFINITY; cfg.lidar.beams],
            max_speed: cfg.robot.max_speed,
            max_steer: cfg.robot.max_steer,
            wheelbase: cfg.robot.wheelbase,
            yaw_gain: cfg.robot.yaw_gain,
        })
    }

    /// The layout it builds, as `observation=` names it.
    #[getter]
    fn observation(&self) -> String {
        settings::variant_name(self.onboard.variant())
    }
    /// The observation's width.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.onboard.variant().dim()
    }
    /// Speed at v̂ = 1 (m/s) and steering angle at δ̂ = 1 (rad) of the assumed robot.
    #[getter]
    fn action_scale(&self) -> (f64, f64) {
        (self.max_speed, self.max_steer)
    }

    /// The assumed robot's wheelbase H (m) and yaw gain k_p: ω = k_p·v·tan(δ)/H.
    #[getter]
    fn wheelbase(&self) -> f64 {
        self.wheelbase
    }
    #[getter]
    fn yaw_gain(&self) -> f64 {
        self.yaw_gain
    }

    /// A new episode: forgets the commands sent.
    fn reset(&mut self) {
        self.onboard.reset();
    }

    /// Records the action (v̂, δ̂) just sent to the robot.
    fn sent(&mut self, action: (f32, f32)) {
        self.onboard.sent([action.0, action.1]);
    }

    /// Takes a LiDAR scan as `sensor_msgs/LaserScan` carries it (beam j at angle_min +
    /// j·angle_increment, counter-clockwise from the sensor's forward axis; NaN and ±inf
    /// as ROS means them) and resamples it onto the simulator's beams; returns them.
    #[pyo3(signature = (ranges, angle_min, angle_increment, range_min=0.0, range_max=f32::INFINITY))]
    fn scan<'py>(
        &mut self,
        py: Python<'py>,
        ranges: PyReadonlyArray1<'py, f32>,
        angle_min: f64,
        angle_increment: f64,
        range_min: f32,
        range_max: f32,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let ranges = ranges
            .as_slice()
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        if !angle_increment.is_finite() || angle_increment == 0.0 || !angle_min.is_finite() {
            return Err(PyValueError::new_err(format!(
                "angle_min {angle_min}, angle_increment {angle_increment}: finite, and the increment non-zero"
            )));
        }
        let scan = LaserScan {
            angle_min,
            angle_increment,
            ranges,
            range_min,
            range_max,
        };
        resample_scan(&scan, self.beams, &mut self.ranges);
        Ok(PyArray1::from_slice(py, &self.ranges))
    }

    /// The observation from the last scan, the odometry `pose` (x, y, θ of the rear
    /// axle), the `goal` (x, y) in the odometry frame, the `twist` (v, ω) odometry
    /// measured over the last period (zero after a blocked one) and the episode's
    /// `blocked_steps`.
    #[pyo3(signature = (pose, goal, twist, blocked_steps=0))]
    fn build<'py>(
        &mut self,
        py: Python<'py>,
        pose: (f64, f64, f64),
        goal: (f64, f64),
        twist: (f64, f64),
        blocked_steps: u32,
    ) -> Bound<'py, PyArray1<f32>> {
        let obs = self.onboard.build(
            &self.ranges,
            &Pose::new(pose.0, pose.1, pose.2),
            Vec2::new(goal.0, goal.1),
            Twist {
                v: twist.0,
                omega: twist.1,
            },
            blocked_steps,
        );
        PyArray1::from_slice(py, &obs[..self.onboard.variant().dim()])
    }
}
