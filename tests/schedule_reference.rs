//! The radius schedule and its predicted convergence against independent
//! references: a 50-digit mpmath table (tests/data/gen_radius_reference.py,
//! which sums Eqs. 13 and 18 term by term / by Euler–Maclaurin, not with the
//! closed forms used by the code) and exact rational products.

use num_rational::BigRational;
use num_traits::{One, ToPrimitive};
use ppm_drive::schedule::{Dim, mean_bias_ratio, mean_variance_ratio, radius, shrink};

struct Ref {
    alpha: f64,
    i: u64,
    r: f64,
    v: f64,
    e: f64,
}

fn table() -> Vec<Ref> {
    let text = include_str!("data/radius_reference.tsv");
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            Ref {
                alpha: f[0].parse().unwrap(),
                i: f[1].parse().unwrap(),
                r: f[2].parse().unwrap(),
                v: f[3].parse().unwrap(),
                e: f[4].parse().unwrap(),
            }
        })
        .collect()
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

#[test]
fn radius_matches_50_digit_reference_to_1e_12_up_to_1e15() {
    let rows = table();
    assert_eq!(rows.len(), 88);
    let mut worst = (0.0f64, 0.0, 0);
    for row in &rows {
        let got = shrink(row.i, row.alpha);
        let err = rel(got, row.r);
        if err > worst.0 {
            worst = (err, row.alpha, row.i);
        }
        assert!(
            err <= 1e-12,
            "R({}, alpha={}) = {got:e}, reference {:e}, rel err {err:e}",
            row.i,
            row.alpha,
            row.r
        );
        // The radius itself (r_i = r1 sqrt(R)) inherits half the relative error.
        let r = radius(2.0, row.i, row.alpha, Dim::Surface);
        assert!(rel(r, 2.0 * row.r.sqrt()) <= 1e-12);
    }
    assert!(rows.iter().any(|r| r.i == 1_000_000_000_000_000));
    eprintln!(
        "worst relative error of R(i): {:.2e} at alpha={} i={}",
        worst.0, worst.1, worst.2
    );
}

#[test]
fn predicted_convergence_matches_reference() {
    for row in table() {
        let v = mean_variance_ratio(row.i, row.alpha);
        let e = mean_bias_ratio(row.i, row.alpha);
        assert!(
            rel(v, row.v) <= 1e-12,
            "Var ratio N={} alpha={}: {v:e} vs {:e}",
            row.i,
            row.alpha,
            row.v
        );
        // E needs expm1 of a quantity ~ alpha ln N; for alpha = 1e-6 it keeps ~10 digits.
        let tol = if row.alpha < 1e-3 { 1e-9 } else { 1e-12 };
        assert!(
            rel(e, row.e) <= tol,
            "E ratio N={} alpha={}: {e:e} vs {:e} ({:e})",
            row.i,
            row.alpha,
            row.e,
            rel(e, row.e)
        );
    }
}

/// R(i) as an exact rational: Π_{k=1}^{i−1} (k+α)/k / i, with α = p/q exactly.
fn exact(i: u64, alpha: BigRational) -> BigRational {
    let mut r = BigRational::one();
    for k in 1..i {
        let k = BigRational::from_integer(k.into());
        r = r * (k.clone() + alpha.clone()) / k;
    }
    r / BigRational::from_integer(i.into())
}

#[test]
fn radius_matches_exact_rational_products() {
    for (p, q) in [
        (7, 10),
        (2, 3),
        (1, 1_000_000),
        (999_999, 1_000_000),
        (1, 2),
    ] {
        let alpha_exact = BigRational::new(p.into(), q.into());
        let alpha = p as f64 / q as f64;
        for i in [1u64, 2, 3, 4, 5, 10, 17, 18, 19, 20, 50, 100, 1000] {
            let want = exact(i, alpha_exact.clone()).to_f64().unwrap();
            let got = shrink(i, alpha);
            // α itself is rounded to f64 (relative 1e-16), which moves R by at most ~i·1e-16·ln i... well below 1e-12.
            assert!(
                rel(got, want) <= 1e-12,
                "i={i} alpha={p}/{q}: {got:e} vs {want:e}"
            );
        }
    }
}
