//! Episodes recorded as MCAP files (the actors' training episodes, the evaluator's
//! trials; [`super::episode`] reads them back to draw them) that Foxglove opens as they are: JSON
//! messages with JSON-Schema schemas named after Foxglove's well-known types, so the 3-D
//! panel draws the dead end, the robot's pose and the LiDAR scan without any plugin.
//!
//! Channels of one file (`log_time` is simulated time, step k at k·dt, so the same
//! episode gives the same bytes):
//! - `/scenario` (`foxglove.SceneUpdate`, once): walls as cubes, posts as cylinders,
//!   the goal as a sphere;
//! - `/scenario/meta` (`deadend.ScenarioMeta`, once): id, tier, realization, style, exit;
//! - `/scenario/json` (`deadend.Scenario`, once): the whole instance as the scenario
//!   files hold it, so `deadend-world render` draws the episode exactly;
//! - `/robot/pose` (`foxglove.PoseInFrame`): the rear-axle pose at reset and after
//!   every step (steps + 1 messages);
//! - `/lidar` (`foxglove.LaserScan`): the scan the policy saw before each step (steps
//!   messages; beams without a return are `null`);
//! - `/step` (`deadend.Step`): action, reward, collision flag and policy version of each
//!   step (steps messages).

use crate::geometry::Pose;
use crate::sim::lidar::LidarSpec;
use crate::world::scenario::Scenario;
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Why a recording could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("cannot create {path}: {source}")]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
}

fn time(sec_f: f64) -> Value {
    let ns = (sec_f * 1e9).round() as u64;
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn pose3(x: f64, y: f64, yaw: f64, z: f64) -> Value {
    json!({
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": (yaw / 2.0).sin(), "w": (yaw / 2.0).cos()}
    })
}

fn vec3_schema() -> Value {
    json!({"type": "object", "properties": {
        "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}})
}

fn pose_schema() -> Value {
    json!({"type": "object", "properties": {
        "position": vec3_schema(),
        "orientation": {"type": "object", "properties": {
            "x": {"type": "number"}, "y": {"type": "number"},
            "z": {"type": "number"}, "w": {"type": "number"}}}}})
}

fn time_schema() -> Value {
    json!({"type": "object", "properties": {
        "sec": {"type": "integer"}, "nsec": {"type": "integer"}}})
}

fn color_schema() -> Value {
    json!({"type": "object", "properties": {
        "r": {"type": "number"}, "g": {"type": "number"},
        "b": {"type": "number"}, "a": {"type": "number"}}})
}

fn schemas() -> [(&'static str, Value); 6] {
    let primitive = |extra: Value| {
        let mut p = json!({"pose": pose_schema(), "size": vec3_schema(), "color": color_schema()});
        if let (Some(o), Some(e)) = (p.as_object_mut(), extra.as_object()) {
            o.extend(e.clone());
        }
        json!({"type": "object", "properties": p})
    };
    let list = |item: Value| json!({"type": "array", "items": item});
    [
        (
            "foxglove.SceneUpdate",
            json!({"title": "foxglove.SceneUpdate", "type": "object", "properties": {
                "deletions": list(json!({"type": "object"})),
                "entities": list(json!({"type": "object", "properties": {
                    "timestamp": time_schema(), "frame_id": {"type": "string"},
                    "id": {"type": "string"}, "lifetime": time_schema(),
                    "frame_locked": {"type": "boolean"},
                    "metadata": list(json!({"type": "object"})),
                    "arrows": list(json!({"type": "object"})),
                    "cubes": list(primitive(json!({}))),
                    "spheres": list(primitive(json!({}))),
                    "cylinders": list(primitive(json!({
                        "bottom_scale": {"type": "number"}, "top_scale": {"type": "number"}}))),
                    "lines": list(json!({"type": "object"})),
                    "triangles": list(json!({"type": "object"})),
                    "texts": list(json!({"type": "object"})),
                    "models": list(json!({"type": "object"}))}}))}}),
        ),
        (
            "deadend.ScenarioMeta",
            json!({"title": "deadend.ScenarioMeta", "type": "object", "properties": {
                "id": {"type": "string"}, "tier": {"type": "string"},
                "realization": {"type": "string"}, "style": {"type": "string"},
                "exit_direction": {"type": "string"}, "actor_id": {"type": "integer"},
                "episode_id": {"type": "integer"}}}),
        ),
        (
            "foxglove.PoseInFrame",
            json!({"title": "foxglove.PoseInFrame", "type": "object", "properties": {
                "timestamp": time_schema(), "frame_id": {"type": "string"},
                "pose": pose_schema()}}),
        ),
        (
            "foxglove.LaserScan",
            json!({"title": "foxglove.LaserScan", "type": "object", "properties": {
                "timestamp": time_schema(), "frame_id": {"type": "string"},
                "pose": pose_schema(), "start_angle": {"type": "number"},
                "end_angle": {"type": "number"},
                "ranges": list(json!({"type": ["number", "null"]})),
                "intensities": list(json!({"type": "number"}))}}),
        ),
        (
            "deadend.Step",
            json!({"title": "deadend.Step", "type": "object", "properties": {
                "step": {"type": "integer"},
                "action": list(json!({"type": "number"})),
                "reward": {"type": "number"}, "collided": {"type": "boolean"},
                "policy_version": {"type": "integer"}}}),
        ),
        (
            "deadend.Scenario",
            json!({"title": "deadend.Scenario", "type": "object",
                "description": "the instance as deadend's scenario files hold it (docs/generator.md)"}),
        ),
    ]
}

const TOPICS: [&str; 6] = [
    "/scenario",
    "/scenario/meta",
    "/robot/pose",
    "/lidar",
    "/step",
    "/scenario/json",
];

/// One episode being written.
pub struct EpisodeRecorder {
    writer: mcap::Writer<BufWriter<File>>,
    channels: [u16; 6],
    sequence: u32,
    dt: f64,
    lidar: LidarSpec,
    path: PathBuf,
}

impl EpisodeRecorder {
    /// Opens `path` and writes the scenario channels at time 0.
    pub fn start(
        path: &Path,
        scenario: &Scenario,
        actor_id: u32,
        episode_id: u64,
        dt: f64,
        lidar: LidarSpec,
    ) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library("deadend-actor")
            .create(BufWriter::new(file))?;
        let mut channels = [0u16; 6];
        for (k, (name, schema)) in schemas().iter().enumerate() {
            let sid = writer.add_schema(name, "jsonschema", schema.to_string().as_bytes())?;
            channels[k] = writer.add_channel(sid, TOPICS[k], "json", &BTreeMap::new())?;
        }
        let mut rec = Self {
            writer,
            channels,
            sequence: 0,
            dt,
            lidar,
            path: path.to_path_buf(),
        };
        rec.write(0, 0.0, &scene(scenario))?;
        rec.write(
            1,
            0.0,
            &json!({
                "id": scenario.id, "tier": scenario.tier.name(),
                "realization": scenario.realization.name(), "style": scenario.style.name(),
                "exit_direction": scenario.exit_direction.name(),
                "actor_id": actor_id, "episode_id": episode_id}),
        )?;
        rec.write(
            5,
            0.0,
            &serde_json::to_value(scenario).expect("a scenario serialises"),
        )?;
        Ok(rec)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write(&mut self, channel: usize, t: f64, v: &Value) -> Result<(), RecordError> {
        let ns = (t * 1e9).round() as u64;
        self.sequence += 1;
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: self.channels[channel],
                sequence: self.sequence,
                log_time: ns,
                publish_time: ns,
            },
            v.to_string().as_bytes(),
        )?;
        Ok(())
    }

    /// The robot's pose after `step` steps (0: at reset).
    pub fn pose(&mut self, step: u32, pose: &Pose) -> Result<(), RecordError> {
        let t = step as f64 * self.dt;
        let v = json!({"timestamp": time(t), "frame_id": "world",
            "pose": pose3(pose.x, pose.y, pose.theta, 0.0)});
        self.write(2, t, &v)
    }

    /// The scan taken at `pose` after `step` steps, the one the next action is chosen on.
    pub fn scan(&mut self, step: u32, pose: &Pose, ranges: &[f32]) -> Result<(), RecordError> {
        let t = step as f64 * self.dt;
        let n = ranges.len().max(1);
        let sensor = pose.transform(crate::Vec2::new(self.lidar.mount_x, 0.0));
        let ranges: Vec<Value> = ranges
            .iter()
            .map(|&r| if r.is_finite() { json!(r) } else { Value::Null })
            .collect();
        let v = json!({"timestamp": time(t), "frame_id": "world",
            "pose": pose3(sensor.x, sensor.y, pose.theta, 0.1),
            "start_angle": 0.0,
            "end_angle": std::f64::consts::TAU * (n - 1) as f64 / n as f64,
            "ranges": ranges, "intensities": []});
        self.write(3, t, &v)
    }

    /// Step `step` (from 1): its action, reward and whether its move was blocked.
    pub fn step(
        &mut self,
        step: u32,
        action: [f32; 2],
        reward: f32,
        collided: bool,
        policy_version: u64,
    ) -> Result<(), RecordError> {
        let t = step as f64 * self.dt;
        let v = json!({"step": step, "action": action, "reward": reward,
            "collided": collided, "policy_version": policy_version});
        self.write(4, t, &v)
    }

    /// Writes the summary and closes the file.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        self.writer.finish()?;
        Ok(self.path)
    }
}

fn scene(s: &Scenario) -> Value {
    let grey = json!({"r": 0.55, "g": 0.55, "b": 0.6, "a": 1.0});
    let cubes: Vec<Value> = s
        .obstacles
        .walls
        .iter()
        .map(|w| {
            json!({"pose": pose3(w.x, w.y, w.yaw, w.height / 2.0),
                "size": {"x": w.length, "y": w.thickness, "z": w.height}, "color": grey})
        })
        .collect();
    let cylinders: Vec<Value> = s
        .obstacles
        .cylinders
        .iter()
        .map(|c| {
            json!({"pose": pose3(c.x, c.y, 0.0, c.height / 2.0),
                "size": {"x": 2.0 * c.radius, "y": 2.0 * c.radius, "z": c.height},
                "bottom_scale": 1.0, "top_scale": 1.0, "color": grey})
        })
        .collect();
    let goal = json!({"pose": pose3(s.goal.x, s.goal.y, 0.0, 0.02),
        "size": {"x": 0.4, "y": 0.4, "z": 0.04},
        "color": {"r": 0.1, "g": 0.8, "b": 0.2, "a": 0.6}});
    json!({"deletions": [], "entities": [{
        "timestamp": time(0.0), "frame_id": "world", "id": s.id,
        "lifetime": time(0.0), "frame_locked": false, "metadata": [],
        "arrows": [], "cubes": cubes, "spheres": [goal], "cylinders": cylinders,
        "lines": [], "triangles": [], "texts": [], "models": []}]})
}
