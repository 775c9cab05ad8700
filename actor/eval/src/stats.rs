//! The statistics of the benchmark table: mean ± sample std over the generations with a
//! Student-t 95 % confidence half-width, and the Wilson score interval for a success
//! rate over all trials.

use serde::Serialize;

/// mean ± std (CI95 half-width) of a few values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1); 0 for one value.
    pub std: f64,
    /// t_{0.975, n−1} · std / √n; 0 for one value.
    pub ci95: f64,
}

/// t_{0.975, df} for df = 1..=30 (two-sided 95 %).
const T975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
];

/// Student's t quantile at 0.975: the table to 30 degrees of freedom, then the usual
/// 40-, 120- and ∞-row values (2.000 to 60, 1.980 to 120, 1.960 beyond).
pub fn t975(df: usize) -> f64 {
    match df {
        0 => f64::NAN,
        1..=30 => T975[df - 1],
        31..=60 => 2.000,
        61..=120 => 1.980,
        _ => 1.960,
    }
}

/// Summary of `values`; `None` when empty. NaN values (a generation without any
/// success has no mean step count) are skipped.
pub fn summarize(values: &[f64]) -> Option<Summary> {
    let v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    let n = v.len();
    if n == 0 {
        return None;
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    if n == 1 {
        return Some(Summary {
            n,
            mean,
            std: 0.0,
            ci95: 0.0,
        });
    }
    // s = √(Σ(x − x̄)² / (n − 1))
    let std = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    Some(Summary {
        n,
        mean,
        std,
        ci95: t975(n - 1) * std / (n as f64).sqrt(),
    })
}

/// The Wilson score interval (95 %) of `k` successes in `n` trials, as (low, high).
pub fn wilson95(k: u64, n: u64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = 1.959_963_984_540_054;
    let (nf, p) = (n as f64, k as f64 / n as f64);
    let z2 = z * z;
    // (p̂ + z²/2n ± z·√(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n)
    let denom = 1.0 + z2 / nf;
    let centre = (p + z2 / (2.0 * nf)) / denom;
    let half = z * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// `mean ± std (ci95)` with `digits` decimals; "–" when there is nothing.
pub fn format(s: Option<Summary>, digits: usize) -> String {
    match s {
        Some(s) => format!(
            "{:.d$} ± {:.d$} ({:.d$})",
            s.mean,
            s.std,
            s.ci95,
            d = digits
        ),
        None => "–".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn mean_std_and_t_interval_match_hand_computation() {
        // 1..5: mean 3, s = √2.5 = 1.581139, CI95 = 2.776 · 1.581139 / √5 = 1.962929.
        let s = summarize(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_eq!(s.n, 5);
        assert!(close(s.mean, 3.0, 1e-12));
        assert!(close(s.std, 1.581_139, 1e-6), "{s:?}");
        assert!(close(s.ci95, 1.962_929, 1e-5), "{s:?}");
        // Success rates of five generations, %: 70, 75, 80, 65, 72.5 → mean 72.5,
        // s = √(125/4) = 5.590170, CI95 = 2.776 · 5.590170 / √5 = 6.940000.
        let s = summarize(&[70.0, 75.0, 80.0, 65.0, 72.5]).unwrap();
        assert!(close(s.mean, 72.5, 1e-12));
        assert!(close(s.std, 5.590_170, 1e-6));
        assert!(close(s.ci95, 6.94, 1e-5), "{s:?}");
        // NaN (no successes in a generation) is left out; one value has no spread.
        let s = summarize(&[f64::NAN, 4.0]).unwrap();
        assert_eq!((s.n, s.mean, s.std, s.ci95), (1, 4.0, 0.0, 0.0));
        assert!(summarize(&[]).is_none());
        assert_eq!(t975(4), 2.776);
        assert_eq!(t975(1000), 1.960);
    }

    #[test]
    fn wilson_interval_matches_hand_computation() {
        // 8 of 10: centre (0.8 + 0.192073)/1.384146 = 0.716741,
        // half 1.959964·√(0.016 + 0.009604)/1.384146 = 0.226575 → [0.4902, 0.9433].
        let (lo, hi) = wilson95(8, 10);
        assert!(close(lo, 0.490_16, 1e-4), "{lo}");
        assert!(close(hi, 0.943_32, 1e-4), "{hi}");
        // 0 of 20: [0, z²/(n + z²)] = [0, 0.161125].
        let (lo, hi) = wilson95(0, 20);
        assert_eq!(lo, 0.0);
        assert!(close(hi, 0.161_125, 1e-5), "{hi}");
        // All 900 trials succeed: [0.995749, 1].
        let (lo, hi) = wilson95(900, 900);
        assert!(close(lo, 0.995_749, 1e-5), "{lo}");
        assert_eq!(hi, 1.0);
    }
}
