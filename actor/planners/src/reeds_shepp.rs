//! Reeds–Shepp curves: the shortest paths of a car that drives forwards and backwards
//! with a bounded turning radius (Reeds & Shepp, Pacific J. Math. 145(2), 1990).
//!
//! The formulas are the paper's, with the corrections OMPL's `ReedsSheppStateSpace`
//! makes to 8.4 and 8.11; the 48 words come from 9 base formulas under time flip
//! (x, y, φ) → (−x, y, −φ), reflection (x, y, φ) → (x, −y, −φ) and, for the CCC and
//! CCSC families, the backwards transform. Lengths are in units of the turning radius
//! inside this module and in metres outside it.

use deadend_common::geometry::{Pose, wrap_angle};
use std::f64::consts::{FRAC_PI_2, PI};

/// Slightly negative segment lengths from rounding still count as non-negative.
const ZERO: f64 = 1e-10;

/// One segment's steering.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Steer {
    Left,
    Straight,
    Right,
}

use Steer::{Left as L, Right as R, Straight as S};

/// The 18 word shapes; each is used with its lengths as given and time-flipped.
const WORDS: [&[Steer]; 18] = [
    &[L, R, L],
    &[R, L, R],
    &[L, R, L, R],
    &[R, L, R, L],
    &[L, R, S, L],
    &[R, L, S, R],
    &[L, S, R, L],
    &[R, S, L, R],
    &[L, R, S, R],
    &[R, L, S, L],
    &[R, S, R, L],
    &[L, S, L, R],
    &[L, S, R],
    &[R, S, L],
    &[L, S, L],
    &[R, S, R],
    &[L, R, S, L, R],
    &[R, L, S, R, L],
];

/// A Reeds–Shepp path: segments of signed length (negative: reversing), metres.
#[derive(Debug, Clone, PartialEq)]
pub struct ReedsSheppPath {
    pub segments: Vec<(Steer, f64)>,
    /// Turning radius, m.
    pub radius: f64,
}

impl ReedsSheppPath {
    /// Total length, m.
    pub fn length(&self) -> f64 {
        self.segments.iter().map(|(_, l)| l.abs()).sum()
    }

    /// Poses every `step` metres (at least the start and the end) from `start`, each
    /// tagged with its direction of travel (+1 forward, −1 reverse).
    pub fn sample(&self, start: &Pose, step: f64) -> Vec<(Pose, f64)> {
        let mut out = Vec::new();
        let mut pose = *start;
        let first_dir = self
            .segments
            .iter()
            .find(|(_, l)| l.abs() > 0.0)
            .map_or(1.0, |(_, l)| l.signum());
        out.push((pose, first_dir));
        for &(steer, len) in &self.segments {
            if len.abs() <= 0.0 {
                continue;
            }
            let n = (len.abs() / step).ceil().max(1.0) as usize;
            let base = pose;
            for k in 1..=n {
                let s = len * k as f64 / n as f64;
                pose = advance(&base, steer, s, self.radius);
                out.push((pose, len.signum()));
            }
        }
        out
    }
}

/// The pose reached from `p` after arc length `s` (signed) of `steer` at `radius`.
pub fn advance(p: &Pose, steer: Steer, s: f64, radius: f64) -> Pose {
    let (x, y, th) = (p.x, p.y, p.theta);
    match steer {
        Steer::Straight => Pose::new(x + s * th.cos(), y + s * th.sin(), th),
        Steer::Left => {
            let phi = s / radius;
            Pose::new(
                x + radius * ((th + phi).sin() - th.sin()),
                y - radius * ((th + phi).cos() - th.cos()),
                wrap_angle(th + phi),
            )
        }
        Steer::Right => {
            let phi = s / radius;
            Pose::new(
                x - radius * ((th - phi).sin() - th.sin()),
                y + radius * ((th - phi).cos() - th.cos()),
                wrap_angle(th - phi),
            )
        }
    }
}

/// The shortest Reeds–Shepp path from `from` to `to` at turning radius `radius` (m).
pub fn shortest(from: &Pose, to: &Pose, radius: f64) -> ReedsSheppPath {
    let (dx, dy) = (to.x - from.x, to.y - from.y);
    let (s, c) = from.theta.sin_cos();
    let x = (c * dx + s * dy) / radius;
    let y = (-s * dx + c * dy) / radius;
    let phi = to.theta - from.theta;
    let mut best = Best {
        length: f64::INFINITY,
        word: 0,
        lengths: [0.0; 5],
    };
    csc(x, y, phi, &mut best);
    ccc(x, y, phi, &mut best);
    cccc(x, y, phi, &mut best);
    ccsc(x, y, phi, &mut best);
    ccscc(x, y, phi, &mut best);
    let word = WORDS[best.word];
    ReedsSheppPath {
        segments: word
            .iter()
            .zip(best.lengths)
            .map(|(&st, l)| (st, l * radius))
            .collect(),
        radius,
    }
}

/// Length of the shortest path, m (the heuristic's Reeds–Shepp term).
pub fn distance(from: &Pose, to: &Pose, radius: f64) -> f64 {
    shortest(from, to, radius).length()
}

struct Best {
    length: f64,
    word: usize,
    lengths: [f64; 5],
}

impl Best {
    fn offer(&mut self, word: usize, (lengths, n): Lengths) {
        let l: f64 = lengths[..n].iter().map(|x| x.abs()).sum();
        if l < self.length {
            self.length = l;
            self.word = word;
            self.lengths = lengths;
        }
    }
}

/// Angle in (−π, π].
fn mod2pi(x: f64) -> f64 {
    let v = x % (2.0 * PI);
    if v < -PI {
        v + 2.0 * PI
    } else if v > PI {
        v - 2.0 * PI
    } else {
        v
    }
}

fn polar(x: f64, y: f64) -> (f64, f64) {
    (x.hypot(y), y.atan2(x))
}

fn tau_omega(u: f64, v: f64, xi: f64, eta: f64, phi: f64) -> (f64, f64) {
    let delta = mod2pi(u - v);
    let a = u.sin() - delta.sin();
    let b = u.cos() - delta.cos() - 1.0;
    let t1 = (eta * a - xi * b).atan2(xi * a + eta * b);
    let t2 = 2.0 * (delta.cos() - v.cos() - u.cos()) + 3.0;
    let tau = if t2 < 0.0 {
        mod2pi(t1 + PI)
    } else {
        mod2pi(t1)
    };
    (tau, mod2pi(tau - u + v - phi))
}

type Formula = fn(f64, f64, f64) -> Option<(f64, f64, f64)>;

/// A word's segment lengths (the first `n` of 5), without allocating: the search's
/// analytic shots and the heuristic table evaluate millions of these.
type Lengths = ([f64; 5], usize);

fn len3(a: f64, b: f64, c: f64) -> Lengths {
    ([a, b, c, 0.0, 0.0], 3)
}

fn len4(a: f64, b: f64, c: f64, d: f64) -> Lengths {
    ([a, b, c, d, 0.0], 4)
}

/// 8.1: L⁺S⁺L⁺.
fn lp_sp_lp(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (u, t) = polar(x - phi.sin(), y - 1.0 + phi.cos());
    if t >= -ZERO {
        let v = mod2pi(phi - t);
        if v >= -ZERO {
            return Some((t, u, v));
        }
    }
    None
}

/// 8.2: L⁺S⁺R⁺.
fn lp_sp_rp(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (u1, t1) = polar(x + phi.sin(), y - 1.0 - phi.cos());
    let u1 = u1 * u1;
    if u1 >= 4.0 {
        let u = (u1 - 4.0).sqrt();
        let theta = 2.0f64.atan2(u);
        let t = mod2pi(t1 + theta);
        let v = mod2pi(t - phi);
        return (t >= -ZERO && v >= -ZERO).then_some((t, u, v));
    }
    None
}

/// 8.3/8.4: L⁺R⁻L.
fn lp_rm_l(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (u1, theta) = polar(x - phi.sin(), y - 1.0 + phi.cos());
    if u1 <= 4.0 {
        let u = -2.0 * (0.25 * u1).asin();
        let t = mod2pi(theta + 0.5 * u + PI);
        let v = mod2pi(phi - t + u);
        return (t >= -ZERO && u <= ZERO).then_some((t, u, v));
    }
    None
}

/// 8.7: L⁺R⁺L⁻R⁻.
fn lp_rup_lum_rm(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (xi, eta) = (x + phi.sin(), y - 1.0 - phi.cos());
    let rho = 0.25 * (2.0 + xi.hypot(eta));
    if rho <= 1.0 {
        let u = rho.acos();
        let (t, v) = tau_omega(u, -u, xi, eta, phi);
        return (t >= -ZERO && v <= ZERO).then_some((t, u, v));
    }
    None
}

/// 8.8: L⁺R⁻L⁻R⁺.
fn lp_rum_lum_rp(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (xi, eta) = (x + phi.sin(), y - 1.0 - phi.cos());
    let rho = (20.0 - xi * xi - eta * eta) / 16.0;
    if (0.0..=1.0).contains(&rho) {
        let u = -rho.acos();
        if u >= -0.5 * PI {
            let (t, v) = tau_omega(u, u, xi, eta, phi);
            return (t >= -ZERO && v >= -ZERO).then_some((t, u, v));
        }
    }
    None
}

/// 8.9: L⁺R⁻(π/2)S⁻L⁻.
fn lp_rm_sm_lm(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (rho, theta) = polar(x - phi.sin(), y - 1.0 + phi.cos());
    if rho >= 2.0 {
        let r = (rho * rho - 4.0).sqrt();
        let u = 2.0 - r;
        let t = mod2pi(theta + r.atan2(-2.0));
        let v = mod2pi(phi - FRAC_PI_2 - t);
        return (t >= -ZERO && u <= ZERO && v <= ZERO).then_some((t, u, v));
    }
    None
}

/// 8.10: L⁺R⁻(π/2)S⁻R⁻.
fn lp_rm_sm_rm(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (xi, eta) = (x + phi.sin(), y - 1.0 - phi.cos());
    let (rho, theta) = polar(-eta, xi);
    if rho >= 2.0 {
        let t = theta;
        let u = 2.0 - rho;
        let v = mod2pi(t + FRAC_PI_2 - phi);
        return (t >= -ZERO && u <= ZERO && v <= ZERO).then_some((t, u, v));
    }
    None
}

/// 8.11: L⁺R⁻(π/2)S⁻L⁻(π/2)R⁺.
fn lp_rm_s_lm_rp(x: f64, y: f64, phi: f64) -> Option<(f64, f64, f64)> {
    let (xi, eta) = (x + phi.sin(), y - 1.0 - phi.cos());
    let (rho, _) = polar(xi, eta);
    if rho >= 2.0 {
        let u = 4.0 - (rho * rho - 4.0).sqrt();
        if u <= ZERO {
            let t = mod2pi(((4.0 - u) * xi - 2.0 * eta).atan2(-2.0 * xi + (u - 4.0) * eta));
            let v = mod2pi(t - phi);
            return (t >= -ZERO && v >= -ZERO).then_some((t, u, v));
        }
    }
    None
}

/// Tries `f` on the goal as given, time-flipped, reflected and both; `plain` and
/// `reflected` are the words, `layout` turns (t, u, v) into the word's lengths.
fn four_ways(
    f: Formula,
    (x, y, phi): (f64, f64, f64),
    (plain, reflected): (usize, usize),
    layout: impl Fn(f64, f64, f64) -> Lengths,
    best: &mut Best,
) {
    let neg = |(mut l, n): Lengths| {
        l.iter_mut().for_each(|x| *x = -*x);
        (l, n)
    };
    if let Some((t, u, v)) = f(x, y, phi) {
        best.offer(plain, layout(t, u, v));
    }
    if let Some((t, u, v)) = f(-x, y, -phi) {
        best.offer(plain, neg(layout(t, u, v)));
    }
    if let Some((t, u, v)) = f(x, -y, -phi) {
        best.offer(reflected, layout(t, u, v));
    }
    if let Some((t, u, v)) = f(-x, -y, phi) {
        best.offer(reflected, neg(layout(t, u, v)));
    }
}

/// The backwards transform of a goal (the same word driven end to start).
fn backwards(x: f64, y: f64, phi: f64) -> (f64, f64, f64) {
    let (s, c) = phi.sin_cos();
    (x * c + y * s, x * s - y * c, phi)
}

fn csc(x: f64, y: f64, phi: f64, best: &mut Best) {
    four_ways(lp_sp_lp, (x, y, phi), (14, 15), len3, best);
    four_ways(lp_sp_rp, (x, y, phi), (12, 13), len3, best);
}

fn ccc(x: f64, y: f64, phi: f64, best: &mut Best) {
    four_ways(lp_rm_l, (x, y, phi), (0, 1), len3, best);
    let b = backwards(x, y, phi);
    four_ways(lp_rm_l, b, (0, 1), |t, u, v| len3(v, u, t), best);
}

fn cccc(x: f64, y: f64, phi: f64, best: &mut Best) {
    four_ways(
        lp_rup_lum_rm,
        (x, y, phi),
        (2, 3),
        |t, u, v| len4(t, u, -u, v),
        best,
    );
    four_ways(
        lp_rum_lum_rp,
        (x, y, phi),
        (2, 3),
        |t, u, v| len4(t, u, u, v),
        best,
    );
}

fn ccsc(x: f64, y: f64, phi: f64, best: &mut Best) {
    let h = -FRAC_PI_2;
    four_ways(
        lp_rm_sm_lm,
        (x, y, phi),
        (4, 5),
        |t, u, v| len4(t, h, u, v),
        best,
    );
    four_ways(
        lp_rm_sm_rm,
        (x, y, phi),
        (8, 9),
        |t, u, v| len4(t, h, u, v),
        best,
    );
    let b = backwards(x, y, phi);
    four_ways(lp_rm_sm_lm, b, (6, 7), |t, u, v| len4(v, u, h, t), best);
    four_ways(lp_rm_sm_rm, b, (10, 11), |t, u, v| len4(v, u, h, t), best);
}

fn ccscc(x: f64, y: f64, phi: f64, best: &mut Best) {
    let h = -FRAC_PI_2;
    four_ways(
        lp_rm_s_lm_rp,
        (x, y, phi),
        (16, 17),
        |t, u, v| ([t, h, u, h, v], 5),
        best,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn close(a: &Pose, b: &Pose, tol: f64) -> bool {
        (a.x - b.x).abs() < tol
            && (a.y - b.y).abs() < tol
            && wrap_angle(a.theta - b.theta).abs() < tol
    }

    /// Driving the chosen word lands on the goal, for random pose pairs at every
    /// scale: every formula and transform that wins somewhere is exercised.
    #[test]
    fn every_path_reaches_its_goal() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let mut words = std::collections::BTreeSet::new();
        for _ in 0..20_000 {
            let scale = [0.3, 1.0, 4.0][rng.random_range(0..3)];
            let a = Pose::new(
                rng.random_range(-scale..scale),
                rng.random_range(-scale..scale),
                rng.random_range(-PI..PI),
            );
            let b = Pose::new(
                rng.random_range(-scale..scale),
                rng.random_range(-scale..scale),
                rng.random_range(-PI..PI),
            );
            let r = 0.2784;
            let p = shortest(&a, &b, r);
            assert!(p.length().is_finite(), "no word from {a:?} to {b:?}");
            let end = p.sample(&a, 0.05).last().unwrap().0;
            assert!(
                close(&end, &b, 1e-6),
                "{a:?} → {b:?} ends at {end:?} via {p:?}"
            );
            // Never shorter than the straight line, symmetric in its ends.
            let line = (b.x - a.x).hypot(b.y - a.y);
            assert!(p.length() >= line - 1e-9);
            let back = distance(&b, &a, r);
            assert!((back - p.length()).abs() < 1e-6, "{back} vs {}", p.length());
            words.insert(p.segments.iter().map(|s| s.0 as u8).collect::<Vec<_>>());
        }
        assert!(words.len() >= 15, "only {} word shapes won", words.len());
    }

    /// Known cases: a straight line, a quarter turn, and reversing straight back.
    #[test]
    fn simple_cases() {
        let o = Pose::new(0.0, 0.0, 0.0);
        let r = 0.5;
        assert!((distance(&o, &Pose::new(2.0, 0.0, 0.0), r) - 2.0).abs() < 1e-9);
        assert!((distance(&o, &Pose::new(-1.5, 0.0, 0.0), r) - 1.5).abs() < 1e-9);
        let quarter = distance(&o, &Pose::new(r, r, FRAC_PI_2), r);
        assert!((quarter - r * FRAC_PI_2).abs() < 1e-9, "{quarter}");
        let back = shortest(&o, &Pose::new(-1.5, 0.0, 0.0), r);
        assert!(back.segments.iter().all(|s| s.1 <= 1e-12));
    }
}
