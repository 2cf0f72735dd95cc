//! Test machinery shared by the BSDF tests: the chi-square test of a
//! sampler against its pdf (as Mitsuba's and pbrt's suites), with its
//! incomplete-gamma p-value, the albedo by a sampler's own estimator, and
//! small helpers.

use crate::math::{Vec3, vec3};
use crate::render::bsdf::BsdfSample;
use crate::render::sampling::Rng;
use std::f32::consts::PI;

/// The albedo by a sampler's own estimator (the mean sample weight, per
/// channel, lost samples counting zero): `n`² stratified `u2` (cell
/// midpoints), `u1` from the golden-ratio sequence.
pub fn albedo(n: usize, sample: impl Fn(f32, (f32, f32)) -> Option<BsdfSample>) -> [f64; 3] {
    let g = 0.618_033_988_749_895f64;
    let mut s = [0f64; 3];
    for i in 0..n {
        for j in 0..n {
            let u2 = ((i as f32 + 0.5) / n as f32, (j as f32 + 0.5) / n as f32);
            let u1 = (((i * n + j) as f64 * g).fract()) as f32;
            if let Some(smp) = sample(u1, u2) {
                for (c, sc) in s.iter_mut().enumerate() {
                    *sc += smp.weight[c] as f64;
                }
            }
        }
    }
    s.map(|v| v / (n * n) as f64)
}

/// The direction with polar angle `theta` and azimuth `phi`.
pub fn sph(theta: f32, phi: f32) -> Vec3 {
    vec3(
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    )
}

/// Relative difference, with an absolute floor for values near zero.
pub fn rel_diff(got: f32, want: f32) -> f32 {
    (got - want).abs() / want.abs().max(1e-12)
}

/// ln Γ(x) for x > 0: Stirling's series after shifting x to ≥ 15
/// (truncation error below 1e-11).
pub fn ln_gamma(mut x: f64) -> f64 {
    let mut shift = 0.0;
    while x < 15.0 {
        shift -= x.ln();
        x += 1.0;
    }
    let x3 = x * x * x;
    shift + (x - 0.5) * x.ln() - x + 0.5 * (2.0 * std::f64::consts::PI).ln() + 1.0 / (12.0 * x)
        - 1.0 / (360.0 * x3)
        + 1.0 / (1260.0 * x3 * x * x)
}

/// Regularised upper incomplete gamma Q(a, x) (Numerical Recipes'
/// series / continued fraction), for the chi-square p-value.
pub fn gamma_q(a: f64, x: f64) -> f64 {
    let ln_ga = ln_gamma(a);
    if x < a + 1.0 {
        let (mut sum, mut del, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        return 1.0 - sum * (-x + a * x.ln() - ln_ga).exp();
    }
    let tiny = 1e-300;
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / tiny;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..10_000 {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < tiny {
            d = tiny;
        }
        c = b + an / c;
        if c.abs() < tiny {
            c = tiny;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    (-x + a * x.ln() - ln_ga).exp() * h
}

#[test]
fn gamma_q_known_values() {
    // chi-square survival: dof 2 → exp(−x/2)
    assert!((gamma_q(1.0, 1.5) - (-1.5f64).exp()).abs() < 1e-9);
    assert!((ln_gamma(0.5) - 0.5 * std::f64::consts::PI.ln()).abs() < 1e-10);
    assert!((ln_gamma(7.0) - 720f64.ln()).abs() < 1e-10);
    // dof 100 at x = 124.342: p = 0.05
    assert!((gamma_q(50.0, 124.342 / 2.0) - 0.05).abs() < 1e-4);
    // dof 10 at x = 18.307: p = 0.05
    assert!((gamma_q(5.0, 18.307 / 2.0) - 0.05).abs() < 1e-4);
}

const NT: usize = 16;
const NP: usize = 32;
const N: usize = 400_000;

/// The nodes and weights of 8-point Gauss–Legendre on [0, 1].
fn gauss_legendre_8() -> Vec<(f64, f64)> {
    let gl: [(f64, f64); 4] = [
        (0.183_434_642_495_649_8, 0.362_683_783_378_362),
        (0.525_532_409_916_329, 0.313_706_645_877_887_3),
        (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
        (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
    ];
    gl.iter()
        .flat_map(|&(x, w)| [(0.5 - 0.5 * x, 0.5 * w), (0.5 + 0.5 * x, 0.5 * w)])
        .collect()
}

/// The (cos θ, φ) bin of a direction; `nt` bins of cos θ over [lo, 1].
fn bin(wo: Vec3, lo: f32, nt: usize) -> usize {
    let ct = wo.z.clamp(lo, 1.0 - 1e-7);
    let mut phi = wo.y.atan2(wo.x);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let it = (((ct - lo) / (1.0 - lo) * nt as f32) as usize).min(nt - 1);
    let ip = ((phi / (2.0 * PI) * NP as f32) as usize).min(NP - 1);
    it * NP + ip
}

/// Expected counts per bin: the pdf integrated by Gauss–Legendre on a 6×3
/// sub-grid per bin, times the sample count.
fn expected(pdf: &dyn Fn(Vec3) -> f32, lo: f64, nt: usize) -> Vec<f64> {
    let nodes = gauss_legendre_8();
    let (st, sp) = (6usize, 3usize);
    let mut exp = vec![0f64; nt * NP + 1];
    let (dct, dph) = (
        (1.0 - lo) / nt as f64,
        2.0 * std::f64::consts::PI / NP as f64,
    );
    for it in 0..nt {
        for ip in 0..NP {
            let mut s = 0.0;
            for a in 0..st {
                for c in 0..sp {
                    for &(xa, wa) in &nodes {
                        for &(xc, wc) in &nodes {
                            let ct = lo + (it as f64 + (a as f64 + xa) / st as f64) * dct;
                            let ph = (ip as f64 + (c as f64 + xc) / sp as f64) * dph;
                            let stt = (1.0 - ct * ct).max(0.0).sqrt();
                            let wo =
                                vec3((stt * ph.cos()) as f32, (stt * ph.sin()) as f32, ct as f32);
                            s += wa * wc * pdf(wo) as f64;
                        }
                    }
                }
            }
            exp[it * NP + ip] = s * dct * dph / (st * sp) as f64 * N as f64;
        }
    }
    let total: f64 = exp[..nt * NP].iter().sum();
    exp[nt * NP] = (N as f64 - total).max(0.0);
    exp
}

/// Pools bins (sorted by expected count) until each has ≥ 5 expected;
/// returns the chi-square p-value. Panics on samples where the pdf is 0.
fn pooled_p(obs: &[f64], exp: &[f64]) -> f64 {
    let mut order: Vec<usize> = (0..exp.len()).collect();
    order.sort_by(|&i, &j| exp[i].partial_cmp(&exp[j]).unwrap());
    let (mut chi2, mut dof) = (0.0, 0i64);
    let (mut pe, mut po) = (0.0, 0.0);
    for &i in &order {
        if exp[i] == 0.0 {
            assert!(
                obs[i] == 0.0,
                "samples where the pdf is zero (bin {i}, {} samples)",
                obs[i]
            );
            continue;
        }
        pe += exp[i];
        po += obs[i];
        if pe >= 5.0 {
            chi2 += (po - pe) * (po - pe) / pe;
            dof += 1;
            pe = 0.0;
            po = 0.0;
        }
    }
    if pe > 0.0 {
        chi2 += (po - pe) * (po - pe) / pe;
        dof += 1;
    }
    let dof = (dof - 1).max(1) as f64;
    if std::env::var("CHI2_DEBUG").is_ok() {
        eprintln!("chi2 {chi2} dof {dof}");
    }
    gamma_q(dof / 2.0, chi2 / 2.0)
}

/// Chi-square test of a sampler against its pdf: 400 000 directions from
/// `sample` (given a random stream; `None` = no sample or a delta lobe,
/// counted in one extra bin whose expectation is 1 − ∫ pdf) binned in
/// (cos θ, φ) over the upper hemisphere, or the whole sphere if `sphere`,
/// against the pdf integrated per bin. Returns the p-value.
pub fn chi2_p(
    mut sample: impl FnMut(&mut Rng) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f32,
    sphere: bool,
    seed: u64,
) -> f64 {
    let (lo, nt) = if sphere { (-1.0, 2 * NT) } else { (0.0, NT) };
    let mut obs = vec![0f64; nt * NP + 1];
    let mut rng = Rng::new(12345, 99, seed);
    for _ in 0..N {
        match sample(&mut rng) {
            Some(wo) if sphere || wo.z > 0.0 => obs[bin(wo, lo as f32, nt)] += 1.0,
            Some(wo) => panic!("sample below the surface: {wo:?}"),
            None => obs[nt * NP] += 1.0,
        }
    }
    pooled_p(&obs, &expected(&pdf, lo, nt))
}
