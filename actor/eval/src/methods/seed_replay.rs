//! Seed replay: plays the instance's own seed controls, the proof of escapability. It
//! must reach every goal; anything less means the evaluator and the generator disagree.

use super::{Method, Sensing};
use deadend_common::world::scenario::Scenario;

#[derive(Debug, Default)]
pub struct SeedReplay {
    controls: Vec<[f32; 2]>,
}

impl Method for SeedReplay {
    fn reset(&mut self, scenario: &Scenario) {
        self.controls = scenario
            .controls
            .iter()
            .map(|c| [c.v as f32, c.steer as f32])
            .collect();
    }

    fn act(&mut self, s: &Sensing) -> [f32; 2] {
        // Past the end of the controls: stand still (the episode should be over).
        self.controls
            .get(s.step as usize)
            .copied()
            .unwrap_or([0.0, 0.0])
    }
}
