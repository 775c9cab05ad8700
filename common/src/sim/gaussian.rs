//! Standard normal draws, in f32, as deterministic functions of a generator's bits.
//!
//! - [`StandardNormal32`]: Marsaglia & Tsang's ziggurat (J. Stat. Softw. 5(8), 2000)
//!   with 128 layers, 32 random bits per draw; exact in distribution. The policy's
//!   action sampling uses it. `rand_distr`'s f64 ziggurat spends about 50 instructions
//!   per draw, this one about 15 on its fast path (~97 % of draws).
//! - [`QuantileNormal`]: inverse-transform sampling on a grid of 2¹⁶ quantiles, 16
//!   random bits per draw and no branch: x = Φ⁻¹((k + ½)/2¹⁶) for a uniform k. The
//!   LiDAR's 360 noise draws per step use it (about 4 instructions each, a third of
//!   the ziggurat's cost). It is a 65,536-level discretisation of N(0, 1) truncated at
//!   ±4.32: the variance is 0.99998, and at σ = 1 cm the levels near 0 are 0.4 nm apart.

use rand::RngCore;
use std::sync::OnceLock;

const LAYERS: usize = 128;
/// Start of the tail, r.
const R: f64 = 3.442_619_855_899;
/// Area of each layer, v.
const V: f64 = 9.912_563_035_262_17e-3;

struct Tables {
    k: [u32; LAYERS],
    w: [f32; LAYERS],
    f: [f32; LAYERS],
}

fn tables() -> &'static Tables {
    static T: OnceLock<Tables> = OnceLock::new();
    T.get_or_init(|| {
        let m = 2f64.powi(31);
        let mut k = [0u32; LAYERS];
        let mut w = [0f32; LAYERS];
        let mut f = [0f32; LAYERS];
        let mut dn = R;
        let mut tn = dn;
        let q = V / (-0.5 * dn * dn).exp();
        k[0] = ((dn / q) * m) as u32;
        k[1] = 0;
        w[0] = (q / m) as f32;
        w[LAYERS - 1] = (dn / m) as f32;
        f[0] = 1.0;
        f[LAYERS - 1] = (-0.5 * dn * dn).exp() as f32;
        for i in (1..LAYERS - 1).rev() {
            dn = (-2.0 * (V / dn + (-0.5 * dn * dn).exp()).ln()).sqrt();
            k[i + 1] = ((dn / tn) * m) as u32;
            tn = dn;
            f[i] = (-0.5 * dn * dn).exp() as f32;
            w[i] = (dn / m) as f32;
        }
        Tables { k, w, f }
    })
}

/// A source of N(0, 1) draws over any generator.
#[derive(Clone, Copy)]
pub struct StandardNormal32 {
    t: &'static Tables,
}

impl std::fmt::Debug for StandardNormal32 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("StandardNormal32")
    }
}

impl Default for StandardNormal32 {
    fn default() -> Self {
        Self { t: tables() }
    }
}

impl StandardNormal32 {
    /// Uniform on (0, 1), from 24 random bits.
    #[inline]
    fn uniform<R: RngCore>(rng: &mut R) -> f32 {
        ((rng.next_u32() >> 8) as f32 + 0.5) * (1.0 / 16_777_216.0)
    }

    /// One N(0, 1) draw.
    #[inline]
    pub fn sample<R: RngCore>(&self, rng: &mut R) -> f32 {
        let bits = rng.next_u32();
        self.draw(bits, rng)
    }

    /// The draw whose first 32 bits are `bits`; the rare slow path takes more from `rng`.
    #[inline(always)]
    fn draw<R: RngCore>(&self, bits: u32, rng: &mut R) -> f32 {
        let t = self.t;
        let hz = bits as i32;
        let iz = (hz & 127) as usize;
        if hz.unsigned_abs() < t.k[iz] {
            return hz as f32 * t.w[iz];
        }
        self.slow(hz, iz, rng)
    }

    #[cold]
    fn slow<R: RngCore>(&self, mut hz: i32, mut iz: usize, rng: &mut R) -> f32 {
        let t = self.t;
        loop {
            let x = hz as f32 * t.w[iz];
            if iz == 0 {
                // The tail beyond r: Marsaglia's exponential rejection.
                loop {
                    let xt = -Self::uniform(rng).ln() / R as f32;
                    let y = -Self::uniform(rng).ln();
                    if y + y >= xt * xt {
                        return if hz > 0 {
                            R as f32 + xt
                        } else {
                            -(R as f32) - xt
                        };
                    }
                }
            }
            // The wedge of layer iz.
            if t.f[iz] + Self::uniform(rng) * (t.f[iz - 1] - t.f[iz]) < (-0.5 * x * x).exp() {
                return x;
            }
            hz = rng.next_u32() as i32;
            iz = (hz & 127) as usize;
            if hz.unsigned_abs() < t.k[iz] {
                return hz as f32 * t.w[iz];
            }
        }
    }
}

/// Grid size of [`QuantileNormal`]: one draw per 16 random bits.
const QUANTILES: usize = 1 << 16;

/// N(0, 1) by inverse transform on 2¹⁶ quantile midpoints (see the module docs).
#[derive(Clone, Copy)]
pub struct QuantileNormal {
    table: &'static [f32; QUANTILES],
}

impl std::fmt::Debug for QuantileNormal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("QuantileNormal")
    }
}

impl Default for QuantileNormal {
    fn default() -> Self {
        static T: OnceLock<Box<[f32; QUANTILES]>> = OnceLock::new();
        let table = T.get_or_init(|| {
            let mut t = Box::new([0f32; QUANTILES]);
            // Newton on Φ(x) = p, walking down from the median so each solve starts at
            // its neighbour; the upper half mirrors the lower, so the mean is exactly 0.
            let half = QUANTILES / 2;
            let mut x = 0.0f64;
            for k in (0..half).rev() {
                let p = (k as f64 + 0.5) / QUANTILES as f64;
                for _ in 0..50 {
                    let cdf = 0.5 * libm::erfc(-x / std::f64::consts::SQRT_2);
                    let pdf = (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
                    let step = (cdf - p) / pdf;
                    x -= step;
                    if step.abs() < 1e-13 {
                        break;
                    }
                }
                t[k] = x as f32;
                t[QUANTILES - 1 - k] = -(x as f32);
            }
            t
        });
        Self { table }
    }
}

impl QuantileNormal {
    /// Fills `out` with draws, four from each 64 random bits.
    pub fn fill<R: RngCore>(&self, rng: &mut R, out: &mut [f32]) {
        let mut quads = out.chunks_exact_mut(4);
        for quad in &mut quads {
            let bits = rng.next_u64();
            for (j, x) in quad.iter_mut().enumerate() {
                *x = self.table[((bits >> (16 * j)) & 0xFFFF) as usize];
            }
        }
        let rest = quads.into_remainder();
        if !rest.is_empty() {
            let bits = rng.next_u64();
            for (j, x) in rest.iter_mut().enumerate() {
                *x = self.table[((bits >> (16 * j)) & 0xFFFF) as usize];
            }
        }
    }

    /// The grid's quantile k, Φ⁻¹((k + ½)/2¹⁶).
    pub fn quantile(&self, k: u16) -> f32 {
        self.table[k as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// The grid holds the normal quantiles (values from tables) and is symmetric.
    #[test]
    fn quantile_grid_is_the_normal_inverse_cdf() {
        let q = QuantileNormal::default();
        let at = |p: f64| q.quantile((p * QUANTILES as f64 - 0.5).round() as u16) as f64;
        // k chosen so (k + ½)/2¹⁶ is within 8e-6 of p; Φ⁻¹ moves < 1e-4 over that.
        for (p, z) in [
            (0.975, 1.959_964),
            (0.841_345, 1.0),
            (0.5, 0.0),
            (0.022_750, -2.0),
        ] {
            assert!((at(p) - z).abs() < 2e-4, "Φ⁻¹({p}) = {}, want {z}", at(p));
        }
        // The extreme midpoint: Φ⁻¹(0.5 / 2¹⁶) = −4.324919 (bisection on erfc, in Python).
        assert!(
            (q.quantile(0) as f64 + 4.324_919).abs() < 1e-5,
            "{}",
            q.quantile(0)
        );
        for k in 0..QUANTILES {
            assert_eq!(q.table[k], -q.table[QUANTILES - 1 - k], "asymmetric at {k}");
            if k > 0 {
                assert!(q.table[k] > q.table[k - 1], "not increasing at {k}");
            }
        }
    }

    /// Moments and the CDF of the quantile sampler's draws match N(0, 1).
    #[test]
    fn quantile_draws_match_the_standard_normal() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
        let mut xs = vec![0f32; 2_000_003];
        QuantileNormal::default().fill(&mut rng, &mut xs);
        let n = xs.len() as f64;
        let mean = xs.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var = xs.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n;
        assert!(mean.abs() < 3e-3, "mean {mean}");
        assert!((var - 1.0).abs() < 4e-3, "variance {var}");
        for (z, phi) in [(-2.0, 0.022_750), (-1.0, 0.158_655), (0.5, 0.691_462)] {
            let emp = xs.iter().filter(|&&x| (x as f64) < z).count() as f64 / n;
            let sd = (phi * (1.0 - phi) / n).sqrt();
            assert!(
                (emp - phi).abs() < 5.0 * sd,
                "Φ({z}) = {phi}, empirical {emp}"
            );
        }
        // The tail remainder of `fill` is drawn too (no zeros left behind).
        assert!(xs[xs.len() - 3..].iter().all(|&x| x != 0.0));
    }

    /// Moments and the CDF at several points match N(0, 1) over 2 million draws.
    #[test]
    fn matches_the_standard_normal() {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        let g = StandardNormal32::default();
        let n = 2_000_000;
        let xs: Vec<f64> = (0..n).map(|_| g.sample(&mut rng) as f64).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let kurt = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        assert!(mean.abs() < 3e-3, "mean {mean}");
        assert!((var - 1.0).abs() < 4e-3, "variance {var}");
        assert!((kurt - 3.0).abs() < 0.03, "kurtosis {kurt}");
        // Φ at chosen points (from tables), including the tail beyond r ≈ 3.44.
        for (z, phi) in [
            (-3.5, 2.326e-4),
            (-2.0, 0.022_750),
            (-1.0, 0.158_655),
            (0.0, 0.5),
            (0.5, 0.691_462),
            (1.5, 0.933_193),
            (3.5, 0.999_767),
        ] {
            let emp = xs.iter().filter(|&&x| x < z).count() as f64 / n as f64;
            let sd = (phi * (1.0 - phi) / n as f64).sqrt();
            assert!(
                (emp - phi).abs() < 5.0 * sd + 1e-5,
                "Φ({z}) = {phi}, empirical {emp}"
            );
        }
    }
}
