//! TEB's objective over the band and its gradient: the weighted sum of squared hinge
//! penalties of teb_local_planner's edges (g2o's least squares), as an argmin problem
//! over [x, y, θ of poses 1..n−1, then ΔT of every interval]. The gradient is central
//! differences over each parameter's own terms (the default, every published TEB row)
//! or analytic ([`TebGradient`]).

use super::{Teb, TebGradient};
use crate::occupancy::OccupancyGrid;
use argmin::core::{CostFunction, Error as ArgminError, Gradient};
use deadend_common::geometry::{Pose, Vec2, wrap_angle};

/// Hinge: how far `x` exceeds `bound − ε` (0 below).
fn above(x: f64, bound: f64, eps: f64) -> f64 {
    (x - (bound - eps)).max(0.0)
}

/// Hinge: how far `x` falls short of `bound + ε` (0 above).
fn below(x: f64, bound: f64, eps: f64) -> f64 {
    ((bound + eps) - x).max(0.0)
}

/// A footprint circle's centre `off` ahead of (x, y) at heading (sin θ, cos θ), with the
/// arithmetic of `Pose::transform`'s rotation of (off, 0), so every term sees one centre.
#[inline]
fn circle_centre(px: f64, py: f64, (s, c): (f64, f64), off: f64) -> Vec2 {
    Vec2::new(px, py) + Vec2::new(c * off - s * 0.0, s * off + c * 0.0)
}

/// The shortest interval an edge divides by, s.
const MIN_DT: f64 = 0.01;

#[derive(Clone, Copy)]
pub(super) struct BandCost<'a> {
    pub(super) teb: &'a Teb,
    pub(super) grid: &'a OccupancyGrid,
    pub(super) first: Pose,
    pub(super) last: Pose,
    pub(super) n: usize,
    pub(super) v0: f64,
    /// Each interval's direction of motion, ±1, where it is held rather than read
    /// from the chord ([`TebGradient::CentralDifferencesFixedDirection`]).
    pub(super) directions: Option<&'a [f64]>,
}

/// Signed speed and yaw rate of one interval with their partial derivatives.
struct Motion {
    v: f64,
    omega: f64,
    /// The interval, max(ΔT, 0.01) s.
    dt: f64,
    /// ∂v/∂d for the chord d = b − a.
    v_d: Vec2,
    /// ∂v/∂ΔT and ∂ω/∂ΔT.
    v_dt: f64,
    omega_dt: f64,
    /// ∂ω/∂θ_b = −∂ω/∂θ_a.
    omega_theta: f64,
    /// ∂dt/∂ΔT: 1, or 0 where the interval is clamped at 0.01 s.
    dt_dt: f64,
}

/// ∂/∂(x, y, θ) of one pose.
type PoseGradient = [f64; 3];

impl<'a> BandCost<'a> {
    /// The objective over `band`'s inner poses and intervals, its two ends pinned, for
    /// a robot now moving at `v0` m/s.
    pub(super) fn new(teb: &'a Teb, grid: &'a OccupancyGrid, band: &super::Band, v0: f64) -> Self {
        let n = band.poses.len();
        Self {
            teb,
            grid,
            first: band.poses[0],
            last: band.poses[n - 1],
            n,
            v0,
            directions: None,
        }
    }

    pub(super) fn pack(&self, band: &super::Band) -> Vec<f64> {
        let mut x = Vec::with_capacity(3 * (self.n - 2) + self.n - 1);
        for p in &band.poses[1..self.n - 1] {
            x.extend([p.x, p.y, p.theta]);
        }
        x.extend(&band.dts);
        x
    }

    pub(super) fn unpack(&self, x: &[f64], band: &mut super::Band) {
        for i in 1..self.n - 1 {
            let k = 3 * (i - 1);
            band.poses[i] = Pose::new(x[k], x[k + 1], wrap_angle(x[k + 2]));
        }
        let t0 = self.first_interval();
        for (i, dt) in band.dts.iter_mut().enumerate() {
            *dt = x[t0 + i].max(MIN_DT);
        }
    }

    /// Index of ΔT₀ in the parameters.
    fn first_interval(&self) -> usize {
        3 * (self.n - 2)
    }

    fn pose(&self, x: &[f64], i: usize) -> Pose {
        if i == 0 {
            self.first
        } else if i == self.n - 1 {
            self.last
        } else {
            let k = 3 * (i - 1);
            Pose::new(x[k], x[k + 1], x[k + 2])
        }
    }

    /// (sin θ, cos θ) of every pose of `x`: the trigonometry the terms share, computed
    /// once per evaluation rather than in every term that needs it.
    fn trig(&self, x: &[f64]) -> Vec<(f64, f64)> {
        (0..self.n)
            .map(|i| self.pose(x, i).theta.sin_cos())
            .collect()
    }

    /// TEB's objective: Σ w·e² over its edges.
    pub(super) fn total(&self, x: &[f64]) -> f64 {
        // The line search calls this often: a band of at most 64 poses keeps its
        // trigonometry on the stack.
        let mut stack = [(0.0, 0.0); 64];
        let heap;
        let trig: &[(f64, f64)] = if self.n <= stack.len() {
            for (i, t) in stack[..self.n].iter_mut().enumerate() {
                *t = self.pose(x, i).theta.sin_cos();
            }
            &stack[..self.n]
        } else {
            heap = self.trig(x);
            &heap
        };
        (0..self.n - 1).map(|i| self.edge(x, i, trig)).sum::<f64>()
            + (1..self.n - 1).map(|i| self.obstacle(x, i)).sum::<f64>()
    }

    /// Signed speed and yaw rate of interval i, and the interval (≥ 0.01 s).
    fn motion(&self, x: &[f64], i: usize, trig: &[(f64, f64)]) -> (f64, f64, f64) {
        let (a, b) = (self.pose(x, i), self.pose(x, i + 1));
        let dti = x[self.first_interval() + i].max(MIN_DT);
        let d = b.position() - a.position();
        let dir = match self.directions {
            Some(held) => held[i],
            None => Self::direction(d, trig[i]),
        };
        (
            dir * d.norm() / dti,
            wrap_angle(b.theta - a.theta) / dti,
            dti,
        )
    }

    /// +1 where chord `d` points along the heading (sin θ, cos θ) `trig`, else −1.
    fn direction(d: Vec2, (sa, ca): (f64, f64)) -> f64 {
        let along = d.x * ca + d.y * sa;
        if along >= 0.0 { 1.0 } else { -1.0 }
    }

    /// [`motion`](Self::motion) with its partial derivatives; the direction (the sign
    /// of the chord along a's heading) is piecewise constant.
    fn motion_partials(&self, x: &[f64], i: usize, trig: &[(f64, f64)]) -> Motion {
        let (v, omega, dt) = self.motion(x, i, trig);
        let d = self.pose(x, i + 1).position() - self.pose(x, i).position();
        let dist = d.norm();
        let dt_dt = if x[self.first_interval() + i] > MIN_DT {
            1.0
        } else {
            0.0
        };
        // v = ±|d| / ΔT, so ∂v/∂d = ±d / (|d| ΔT) = v d / |d|².
        let v_d = if dist > 0.0 {
            d.scale(v / (dist * dist))
        } else {
            Vec2::new(0.0, 0.0)
        };
        Motion {
            v,
            omega,
            dt,
            v_d,
            v_dt: -v / dt * dt_dt,
            omega_dt: -omega / dt * dt_dt,
            omega_theta: 1.0 / dt,
            dt_dt,
        }
    }

    /// The terms of interval i: kinematics, limits, time, and acceleration from
    /// interval i − 1 (the robot's speed for the first). Depends on poses i − 1 … i + 1
    /// and intervals i − 1, i only.
    fn edge(&self, x: &[f64], i: usize, trig: &[(f64, f64)]) -> f64 {
        let c = &self.teb.cfg;
        let eps = c.penalty_epsilon;
        let raw_dt = x[self.first_interval() + i];
        let (a, b) = (self.pose(x, i), self.pose(x, i + 1));
        let mut cost = 1e4 * below(raw_dt, MIN_DT, 0.0).powi(2);
        let d = b.position() - a.position();
        let dist = d.norm();
        let dtheta = wrap_angle(b.theta - a.theta);
        // Non-holonomic: both headings agree with the chord, |(h_a + h_b) × d|.
        let (sa, ca) = trig[i];
        let (sb, cb) = trig[i + 1];
        let nh = (ca + cb) * d.y - (sa + sb) * d.x;
        cost += c.weight_kinematics_nh * nh * nh;
        // Forward drive preferred (backwards allowed: small weight).
        let along = d.x * ca + d.y * sa;
        cost += c.weight_kinematics_forward_drive * below(along, 0.0, 0.0).powi(2);
        // Minimum turning radius: r = dist / |Δθ|.
        if dtheta.abs() > 1e-6 {
            let r = dist / dtheta.abs();
            cost += c.weight_kinematics_turning_radius
                * below(r, self.teb.min_turning_radius, eps).powi(2);
        }
        let (v, omega, dti) = self.motion(x, i, trig);
        cost += c.weight_max_vel_x
            * (above(v, c.max_vel_x, eps).powi(2) + below(v, -c.max_vel_x_backwards, eps).powi(2));
        cost += c.weight_max_vel_theta * above(omega.abs(), c.max_vel_theta, eps).powi(2);
        let (prev_v, prev_omega, span) = if i == 0 {
            (self.v0, 0.0, dti)
        } else {
            let (pv, po, pdt) = self.motion(x, i - 1, trig);
            (pv, po, 0.5 * (pdt + dti))
        };
        let acc = (v - prev_v) / span;
        let alpha = (omega - prev_omega) / span;
        cost += c.weight_acc_lim_x * above(acc.abs(), c.acc_lim_x, eps).powi(2);
        cost += c.weight_acc_lim_theta * above(alpha.abs(), c.acc_lim_theta, eps).powi(2);
        cost + c.weight_optimaltime * dti * dti
    }

    /// Adds ∂edge(i)/∂x to `g`, term by term as [`edge`](Self::edge) writes them
    /// (each w·h² contributes 2w·h·∂h; a hinge at 0 contributes nothing).
    /// The kinematic terms' gradient of edge (a, b), `d = b − a`: added to ∂/∂d
    /// (`gd`) and to ∂/∂θ_a, ∂/∂θ_b (`gtheta`), in the order the whole edge's
    /// gradient always added them (so the sums are the same to the bit).
    #[inline(always)]
    fn kinematics_gradient(
        &self,
        d: Vec2,
        dtheta: f64,
        ((sa, ca), (sb, cb)): ((f64, f64), (f64, f64)),
        (gdx, gdy): (&mut f64, &mut f64),
        (ga2, gb2): (&mut f64, &mut f64),
    ) {
        let c = &self.teb.cfg;
        let dist = d.norm();
        // nh = (c_a + c_b) d_y − (s_a + s_b) d_x.
        let nh = (ca + cb) * d.y - (sa + sb) * d.x;
        let k = 2.0 * c.weight_kinematics_nh * nh;
        *gdx -= k * (sa + sb);
        *gdy += k * (ca + cb);
        *ga2 -= k * (sa * d.y + ca * d.x);
        *gb2 -= k * (sb * d.y + cb * d.x);
        // along = d_x c_a + d_y s_a, penalised below 0.
        let along = d.x * ca + d.y * sa;
        let k = -2.0 * c.weight_kinematics_forward_drive * below(along, 0.0, 0.0);
        *gdx += k * ca;
        *gdy += k * sa;
        *ga2 += k * (d.y * ca - d.x * sa);
        // r = |d| / |Δθ|: ∂r/∂d = d / (|d| |Δθ|), ∂r/∂Δθ = −r / Δθ.
        if dtheta.abs() > 1e-6 {
            let r = dist / dtheta.abs();
            let k = -2.0
                * c.weight_kinematics_turning_radius
                * below(r, self.teb.min_turning_radius, c.penalty_epsilon);
            if k != 0.0 {
                if dist > 0.0 {
                    let s = k / (dist * dtheta.abs());
                    *gdx += s * d.x;
                    *gdy += s * d.y;
                }
                let k_dtheta = -k * r / dtheta;
                *ga2 -= k_dtheta;
                *gb2 += k_dtheta;
            }
        }
    }

    fn edge_gradient(&self, x: &[f64], i: usize, trig: &[(f64, f64)], g: &mut [f64]) {
        let c = &self.teb.cfg;
        let eps = c.penalty_epsilon;
        let t0 = self.first_interval();
        let (a, b) = (self.pose(x, i), self.pose(x, i + 1));
        let (mut ga, mut gb, mut gp): (PoseGradient, PoseGradient, PoseGradient) =
            ([0.0; 3], [0.0; 3], [0.0; 3]);
        // ∂/∂ΔT_i and ∂/∂ΔT_{i−1}.
        let mut g_dt = -2e4 * below(x[t0 + i], MIN_DT, 0.0);
        let mut g_prev_dt = 0.0;
        let d = b.position() - a.position();
        let dtheta = wrap_angle(b.theta - a.theta);
        // ∂/∂d, then a's position gets −∂/∂d and b's +∂/∂d.
        let (mut gdx, mut gdy) = (0.0, 0.0);
        self.kinematics_gradient(
            d,
            dtheta,
            (trig[i], trig[i + 1]),
            (&mut gdx, &mut gdy),
            (&mut ga[2], &mut gb[2]),
        );
        // Velocity limits: ∂cost/∂v and ∂cost/∂ω.
        let m = self.motion_partials(x, i, trig);
        let mut g_v = 2.0
            * c.weight_max_vel_x
            * (above(m.v, c.max_vel_x, eps) - below(m.v, -c.max_vel_x_backwards, eps));
        let mut g_omega = 2.0
            * c.weight_max_vel_theta
            * above(m.omega.abs(), c.max_vel_theta, eps)
            * m.omega.signum();
        // Accelerations a = (v − v_prev) / span, α = (ω − ω_prev) / span.
        let prev = (i > 0).then(|| self.motion_partials(x, i - 1, trig));
        let (prev_v, prev_omega, span) = match &prev {
            None => (self.v0, 0.0, m.dt),
            Some(p) => (p.v, p.omega, 0.5 * (p.dt + m.dt)),
        };
        let acc = (m.v - prev_v) / span;
        let alpha = (m.omega - prev_omega) / span;
        let g_acc = 2.0 * c.weight_acc_lim_x * above(acc.abs(), c.acc_lim_x, eps) * acc.signum();
        let g_alpha = 2.0
            * c.weight_acc_lim_theta
            * above(alpha.abs(), c.acc_lim_theta, eps)
            * alpha.signum();
        g_v += g_acc / span;
        g_omega += g_alpha / span;
        let g_span = -(g_acc * acc + g_alpha * alpha) / span;
        // Time: w·dt².
        let mut g_interval = 2.0 * c.weight_optimaltime * m.dt;
        match &prev {
            None => g_interval += g_span,
            Some(p) => {
                g_interval += 0.5 * g_span;
                let (g_pv, g_pomega) = (-g_acc / span, -g_alpha / span);
                // Interval i − 1 runs from pose i − 1 to pose i (= a).
                ga[0] += g_pv * p.v_d.x;
                ga[1] += g_pv * p.v_d.y;
                gp[0] -= g_pv * p.v_d.x;
                gp[1] -= g_pv * p.v_d.y;
                ga[2] += g_pomega * p.omega_theta;
                gp[2] -= g_pomega * p.omega_theta;
                g_prev_dt += g_pv * p.v_dt + g_pomega * p.omega_dt + 0.5 * g_span * p.dt_dt;
            }
        }
        gdx += g_v * m.v_d.x;
        gdy += g_v * m.v_d.y;
        ga[2] -= g_omega * m.omega_theta;
        gb[2] += g_omega * m.omega_theta;
        g_dt += g_v * m.v_dt + g_omega * m.omega_dt + g_interval * m.dt_dt;
        ga[0] -= gdx;
        ga[1] -= gdy;
        gb[0] += gdx;
        gb[1] += gdy;
        self.add_pose(g, i, &ga);
        self.add_pose(g, i + 1, &gb);
        g[t0 + i] += g_dt;
        if i > 0 {
            self.add_pose(g, i - 1, &gp);
            g[t0 + i - 1] += g_prev_dt;
        }
    }

    /// The part of the objective parameter k enters (`trig` of `x`).
    fn local(&self, x: &[f64], k: usize, trig: &[(f64, f64)]) -> f64 {
        let t0 = self.first_interval();
        let edges = self.n - 1;
        let (lo, hi, pose) = if k < t0 {
            // Pose j = k / 3 + 1 enters edges j − 1, j, j + 1 and its obstacle term.
            let j = k / 3 + 1;
            (j - 1, (j + 1).min(edges - 1), Some(j))
        } else {
            // Interval i enters edges i and i + 1.
            let i = k - t0;
            (i, (i + 1).min(edges - 1), None)
        };
        (lo..=hi).map(|i| self.edge(x, i, trig)).sum::<f64>()
            + pose.map_or(0.0, |j| self.obstacle(x, j))
    }

    /// Central differences, (f(x + h) − f(x − h)) / 2h, over only the terms each
    /// parameter enters: O(n) per gradient instead of O(n²). `hold_directions`: with
    /// every interval's direction of motion held at x's.
    pub(super) fn central_differences(&self, x: &[f64], hold_directions: bool) -> Vec<f64> {
        let h = 1e-5;
        let mut probe = x.to_vec();
        let mut trig = self.trig(x);
        let held: Vec<f64>;
        let this = if hold_directions {
            held = (0..self.n - 1)
                .map(|i| {
                    let d = self.pose(x, i + 1).position() - self.pose(x, i).position();
                    Self::direction(d, trig[i])
                })
                .collect();
            BandCost {
                directions: Some(&held),
                ..*self
            }
        } else {
            *self
        };
        let t0 = self.first_interval();
        let mut g = vec![0.0; x.len()];
        for k in 0..x.len() {
            // Only a heading's probe changes the trigonometry, and only its own pose's.
            let heading_of = (k < t0 && k % 3 == 2).then_some(k / 3 + 1);
            let orig = probe[k];
            let mut at = |value: f64| {
                probe[k] = value;
                if let Some(j) = heading_of {
                    trig[j] = value.sin_cos();
                }
                this.local(&probe, k, &trig)
            };
            let up = at(orig + h);
            let down = at(orig - h);
            probe[k] = orig;
            if let Some(j) = heading_of {
                trig[j] = orig.sin_cos();
            }
            g[k] = (up - down) / (2.0 * h);
        }
        g
    }

    /// Central differences of the obstacle terms alone (each inner pose's own), the
    /// same numbers as differencing [`obstacle`](Self::obstacle): a position's probes
    /// share the heading's sine and cosine.
    pub(super) fn obstacle_central_differences(&self, x: &[f64]) -> Vec<f64> {
        let h = 1e-5;
        let mut g = vec![0.0; x.len()];
        for k in (0..self.first_interval()).step_by(3) {
            let (px, py, theta) = (x[k], x[k + 1], x[k + 2]);
            let trig = theta.sin_cos();
            if self.obstacle_out_of_reach(px, py, trig, h) {
                // Every probe's penalty is 0, so each difference is (0 − 0) / 2h = 0.
                continue;
            }
            let at = |px, py, trig| self.obstacle_penalty(self.clearance_at(px, py, trig));
            g[k] = (at(px + h, py, trig) - at(px - h, py, trig)) / (2.0 * h);
            g[k + 1] = (at(px, py + h, trig) - at(px, py - h, trig)) / (2.0 * h);
            g[k + 2] =
                (at(px, py, (theta + h).sin_cos()) - at(px, py, (theta - h).sin_cos())) / (2.0 * h);
        }
        g
    }

    /// Whether no probe of [`obstacle_central_differences`](Self::obstacle_central_differences)
    /// at (x, y) heading (sin θ, cos θ), steps of `h` in x, y and θ, comes within the
    /// obstacle penalty's reach: a probe moves each footprint circle's centre by at
    /// most h·max(1, |offset|).
    pub(super) fn obstacle_out_of_reach(
        &self,
        px: f64,
        py: f64,
        (s, c): (f64, f64),
        h: f64,
    ) -> bool {
        // A margin far above the probes' rounding, far below any clearance that matters.
        let reach = self.teb.obstacle_reach() + 1e-9;
        self.teb.circles.iter().all(|&off| {
            let centre = circle_centre(px, py, (s, c), off);
            self.grid
                .distance_smooth_lower_bound(centre, h * off.abs().max(1.0))
                .is_some_and(|d| d > reach)
        })
    }

    /// [`Teb::clearance`] at (x, y) heading (sin θ, cos θ): the same arithmetic as
    /// `Pose::transform`'s rotation of each circle's offset.
    fn clearance_at(&self, px: f64, py: f64, (s, c): (f64, f64)) -> f64 {
        self.teb
            .circles
            .iter()
            .map(|&off| {
                let centre = circle_centre(px, py, (s, c), off);
                self.grid.distance_smooth(centre) - self.teb.circle_radius
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The obstacle penalty of a clearance, w·(below the minimum distance)².
    fn obstacle_penalty(&self, clear: f64) -> f64 {
        let c = &self.teb.cfg;
        c.weight_obstacle * below(clear, c.min_obstacle_dist, c.penalty_epsilon).powi(2)
    }

    /// Of the inner poses whose obstacle term's two gradients differ (by more than
    /// 1e-6 of `scale`), how many have their two footprint circles' clearances within
    /// 1e-4 m (a tie of the min), how many the nearer circle's centre within 1e-4 of a
    /// cell of a patch edge (a kink of the interpolation), and how many neither.
    pub(super) fn obstacle_gap_sources(&self, x: &[f64], scale: f64) -> [usize; 3] {
        let cd = self.obstacle_central_differences(x);
        let an = self.obstacle_analytic(x);
        let mut counts = [0; 3];
        for j in 1..self.n - 1 {
            let k = 3 * (j - 1);
            let gap = (k..k + 3)
                .map(|i| (cd[i] - an[i]).abs())
                .fold(0.0, f64::max);
            if gap <= 1e-6 * scale {
                continue;
            }
            let pose = self.pose(x, j);
            let centres = self
                .teb
                .circles
                .map(|off| pose.transform(Vec2::new(off, 0.0)));
            let clear = centres.map(|c| self.grid.distance_smooth(c));
            let nearer = if clear[0] <= clear[1] {
                centres[0]
            } else {
                centres[1]
            };
            let (tx, ty) = self.grid.patch_offsets(nearer);
            let edge = |t: f64| {
                t < 1e-4 / self.grid.resolution() || t > 1.0 - 1e-4 / self.grid.resolution()
            };
            if (clear[0] - clear[1]).abs() < 1e-4 {
                counts[0] += 1;
            } else if edge(tx) || edge(ty) {
                counts[1] += 1;
            } else {
                counts[2] += 1;
            }
        }
        counts
    }

    /// The analytic gradient of the obstacle terms alone.
    pub(super) fn obstacle_analytic(&self, x: &[f64]) -> Vec<f64> {
        let mut g = vec![0.0; x.len()];
        for i in 1..self.n - 1 {
            self.obstacle_gradient(x, i, &mut g);
        }
        g
    }

    /// The analytic gradient: one pass over the edges and the obstacle terms.
    pub(super) fn analytic(&self, x: &[f64]) -> Vec<f64> {
        let trig = self.trig(x);
        let mut g = vec![0.0; x.len()];
        for i in 0..self.n - 1 {
            self.edge_gradient(x, i, &trig, &mut g);
        }
        for i in 1..self.n - 1 {
            self.obstacle_gradient(x, i, &mut g);
        }
        g
    }

    /// The edges' analytic gradient and the obstacle terms' central differences: the
    /// obstacle term is where the objective has its kinks (the nearer of the two
    /// footprint circles, the patches of the interpolated distance field), which
    /// central differences average over and an analytic slope takes from one side.
    pub(super) fn analytic_edges(&self, x: &[f64]) -> Vec<f64> {
        let trig = self.trig(x);
        let mut g = self.obstacle_central_differences(x);
        for i in 0..self.n - 1 {
            self.edge_gradient(x, i, &trig, &mut g);
        }
        g
    }

    /// Adds a pose's partials to `g` where the pose is a parameter (not the first or
    /// the last).
    fn add_pose(&self, g: &mut [f64], i: usize, p: &PoseGradient) {
        if i > 0 && i < self.n - 1 {
            let k = 3 * (i - 1);
            g[k] += p[0];
            g[k + 1] += p[1];
            g[k + 2] += p[2];
        }
    }

    /// The obstacle term of inner pose i.
    pub(super) fn obstacle(&self, x: &[f64], i: usize) -> f64 {
        self.obstacle_penalty(self.teb.clearance(self.grid, &self.pose(x, i)))
    }

    /// Adds ∂obstacle(i)/∂x to `g`: through the nearer footprint circle, centre
    /// p + off·(cos θ, sin θ), and the slope of the interpolated distance field there.
    fn obstacle_gradient(&self, x: &[f64], i: usize, g: &mut [f64]) {
        let c = &self.teb.cfg;
        let pose = self.pose(x, i);
        let (s, co) = pose.theta.sin_cos();
        let mut nearest = (f64::INFINITY, Vec2::new(0.0, 0.0), 0.0);
        for &off in &self.teb.circles {
            let (dist, slope) = self
                .grid
                .distance_smooth_gradient(pose.transform(Vec2::new(off, 0.0)));
            if dist - self.teb.circle_radius < nearest.0 {
                nearest = (dist - self.teb.circle_radius, slope, off);
            }
        }
        let (clear, slope, off) = nearest;
        let k = -2.0 * c.weight_obstacle * below(clear, c.min_obstacle_dist, c.penalty_epsilon);
        if k != 0.0 {
            let j = 3 * (i - 1);
            g[j] += k * slope.x;
            g[j + 1] += k * slope.y;
            g[j + 2] += k * off * (slope.y * co - slope.x * s);
        }
    }
}

impl CostFunction for BandCost<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Self::Param) -> Result<f64, ArgminError> {
        Ok(self.total(x))
    }
}

impl Gradient for BandCost<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, x: &Self::Param) -> Result<Vec<f64>, ArgminError> {
        Ok(match self.teb.cfg.gradient {
            TebGradient::CentralDifferences => self.central_differences(x, false),
            TebGradient::CentralDifferencesFixedDirection => self.central_differences(x, true),
            TebGradient::Analytic => self.analytic(x),
            TebGradient::AnalyticEdges => self.analytic_edges(x),
        })
    }
}
