//! Standard normal draws for sensor noise, 32 random bits each: Marsaglia & Tsang's
//! ziggurat (J. Stat. Softw. 5(8), 2000) with 128 layers, in f32.
//!
//! The LiDAR draws one value per beam, 360 per step; `rand_distr`'s f64 ziggurat spends
//! about 50 instructions per draw there (a quarter of a whole env step), this one about
//! 15 on its fast path, which takes ~99 % of draws. The tables are built once, the
//! output is a deterministic function of the generator's bits.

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
        let t = self.t;
        let mut hz = rng.next_u32() as i32;
        let mut iz = (hz & 127) as usize;
        if hz.unsigned_abs() < t.k[iz] {
            return hz as f32 * t.w[iz];
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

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
