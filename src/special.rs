//! Special functions the radius schedule needs, written for accuracy at huge
//! arguments.
//!
//! The schedule of the paper (Eq. 16, Appendix G) is a ratio of Gamma
//! functions, `Γ(i+α) / (Γ(1+α) Γ(i+1))`. Subtracting two `lgamma` values of
//! size ~`i ln i` (≈ 3.5e16 at i = 1e15) would cancel almost every digit, so
//! this module computes the *difference* `ln Γ(x+d) − ln Γ(x)` directly: the
//! Stirling series of the two terms is subtracted analytically, leaving only
//! terms proportional to `d` that carry full relative precision.

/// `B_{2k} / (2k (2k−1))` for k = 1..7: the coefficients of Stirling's series
/// `ln Γ(z) = (z−½) ln z − z + ½ ln 2π + Σ_k c_k z^{1−2k}`.
const STIRLING: [f64; 7] = [
    1.0 / 12.0,
    -1.0 / 360.0,
    1.0 / 1260.0,
    -1.0 / 1680.0,
    1.0 / 1188.0,
    -691.0 / 360360.0,
    1.0 / 156.0,
];

/// Below this argument the function shifts `x` upwards with the recurrence
/// `Γ(z+1) = z Γ(z)` (at most this many steps) before using the series. At
/// x ≥ 16 the truncated series is accurate to ~1e-19 relative.
const SERIES_FROM: f64 = 16.0;

/// `ln Γ(x + d) − ln Γ(x)` for `x ≥ 1` and `−1 < d ≤ 1`.
///
/// The result has a relative error of a few ulp with respect to `d` itself,
/// i.e. it stays accurate when `d` is tiny (α = 1e-6) or `x` is huge (1e15).
/// The cost is bounded: at most 16 shift steps plus 7 series terms, whatever
/// the size of `x`.
pub fn ln_gamma_ratio(x: f64, d: f64) -> f64 {
    debug_assert!(x >= 1.0 && d > -1.0 && d <= 1.0, "x={x} d={d}");
    if d == 0.0 {
        return 0.0;
    }
    if x < SERIES_FROM {
        // ln Γ(x+d) − ln Γ(x) = [ln Γ(x+n+d) − ln Γ(x+n)] − Σ_{j<n} ln(1 + d/(x+j))
        let n = (SERIES_FROM - x).ceil() as usize;
        let shifted: f64 = (0..n).map(|j| (d / (x + j as f64)).ln_1p()).sum();
        return ln_gamma_ratio(x + n as f64, d) - shifted;
    }
    let t = d / x; // |t| ≤ 1/16
    let lt = t.ln_1p();
    // (x+d−½) ln(x+d) − (x−½) ln x − d  =  d ln x + [x ln(1+t) − d] + (d−½) ln(1+t)
    // and x ln(1+t) − d = d (ln(1+t)/t − 1), evaluated by its power series.
    let mut acc = d * x.ln() + d * ln1p_over_t_minus_one(t) + (d - 0.5) * lt;
    // Σ c_k [(x+d)^{1−2k} − x^{1−2k}] = Σ c_k x^{1−2k} expm1((1−2k) ln(1+t))
    let inv2 = 1.0 / (x * x);
    let mut power = 1.0 / x;
    for (k, c) in STIRLING.iter().enumerate() {
        let e = 1.0 - 2.0 * (k as f64 + 1.0);
        acc += c * power * (e * lt).exp_m1();
        power *= inv2;
    }
    acc
}

/// `ln(1+t)/t − 1 = Σ_{n≥1} (−t)^n/(n+1)` for `|t| ≤ 1/16` (18 terms leave
/// an error below 1e-22).
fn ln1p_over_t_minus_one(t: f64) -> f64 {
    let mut sum = 0.0;
    let mut power = 1.0;
    for n in 1..=18 {
        power *= -t;
        sum += power / (n as f64 + 1.0);
    }
    sum
}

/// `ln Γ(1 + a)` for `0 < a ≤ 1`, accurate relative to its (small) value.
pub fn ln_gamma_1p(a: f64) -> f64 {
    ln_gamma_ratio(1.0, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integer_steps_match_the_recurrence() {
        // ln Γ(x+1) − ln Γ(x) = ln x exactly
        for &x in &[1.0, 2.5, 15.9, 16.0, 100.0, 1e6, 1e15] {
            let got = ln_gamma_ratio(x, 1.0);
            let want = f64::ln(x);
            assert!(
                (got - want).abs() <= 1e-15 * want.abs().max(1.0),
                "x={x} {got} {want}"
            );
        }
    }

    #[test]
    fn known_gamma_values() {
        // Γ(1.5) = √π / 2, so ln Γ(1.5) = ln(√π/2)
        let want = (std::f64::consts::PI.sqrt() / 2.0).ln();
        assert!((ln_gamma_1p(0.5) - want).abs() < 1e-16 * 10.0);
        // ln Γ(1+a) ≈ −γ a for tiny a (Euler–Mascheroni γ), relative accuracy kept
        let a = 1e-9;
        let gamma = 0.577_215_664_901_532_9;
        let got = ln_gamma_1p(a);
        let want = -gamma * a + (std::f64::consts::PI.powi(2) / 12.0) * a * a;
        assert!(((got - want) / want).abs() < 1e-12, "{got} {want}");
    }
}
