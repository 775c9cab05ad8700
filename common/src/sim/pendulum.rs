//! Gymnasium's Pendulum-v1 in Rust, the learner's end-to-end check: the same dynamics,
//! reward, limits and start distribution, with the action normalised to [−1, 1] (scaled
//! by the maximum torque 2 N·m, as our policies always act in [−1, 1]).
//!
//! θ̇ ← clip(θ̇ + (3g/(2l)·sin θ + 3/(m l²)·u)·dt, ±8); θ ← θ + θ̇·dt
//! r = −(norm(θ)² + 0.1·θ̇² + 0.001·u²); observation (cos θ, sin θ, θ̇); 200 steps.

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

pub const OBS_DIM: usize = 3;
pub const ACT_DIM: usize = 1;
/// Episode length (Gymnasium's TimeLimit for Pendulum-v1).
pub const MAX_STEPS: u32 = 200;
const MAX_SPEED: f64 = 8.0;
const MAX_TORQUE: f64 = 2.0;
const DT: f64 = 0.05;
const G: f64 = 10.0;
const M: f64 = 1.0;
const L: f64 = 1.0;

/// θ wrapped to [−π, π).
fn angle_normalize(x: f64) -> f64 {
    (x + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI
}

#[derive(Debug, Clone)]
pub struct Pendulum {
    theta: f64,
    theta_dot: f64,
    steps: u32,
    rng: Xoshiro256PlusPlus,
}

/// One step's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendulumStep {
    pub obs: [f32; OBS_DIM],
    pub reward: f32,
    /// Pendulum never terminates; it is truncated at 200 steps.
    pub truncated: bool,
}

impl Pendulum {
    pub fn new(seed: u64) -> Self {
        let mut p = Self {
            theta: 0.0,
            theta_dot: 0.0,
            steps: 0,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
        };
        p.reset();
        p
    }

    /// θ ~ U(−π, π), θ̇ ~ U(−1, 1).
    pub fn reset(&mut self) -> [f32; OBS_DIM] {
        self.theta = self
            .rng
            .random_range(-std::f64::consts::PI..std::f64::consts::PI);
        self.theta_dot = self.rng.random_range(-1.0..1.0);
        self.steps = 0;
        self.obs()
    }

    pub fn obs(&self) -> [f32; OBS_DIM] {
        [
            self.theta.cos() as f32,
            self.theta.sin() as f32,
            self.theta_dot as f32,
        ]
    }

    /// Applies the normalised torque `action` ∈ [−1, 1] (clipped).
    pub fn step(&mut self, action: f32) -> PendulumStep {
        let u = (action as f64).clamp(-1.0, 1.0) * MAX_TORQUE;
        let (th, thdot) = (self.theta, self.theta_dot);
        let cost = angle_normalize(th).powi(2) + 0.1 * thdot * thdot + 0.001 * u * u;
        let new_thdot = (thdot + (3.0 * G / (2.0 * L) * th.sin() + 3.0 / (M * L * L) * u) * DT)
            .clamp(-MAX_SPEED, MAX_SPEED);
        self.theta = th + new_thdot * DT;
        self.theta_dot = new_thdot;
        self.steps += 1;
        PendulumStep {
            obs: self.obs(),
            reward: -cost as f32,
            truncated: self.steps >= MAX_STEPS,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dynamics_match_gymnasium_by_hand() {
        let mut p = Pendulum::new(0);
        p.theta = 0.5;
        p.theta_dot = -0.2;
        let s = p.step(0.25); // u = 0.5
        // cost = 0.25 + 0.1·0.04 + 0.001·0.25 = 0.25425
        assert!((s.reward as f64 + 0.25425).abs() < 1e-6);
        // θ̇' = −0.2 + (15·sin 0.5 + 3·0.5)·0.05
        let thdot = -0.2 + (15.0 * 0.5f64.sin() + 1.5) * 0.05;
        assert!((p.theta_dot - thdot).abs() < 1e-12);
        assert!((p.theta - (0.5 + thdot * 0.05)).abs() < 1e-12);
        assert!(!s.truncated);
        p.theta_dot = 7.9;
        p.step(1.0);
        assert_eq!(p.theta_dot, 8.0, "speed clipped");
        assert!((angle_normalize(3.0 * std::f64::consts::PI) + std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn truncates_at_200_and_is_deterministic() {
        let mut a = Pendulum::new(5);
        let mut b = Pendulum::new(5);
        for i in 0..200 {
            let (sa, sb) = (a.step(0.3), b.step(0.3));
            assert_eq!(sa, sb);
            assert_eq!(sa.truncated, i == 199);
        }
    }
}
