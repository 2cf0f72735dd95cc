//! The radius schedule of memoryless progressive photon mapping and the
//! convergence it predicts (Knaus & Zwicker 2011, Sec. 4.2, Appendices E–H).
//!
//! Everything here is a closed form evaluated in O(1) for any iteration
//! index up to 2^53, with no loop over iterations:
//!
//! * [`shrink`]: `R(i) = Π_{k=1}^{i−1} ((k+α)/k) / i = Γ(i+α) / (Γ(1+α) Γ(i+1))`,
//!   so that `r_i² = r_1² R(i)` on surfaces (Eq. 16) and `r_i³ = r_1³ R(i)` in
//!   volumes (Eq. 20, the same ratio for the cube).
//! * [`variance_ratio`] `Var[ε_i]/Var[ε_1] = 1/R(i)` (Eq. 12) and
//!   [`mean_variance_ratio`] `Var[ε̄_N]/Var[ε_1]` (Eq. 13).
//! * [`bias_ratio`] `E[ε_i]/E[ε_1] = R(i)` (Eq. 17) and [`mean_bias_ratio`]
//!   `E[ε̄_N]/E[ε_1]` (Eq. 18, closed form of Appendices F and H).
//!
//! [`Table`] is the table `ppm-drive schedule` prints of them (aligned
//! text, CSV or JSON).

use crate::special::{ln_gamma_1p, ln_gamma_ratio};

/// Largest iteration index the schedule accepts: indices are converted to
/// `f64`, which is exact up to 2^53.
pub const MAX_INDEX: u64 = 1 << 53;

/// Up to this index `R(i)` is evaluated as the exact-integer quotient
/// `Π (k+α) / i!` (18! < 2^53 is exact in `f64`), which reproduces the
/// identities of Appendix G to the last bit.
const PRODUCT_UP_TO: u64 = 18;

/// Dimension of the density estimate: 2 for surface photon maps (the radius
/// schedule acts on r²), 3 for volume photon maps (it acts on r³).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Dim {
    Surface,
    Volume,
}

impl Dim {
    pub fn exponent(self) -> u32 {
        match self {
            Dim::Surface => 2,
            Dim::Volume => 3,
        }
    }
}

/// `R(i) = r_i^d / r_1^d` for iteration `i ≥ 1` (1-based) and `0 < α < 1`
/// (Eq. 16; Eq. 20 for volumes). Relative error ≲ 1e-14 for every `i` up to
/// [`MAX_INDEX`] and `α` in `[1e-6, 1−1e-6]`.
pub fn shrink(i: u64, alpha: f64) -> f64 {
    assert!(
        (1..=MAX_INDEX).contains(&i),
        "iteration index {i} out of 1..=2^53"
    );
    if i <= PRODUCT_UP_TO {
        let mut num = 1.0;
        let mut den = 1.0;
        for k in 1..i {
            num *= k as f64 + alpha;
            den *= k as f64;
        }
        return num / (den * i as f64);
    }
    // ln R(i) = [ln Γ(i+α) − ln Γ(i+1)] − ln Γ(1+α), each difference computed
    // without cancellation (see `special`).
    (ln_gamma_ratio(i as f64 + 1.0, alpha - 1.0) - ln_gamma_1p(alpha)).exp()
}

/// The global radius of iteration `i` for reference radius `r1` (Eq. 15/16 on
/// surfaces, Eq. 20 in volumes).
pub fn radius(r1: f64, i: u64, alpha: f64, dim: Dim) -> f64 {
    let s = shrink(i, alpha);
    match dim {
        Dim::Surface => r1 * s.sqrt(),
        Dim::Volume => r1 * s.cbrt(),
    }
}

/// `Var[ε_i] / Var[ε_1] = i Π_{k=1}^{i−1} k/(k+α) = 1/R(i)` (Eq. 12).
pub fn variance_ratio(i: u64, alpha: f64) -> f64 {
    1.0 / shrink(i, alpha)
}

/// `Var[ε̄_N] / Var[ε_1] = (1/N²) Σ_{i=1}^N 1/R(i)` (Eq. 13), in closed form.
///
/// `1/R(i) = Γ(1+α) Γ(i+1)/Γ(i+α)`, and `Γ(i+1)/Γ(i+α)` is the forward
/// difference of `T(i) = Γ(i+1) / ((2−α) Γ(i+α−1))`, so the sum telescopes to
/// `Σ_{i=1}^N 1/R(i) = ((N+1)/R(N) − α) / (2−α)`. Decays as `O(N^−α)` (Eq. 14).
pub fn mean_variance_ratio(n: u64, alpha: f64) -> f64 {
    let nf = n as f64;
    ((nf + 1.0) / shrink(n, alpha) - alpha) / ((2.0 - alpha) * nf * nf)
}

/// `E[ε_i] / E[ε_1] = R(i)` (Eq. 17): the bias follows the squared radius.
pub fn bias_ratio(i: u64, alpha: f64) -> f64 {
    shrink(i, alpha)
}

/// `E[ε̄_N] / E[ε_1] = (1/N) Σ_{i=1}^N R(i)` (Eq. 18) in the closed form of
/// Appendices F and H: `Σ_{i=1}^N R(i) = ((N+α) R(N) − 1)/α`. The numerator
/// is evaluated as `expm1(ln Γ(N+1+α) − ln Γ(N+1) − ln Γ(1+α))` so that it
/// keeps its digits when α is tiny. Decays as `O(N^{α−1})` (Eq. 19).
pub fn mean_bias_ratio(n: u64, alpha: f64) -> f64 {
    assert!((1..MAX_INDEX).contains(&n));
    let nf = n as f64;
    let g = ln_gamma_ratio(nf + 1.0, alpha) - ln_gamma_1p(alpha);
    g.exp_m1() / (alpha * nf)
}

/// One line of the predicted-convergence table (`ppm-drive schedule`).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    pub iteration: u64,
    /// r_i for the given reference radius.
    pub radius: f64,
    /// Var[ε_i]/Var[ε_1] (Eq. 12).
    pub var_ratio: f64,
    /// Var[ε̄_N]/Var[ε_1] (Eq. 13).
    pub mean_var_ratio: f64,
    /// E[ε_i]/E[ε_1] (Eq. 17).
    pub bias_ratio: f64,
    /// E[ε̄_N]/E[ε_1] (Eq. 18).
    pub mean_bias_ratio: f64,
    /// N^−α, the asymptotic order of the variance of the average (Eq. 14).
    #[serde(rename = "n_pow_minus_alpha")]
    pub order_var: f64,
    /// N^(α−1), the asymptotic order of the expected average error (Eq. 19).
    #[serde(rename = "n_pow_alpha_minus_1")]
    pub order_bias: f64,
}

impl Row {
    /// The row's numbers in column order, after the iteration.
    fn values(&self) -> [f64; 7] {
        [
            self.radius,
            self.var_ratio,
            self.mean_var_ratio,
            self.bias_ratio,
            self.mean_bias_ratio,
            self.order_var,
            self.order_bias,
        ]
    }
}

/// The table row for iteration `n`.
pub fn row(n: u64, r1: f64, alpha: f64, dim: Dim) -> Row {
    let nf = n as f64;
    Row {
        iteration: n,
        radius: radius(r1, n, alpha, dim),
        var_ratio: variance_ratio(n, alpha),
        mean_var_ratio: mean_variance_ratio(n, alpha),
        bias_ratio: bias_ratio(n, alpha),
        mean_bias_ratio: mean_bias_ratio(n, alpha),
        order_var: nf.powf(-alpha),
        order_bias: nf.powf(alpha - 1.0),
    }
}

/// Which iterations a table of `n` rows shows: all of them when `all` or
/// `n <= 100`; otherwise 1..10 and then 1, 2, 5 × 10^k, always ending at `n`.
pub fn table_indices(n: u64, all: bool) -> Vec<u64> {
    if all || n <= 100 {
        return (1..=n).collect();
    }
    let mut out: Vec<u64> = (1..=10).collect();
    let mut decade = 10u64;
    while let Some(next) = decade.checked_mul(10) {
        for m in [2, 5, 10] {
            let v = decade.saturating_mul(m);
            if v < n && v > *out.last().unwrap() {
                out.push(v);
            }
        }
        if next >= n {
            break;
        }
        decade = next;
    }
    out.push(n);
    out
}

/// How `ppm-drive schedule` prints its table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableFormat {
    /// Aligned columns under a commented header.
    Table,
    Csv,
    Json,
}

/// The predicted-convergence table of `ppm-drive schedule`: the [`row`]s of
/// [`table_indices`]`(iterations, all)`.
#[derive(Clone, Debug)]
pub struct Table {
    pub alpha: f64,
    /// The reference radius r1.
    pub radius: f64,
    pub dim: Dim,
    pub iterations: u64,
    pub all: bool,
    pub format: TableFormat,
}

impl Table {
    /// The table as printed, ending in a newline.
    pub fn text(&self) -> String {
        let rows: Vec<Row> = table_indices(self.iterations, self.all)
            .into_iter()
            .map(|i| row(i, self.radius, self.alpha, self.dim))
            .collect();
        match self.format {
            TableFormat::Json => self.json(&rows),
            TableFormat::Csv => csv(&rows),
            TableFormat::Table => self.aligned(&rows),
        }
    }

    fn json(&self, rows: &[Row]) -> String {
        let doc = serde_json::json!({
            "alpha": self.alpha, "radius": self.radius, "dim": self.dim.exponent(), "iterations": self.iterations, "rows": rows,
        });
        serde_json::to_string_pretty(&doc).expect("json") + "\n"
    }

    fn aligned(&self, rows: &[Row]) -> String {
        let surface = self.dim == Dim::Surface;
        let mut out = format!(
            "# alpha = {}, r1 = {}, {} (r^{} shrinks by (i+alpha)/(i+1) per iteration, Eq. {})\n",
            self.alpha,
            self.radius,
            if surface { "surfaces" } else { "volumes" },
            self.dim.exponent(),
            if surface { 15 } else { 20 }
        );
        out.push_str("# Var_i, E_i: variance and expected error of iteration i (Eq. 12, 17), relative to iteration 1\n");
        out.push_str("# Var_avg, E_avg: of the average of iterations 1..i (Eq. 13, 18); asymptotically N^-alpha and N^(alpha-1)\n");
        out.push_str(&format!(
            "{:>16} {:>14} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12}\n",
            "iteration", "radius", "Var_i", "Var_avg", "E_i", "E_avg", "N^-alpha", "N^(alpha-1)"
        ));
        for r in rows {
            let [radius, ratios @ ..] = r.values();
            out.push_str(&format!("{:>16} {radius:>14.8e}", r.iteration));
            for v in ratios {
                out.push_str(&format!(" {v:>12.5e}"));
            }
            out.push('\n');
        }
        out
    }
}

fn csv(rows: &[Row]) -> String {
    let mut out = String::from(
        "iteration,radius,var_ratio,mean_var_ratio,bias_ratio,mean_bias_ratio,n_pow_minus_alpha,n_pow_alpha_minus_1\n",
    );
    for r in rows {
        out.push_str(&r.iteration.to_string());
        for v in r.values() {
            out.push_str(&format!(",{v:?}"));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALPHAS: [f64; 6] = [1e-6, 0.01, 0.3, 2.0 / 3.0, 0.7, 1.0 - 1e-6];

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn appendix_g_identities_hold_exactly() {
        for &a in &ALPHAS {
            let r1 = 1.7;
            let r2 = radius(r1, 2, a, Dim::Surface);
            let r3 = radius(r1, 3, a, Dim::Surface);
            let r4 = radius(r1, 4, a, Dim::Surface);
            assert_eq!(shrink(1, a), 1.0);
            assert_eq!(shrink(2, a), (a + 1.0) / 2.0);
            assert_eq!(shrink(3, a), (1.0 + a) * (2.0 + a) / 6.0);
            assert_eq!(shrink(4, a), (1.0 + a) * (2.0 + a) * (3.0 + a) / 24.0);
            assert!(rel(r2 * r2, r1 * r1 * (a + 1.0) / 2.0) < 4e-16);
            assert!(rel(r3 * r3, r1 * r1 * (a + 1.0) * (a + 2.0) / 6.0) < 4e-16);
            assert!(rel(r4 * r4, r1 * r1 * (a + 1.0) * (a + 2.0) * (a + 3.0) / 24.0) < 4e-16);
        }
    }

    #[test]
    fn follows_the_recurrence_of_eq_15_everywhere() {
        // r_{i+1}²/r_i² = (i+α)/(i+1), including across the switch from the
        // product to the Stirling evaluation.
        for &a in &ALPHAS {
            for i in (1..200u64).chain([
                1_000,
                65_535,
                1 << 20,
                1_000_000_007,
                1 << 40,
                999_999_999_999_999,
            ]) {
                let q = shrink(i + 1, a) / shrink(i, a);
                let want = (i as f64 + a) / (i as f64 + 1.0);
                assert!(rel(q, want) < 1e-14, "a={a} i={i} {q} {want}");
            }
        }
    }

    #[test]
    fn volumes_shrink_the_cube() {
        let (a, r1) = (0.5, 2.0);
        for i in [2, 7, 1000, 1 << 33] {
            let r = radius(r1, i, a, Dim::Volume);
            assert!(rel(r.powi(3), r1.powi(3) * shrink(i, a)) < 1e-14);
        }
    }

    #[test]
    fn closed_forms_equal_direct_sums() {
        for &a in &ALPHAS {
            let (mut sv, mut sb) = (0.0, 0.0);
            for n in 1..=3000u64 {
                sv += variance_ratio(n, a);
                sb += bias_ratio(n, a);
                let nf = n as f64;
                assert!(
                    rel(mean_variance_ratio(n, a), sv / (nf * nf)) < 1e-12,
                    "a={a} n={n}"
                );
                assert!(rel(mean_bias_ratio(n, a), sb / nf) < 1e-12, "a={a} n={n}");
            }
        }
    }

    #[test]
    fn asymptotic_orders_of_eq_14_and_19() {
        // Var[ε̄_N] ~ C N^−α and E[ε̄_N] ~ C N^{α−1}: the local slopes in log-log
        // approach the exponents.
        for &a in &[0.3, 0.5, 0.7] {
            let slope = |f: &dyn Fn(u64) -> f64, n: u64| (f(10 * n) / f(n)).log10();
            let sv = slope(&|n| mean_variance_ratio(n, a), 1_000_000_000_000);
            let sb = slope(&|n| mean_bias_ratio(n, a), 1_000_000_000_000);
            assert!((sv + a).abs() < 1e-6, "a={a} slope {sv}");
            assert!((sb - (a - 1.0)).abs() < 1e-3, "a={a} slope {sb}");
        }
    }

    #[test]
    fn no_overflow_underflow_or_nan_at_the_extremes() {
        for &a in &[1e-6, 1e-3, 0.5, 1.0 - 1e-6] {
            for i in [1, 2, 17, 18, 19, 1_000_000, MAX_INDEX - 1] {
                for v in [
                    shrink(i, a),
                    mean_variance_ratio(i, a),
                    mean_bias_ratio(i, a),
                    variance_ratio(i, a),
                ] {
                    assert!(v.is_finite() && v > 0.0, "a={a} i={i} v={v}");
                }
            }
        }
    }
}
