//! Follow-the-Gap (F1TENTH's reactive planner) with the paper's reverse-turn rule.
//!
//! Each step: clip the ranges at `max_range` and smooth them with a moving average;
//! in the forward field of view, zero a safety bubble around the closest return;
//! find the gaps (runs of beams farther than `gap_range`), pick the widest, and steer
//! at its midpoint. With `goal_aware` (method `ftg-goal`, ours, not the paper's) it
//! steers straight at the goal instead whenever the goal's bearing lies inside a gap
//! and no return along it is nearer than the goal: the plain planner ignores the goal
//! and can drive past an open exit. Speed falls with forward clearance. When the
//! clearance ahead drops below `reverse_clearance`, it backs up for `reverse_steps`
//! steps with the wheels turned so that the nose swings toward the widest gap (the
//! paper's rule, since FTG itself never reverses), unless the rear is blocked too.

use super::{Method, Sensing};
use deadend_common::world::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// FTG parameters; every default is the value shown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FtgConfig {
    /// Ranges are clipped here, m (3.0).
    pub max_range: f64,
    /// Moving-average window, beams (5).
    pub smooth_window: usize,
    /// Half-width of the forward field of view, degrees (100).
    pub fov_half_deg: f64,
    /// Safety bubble radius around the closest return, m (0.25: robot half-diagonal
    /// plus a margin).
    pub bubble_radius: f64,
    /// A beam belongs to a gap when farther than this, m (0.45).
    pub gap_range: f64,
    /// Steering gain on the target bearing (1.5).
    pub steer_gain: f64,
    /// Steering limit of the robot, rad (0.645: δ = 0.645·δ̂).
    pub max_steer: f64,
    /// Forward speed command at full clearance (0.6) and least forward command (0.15).
    pub speed_max: f64,
    pub speed_min: f64,
    /// Clearance in the ±`front_half_deg` cone ahead that triggers reversing, m, from
    /// the sensor (0.30).
    pub reverse_clearance: f64,
    pub front_half_deg: f64,
    /// Steps of the reverse turn (8) and its speed command (−0.5).
    pub reverse_steps: u32,
    pub reverse_speed: f64,
    /// Rear clearance below which it will not back up, m (0.22).
    pub rear_clearance: f64,
    /// Steer at the goal when it is visible through a gap (false: the paper's FTG).
    pub goal_aware: bool,
}

impl Default for FtgConfig {
    fn default() -> Self {
        Self {
            max_range: 3.0,
            smooth_window: 5,
            fov_half_deg: 100.0,
            bubble_radius: 0.25,
            gap_range: 0.45,
            steer_gain: 1.5,
            max_steer: 0.645,
            speed_max: 0.6,
            speed_min: 0.15,
            reverse_clearance: 0.30,
            front_half_deg: 20.0,
            reverse_steps: 8,
            reverse_speed: -0.5,
            rear_clearance: 0.22,
            goal_aware: false,
        }
    }
}

#[derive(Debug, Clone)]
pub struct FollowTheGap {
    cfg: FtgConfig,
    /// Steps of reverse turn left, and the steering it holds.
    reversing: u32,
    reverse_steer: f32,
    smoothed: Vec<f64>,
    /// Beams in the field of view ordered by bearing, for the scan size last seen.
    fov_order: Vec<usize>,
    fov_beams: usize,
}

impl FollowTheGap {
    pub fn new(cfg: FtgConfig) -> Self {
        Self {
            cfg,
            reversing: 0,
            reverse_steer: 0.0,
            smoothed: Vec::new(),
            fov_order: Vec::new(),
            fov_beams: 0,
        }
    }
}

/// Signed bearing of beam `i` of `n`, in (−π, π].
fn bearing(i: usize, n: usize) -> f64 {
    let a = i as f64 * TAU / n as f64;
    if a > PI { a - TAU } else { a }
}

/// Least range within ±`half` rad of `centre` (rad).
fn min_in_cone(r: &[f64], centre: f64, half: f64) -> f64 {
    let n = r.len();
    (0..n)
        .filter(|&i| deadend_common::geometry::wrap_angle(bearing(i, n) - centre).abs() <= half)
        .map(|i| r[i])
        .fold(f64::INFINITY, f64::min)
}

/// `r` with the safety bubble around the closest return in view (`order`; the lowest
/// beam among equals) cut to 0: every beam within the angle `radius` subtends there.
fn with_bubble(r: &[f64], order: &[usize], radius: f64) -> Vec<f64> {
    let n = r.len();
    let mut free = r.to_vec();
    if let Some(&closest) = order
        .iter()
        .min_by(|&&a, &&b| r[a].total_cmp(&r[b]).then(a.cmp(&b)))
    {
        let d = r[closest].max(1e-3);
        let half = (radius / d).min(1.0).asin().max(TAU / n as f64);
        let centre = bearing(closest, n);
        for (i, f) in free.iter_mut().enumerate() {
            if deadend_common::geometry::wrap_angle(bearing(i, n) - centre).abs() <= half {
                *f = 0.0;
            }
        }
    }
    free
}

/// The widest gap: the longest run of in-view beams (`order`, by bearing) whose free
/// range exceeds `gap_range`, as (first, last) positions in `order`; the earlier on ties.
fn widest_gap(order: &[usize], free: &[f64], gap_range: f64) -> Option<(usize, usize)> {
    let mut best: Option<(usize, usize)> = None;
    let mut start = None;
    for (k, &i) in order.iter().enumerate() {
        let open = free[i] > gap_range;
        match (open, start) {
            (true, None) => start = Some(k),
            (false, Some(a)) => {
                if best.is_none_or(|(x, y)| k - a > y + 1 - x) {
                    best = Some((a, k - 1));
                }
                start = None;
            }
            _ => {}
        }
    }
    if let Some(a) = start
        && best.is_none_or(|(x, y)| order.len() - a > y + 1 - x)
    {
        best = Some((a, order.len() - 1));
    }
    best
}

impl Method for FollowTheGap {
    fn reset(&mut self, _scenario: &Scenario) {
        self.reversing = 0;
    }

    fn act(&mut self, s: &Sensing) -> [f32; 2] {
        let c = self.cfg;
        let n = s.ranges.len();
        let clipped: Vec<f64> = s
            .ranges
            .iter()
            .map(|&r| (r as f64).min(c.max_range))
            .collect();
        // Circular moving average.
        let w = c.smooth_window.max(1);
        self.smoothed.clear();
        self.smoothed.extend((0..n).map(|i| {
            (0..w)
                .map(|k| clipped[(i + n + k - w / 2) % n])
                .sum::<f64>()
                / w as f64
        }));
        let r = &self.smoothed;
        let front = min_in_cone(&clipped, 0.0, c.front_half_deg.to_radians());
        let rear = min_in_cone(&clipped, PI, c.front_half_deg.to_radians());
        let fov = c.fov_half_deg.to_radians();
        if self.fov_beams != n {
            self.fov_order = (0..n).filter(|&i| bearing(i, n).abs() <= fov).collect();
            self.fov_order
                .sort_by(|&a, &b| bearing(a, n).total_cmp(&bearing(b, n)));
            self.fov_beams = n;
        }
        let order = &self.fov_order;
        let free = with_bubble(r, order, c.bubble_radius);
        let gap_bearing = widest_gap(order, &free, c.gap_range).map(|(a, b)| {
            let (x, y) = (bearing(order[a], n), bearing(order[b], n));
            (x + y) / 2.0
        });

        if self.reversing > 0 {
            self.reversing -= 1;
            if rear > c.rear_clearance {
                return [c.reverse_speed as f32, self.reverse_steer];
            }
            self.reversing = 0;
        }
        if front < c.reverse_clearance && rear > c.rear_clearance {
            // Backing with the wheels turned away from the gap swings the nose toward it.
            let side = gap_bearing.unwrap_or(0.0);
            self.reverse_steer = if side >= 0.0 { -1.0 } else { 1.0 };
            self.reversing = c.reverse_steps.saturating_sub(1);
            return [c.reverse_speed as f32, self.reverse_steer];
        }
        // The goal, when it is visible through a gap.
        let goal = s.goal - s.odom.position();
        let goal_bearing =
            deadend_common::geometry::wrap_angle(goal.y.atan2(goal.x) - s.odom.theta);
        let goal_beam = ((goal_bearing.rem_euclid(TAU)) * n as f64 / TAU).round() as usize % n;
        let goal_clear = c.goal_aware
            && goal_bearing.abs() <= fov
            && free[goal_beam] > c.gap_range
            && min_in_cone(
                &clipped,
                goal_bearing,
                (c.bubble_radius / goal.norm().max(0.3)).min(1.0).asin(),
            ) >= goal.norm().min(c.max_range);
        let target = if goal_clear {
            Some(goal_bearing)
        } else {
            gap_bearing
        };
        match target {
            Some(t) => {
                let steer = (c.steer_gain * t / c.max_steer).clamp(-1.0, 1.0);
                let clearance = (front / c.max_range).clamp(0.0, 1.0);
                let v = c.speed_min + (c.speed_max - c.speed_min) * clearance;
                [v as f32, steer as f32]
            }
            // No gap at all: back up straight if possible.
            None if rear > c.rear_clearance => [c.reverse_speed as f32, 0.0],
            None => [0.0, 0.0],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use deadend_common::geometry::{Pose, Vec2};

    fn sense<'a>(
        ranges: &'a [f32],
        obs: &'a [f32; deadend_common::OBS_DIM],
        goal: Vec2,
    ) -> Sensing<'a> {
        Sensing {
            ranges,
            odom: Pose {
                x: 0.0,
                y: 0.0,
                theta: 0.0,
            },
            goal,
            obs,
            step: 0,
        }
    }

    #[test]
    fn steers_into_the_open_side_and_reverses_when_blocked() {
        let obs = [0.0; deadend_common::OBS_DIM];
        let mut ftg = FollowTheGap::new(FtgConfig::default());
        // A wall 0.3 m away on the right (−90°..−30°), open elsewhere: the bubble round
        // it leaves the widest gap left of ahead, so it steers left.
        let ranges: Vec<f32> = (0..360)
            .map(|i| if (270..330).contains(&i) { 0.3 } else { 5.0 })
            .collect();
        let a = ftg.act(&sense(&ranges, &obs, Vec2::new(-5.0, 0.0)));
        assert!(a[0] > 0.0 && a[1] > 0.2, "{a:?}");
        // A wall 0.2 m ahead, room behind, the only gap on the left: back up with the
        // wheels turned right, which swings the nose left.
        let ranges: Vec<f32> = (0..360)
            .map(|i| match i {
                i if !(30..330).contains(&i) => 0.2,
                i if i < 180 => 3.0,
                _ => 0.4,
            })
            .collect();
        let a = ftg.act(&sense(&ranges, &obs, Vec2::new(-5.0, 0.0)));
        assert!(a[0] < 0.0 && a[1] < 0.0, "{a:?}");
        // It keeps reversing for the configured steps while the rear is clear.
        let b = ftg.act(&sense(&ranges, &obs, Vec2::new(-5.0, 0.0)));
        assert_eq!(a, b);
        // With goal_aware, a visible goal through open space is driven at directly; the
        // paper's FTG steers at the middle of the (whole, open) field of view instead.
        let open = vec![6.0f32; 360];
        let mut ftg = FollowTheGap::new(FtgConfig {
            goal_aware: true,
            ..FtgConfig::default()
        });
        let a = ftg.act(&sense(&open, &obs, Vec2::new(2.0, 0.5)));
        let want = (0.5f64.atan2(2.0) * 1.5 / 0.645) as f32;
        assert!((a[1] - want).abs() < 1e-3, "{a:?} vs {want}");
        let mut plain = FollowTheGap::new(FtgConfig::default());
        let b = plain.act(&sense(&open, &obs, Vec2::new(2.0, 0.5)));
        assert!((b[1] - want).abs() > 0.1, "{b:?}");
    }
}
