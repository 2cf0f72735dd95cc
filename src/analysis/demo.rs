//! `ppm-drive demo memoryless`: a demonstration, ready for a slide, that the
//! iterations of memoryless PPM are independent (Sec. 4.3). The same N
//! iterations are averaged four ways: in order with one iteration in flight;
//! one at a time in a shuffled order, each as its own one-iteration run
//! (`--range i..i --partial`) merged in that order; with several jobs, so
//! they finish in whatever order the machine gives; and as two `--range`
//! halves merged. The four averages are compared value by value. Then the
//! radius sequence of Eq. 15 is plotted next to the per-pixel radius update
//! of the original progressive photon mapping (Hachisuka et al. 2008, their
//! Eqs. 7 and 9) in a region of constant photon density: Appendix G proves
//! they are the same sequence, which needs no per-pixel statistics.
//!
//! Writes DIR/memoryless.md, DIR/radius.png and DIR/average.png.

use super::plot::{Plot, Series, write_png};
use crate::accum::Accumulator;
use crate::error::DriveError;
use crate::merge;
use crate::run::config::RenderConfig;
use crate::run::{self, RunEnv};
use crate::schedule::{self, Dim};
use crate::seed::stream_seed;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// What the demo does.
pub struct Demo {
    /// The render of N iterations (`Stop::Iterations(N)`), quiet, no outputs.
    pub render: RenderConfig,
    pub iterations: u64,
    /// Jobs of the parallel way.
    pub jobs: usize,
    pub out: PathBuf,
}

/// One way of averaging, and how far it is from the first.
pub struct Way {
    pub name: String,
    pub how: String,
    pub acc: Accumulator,
}

/// Runs the four ways and writes the page and the plots.
pub fn demo(d: &Demo, interrupt: &AtomicBool) -> Result<Vec<Way>, DriveError> {
    std::fs::create_dir_all(&d.out).map_err(|e| {
        DriveError::Input(format!("--out {}: cannot create it: {e}", d.out.display()))
    })?;
    let scratch = tempfile::Builder::new()
        .prefix(&crate::fsutil::scratch_prefix("demo"))
        .tempdir()
        .map_err(|e| DriveError::Runtime(format!("cannot create a scratch directory: {e}")))?;
    let n = d.iterations;
    let mut ways = Vec::new();
    let mut cfg = d.render.clone();
    cfg.jobs = Some(1);
    ways.push(Way {
        name: "in order".into(),
        how: format!("iterations 1..{n}, one in flight"),
        acc: average(&cfg, interrupt)?,
    });
    let order = shuffled(n, d.render.seed);
    let mut parts = Vec::new();
    for &i in &order {
        let mut one = cfg.clone();
        one.range = Some((i, i));
        parts.push(partial(
            &one,
            &scratch.path().join(format!("it-{i}.ppmacc")),
            interrupt,
        )?);
    }
    let shown: Vec<String> = order.iter().take(8).map(u64::to_string).collect();
    ways.push(Way {
        name: "shuffled".into(),
        how: format!(
            "{n} one-iteration runs in the order {}{}, merged in that order",
            shown.join(", "),
            if order.len() > 8 { ", ..." } else { "" }
        ),
        acc: merge::merge(&parts)?.acc,
    });
    let mut par = d.render.clone();
    par.jobs = Some(d.jobs);
    ways.push(Way {
        name: format!("{} jobs", d.jobs),
        how: format!("{} iterations in flight, averaged as they finish", d.jobs),
        acc: average(&par, interrupt)?,
    });
    let half = n / 2;
    let mut halves = Vec::new();
    for (k, range) in [(1, half), (half + 1, n)].into_iter().enumerate() {
        let mut h = cfg.clone();
        h.range = Some(range);
        halves.push(partial(
            &h,
            &scratch.path().join(format!("half-{k}.ppmacc")),
            interrupt,
        )?);
    }
    ways.push(Way {
        name: "two halves".into(),
        how: format!("--range 1..{half} and --range {}..{n}, merged", half + 1),
        acc: merge::merge(&halves)?.acc,
    });
    write_page(d, &ways)?;
    Ok(ways)
}

/// The average of a run of `cfg`.
fn average(cfg: &RenderConfig, interrupt: &AtomicBool) -> Result<Accumulator, DriveError> {
    let backend = cfg
        .backend
        .create(&cfg.scene, &cfg.defines, cfg.size)
        .map_err(DriveError::Input)?;
    let clock = crate::run::budget::SystemClock::start();
    let env = RunEnv {
        clock: &clock,
        interrupt,
        observe: None,
    };
    Ok(run::render(cfg, backend.as_ref(), &env)?.accumulator)
}

/// Runs `cfg` (a `--range`) into the partial accumulator `path`.
fn partial(cfg: &RenderConfig, path: &Path, interrupt: &AtomicBool) -> Result<PathBuf, DriveError> {
    let mut c = cfg.clone();
    c.outputs.partial = Some(path.to_path_buf());
    average(&c, interrupt)?;
    Ok(path.to_path_buf())
}

/// 1..=n in an order drawn from `seed` (Fisher-Yates).
fn shuffled(n: u64, seed: u64) -> Vec<u64> {
    let mut v: Vec<u64> = (1..=n).collect();
    let mut rng = Draws::new(seed ^ 0x6d65_6d6f_7279);
    for i in (1..v.len()).rev() {
        let j = (rng.next_u64() % (i as u64 + 1)) as usize;
        v.swap(i, j);
    }
    v
}

/// The largest difference between two averages' means, absolute and
/// relative to the largest mean value, and whether their f32 images (what
/// the EXR holds) are identical.
fn difference(a: &Accumulator, b: &Accumulator) -> (f64, f64, bool) {
    let (ma, mb) = (a.mean(), b.mean());
    let inv = |acc: &Accumulator| 1.0 / acc.count.max(1) as f64;
    let (ia, ib) = (inv(a), inv(b));
    let mut worst = 0.0f64;
    let mut scale = 0.0f64;
    for (&x, &y) in a.sums().iter().zip(b.sums()) {
        worst = worst.max((x * ia - y * ib).abs());
        scale = scale.max((x * ia).abs());
    }
    (
        worst,
        worst / scale.max(f64::MIN_POSITIVE),
        ma.data == mb.data,
    )
}

/// The ratios r_i^2 / r_1^2 of Eq. 16 for i = 1..n, and those of the
/// original PPM's update (their Eqs. 7 and 9) in a region where the photon
/// density is constant: with the expected photon counts (Appendix G: the
/// same numbers) and with Poisson counts of mean `m1` in the first disc.
pub fn radius_sequences(n: u64, alpha: f64, m1: f64, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let eq16: Vec<f64> = (1..=n)
        .map(|i| schedule::radius(1.0, i, alpha, Dim::Surface).powi(2))
        .collect();
    let mut rng = Draws::new(seed);
    let mut hachisuka = |poisson: bool| {
        // N_1 = M_1: the first iteration's photons at r_1 (Appendix G).
        let (mut r2, mut acc_n) = (1.0f64, None::<f64>);
        let mut out = vec![1.0];
        for _ in 1..n {
            let mean = m1 * r2;
            let m = if poisson {
                poisson_draw(&mut rng, mean)
            } else {
                mean
            };
            let big_n = *acc_n.get_or_insert(m);
            if big_n + m > 0.0 {
                r2 *= (big_n + alpha * m) / (big_n + m);
            }
            acc_n = Some(big_n + alpha * m);
            out.push(r2);
        }
        out
    };
    let expected = hachisuka(false);
    let poisson = hachisuka(true);
    (eq16, expected, poisson)
}

/// A Poisson draw of mean `mean`: by inversion up to a mean of 50, above
/// that the normal approximation (rounded, at least 0), whose error is far
/// below what the plot can show.
fn poisson_draw(rng: &mut Draws, mean: f64) -> f64 {
    let mut unit = || ((rng.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
    if mean > 50.0 {
        let (u1, u2) = (unit(), unit());
        let z = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        return (mean + mean.sqrt() * z).round().max(0.0);
    }
    let u = unit();
    let (mut k, mut p) = (0.0, (-mean).exp());
    let mut cdf = p;
    while u > cdf && k < 10.0 * mean + 100.0 {
        k += 1.0;
        p *= mean / k;
        cdf += p;
    }
    k
}

/// Random numbers from (seed, k = 1, 2, ...), as every stream here is made.
struct Draws {
    seed: u64,
    k: u64,
}

impl Draws {
    fn new(seed: u64) -> Self {
        Draws { seed, k: 0 }
    }

    fn next_u64(&mut self) -> u64 {
        self.k += 1;
        stream_seed(self.seed, self.k)
    }
}

/// memoryless.md, radius.png and average.png.
fn write_page(d: &Demo, ways: &[Way]) -> Result<(), DriveError> {
    let fail =
        |p: &Path, e: String| DriveError::Runtime(format!("cannot write {}: {e}", p.display()));
    let png = d.out.join("average.png");
    crate::image::write_png(&png, &ways[0].acc.mean(), 0.0)
        .map_err(|e| fail(&png, e.to_string()))?;
    let alpha = d.render.alpha;
    let n = d.iterations.max(64);
    let (eq16, expected, sparse) = radius_sequences(n, alpha, 10.0, d.render.seed);
    let (_, _, dense) = radius_sequences(n, alpha, 1000.0, d.render.seed);
    let pts = |v: &[f64]| {
        v.iter()
            .enumerate()
            .map(|(i, &y)| ((i + 1) as f64, y))
            .collect()
    };
    let series = |name: &str, v: &[f64], dashed| Series {
        name: name.into(),
        points: pts(v),
        band: None,
        dashed,
    };
    let plot = Plot {
        title: format!(
            "the radius sequence, alpha {alpha}: Eq. 15 and the original PPM's per-pixel update"
        ),
        x_label: "iteration i".into(),
        y_label: "r_i^2 / r_1^2".into(),
        log_x: true,
        log_y: true,
        series: vec![
            series(
                "Eq. 15/16: r_{i+1}^2 / r_i^2 = (i + alpha) / (i + 1), no statistics",
                &eq16,
                false,
            ),
            series(
                "Hachisuka et al. with the expected photon counts (Appendix G)",
                &expected,
                true,
            ),
            series(
                "Hachisuka et al., Poisson counts, 10 photons in the first disc",
                &sparse,
                false,
            ),
            series(
                "Hachisuka et al., Poisson counts, 1000 photons in the first disc",
                &dense,
                false,
            ),
        ],
    };
    let radius = d.out.join("radius.png");
    write_png(&radius, &plot, 900, 560).map_err(|e| fail(&radius, e))?;
    let worst_expected = eq16
        .iter()
        .zip(&expected)
        .map(|(a, b)| (a / b - 1.0).abs())
        .fold(0.0, f64::max);
    let md = d.out.join("memoryless.md");
    crate::fsutil::write_bytes_atomic(&md, page(d, ways, worst_expected).as_bytes())
        .map_err(|e| fail(&md, e.to_string()))
}

/// The Markdown page.
fn page(d: &Demo, ways: &[Way], worst_expected: f64) -> String {
    let c = &d.render;
    let mut md = format!(
        "# Memoryless progressive photon mapping: any order, any split\n\n\
         Scene `{}`, backend {}, {} iterations, alpha {}, master seed {}. Iteration i is an ordinary \
         photon-mapping render at the global radius r_i of Eq. 16 with the seed of (master seed, i): \
         it needs nothing from the iterations before it. So the average of the same iterations is the \
         same however they are scheduled:\n\n\
         | way | how | largest difference from the first (absolute / relative) | EXR pixels identical |\n\
         |---|---|---|---|\n",
        c.scene.display(),
        c.backend.name(),
        d.iterations,
        c.alpha,
        c.seed
    );
    let first = &ways[0].acc;
    for w in ways {
        let (abs, rel, same) = difference(first, &w.acc);
        let _ = writeln!(
            md,
            "| {} | {} | {abs:.3e} / {rel:.3e} | {} |",
            w.name,
            w.how,
            if same { "yes" } else { "no" }
        );
    }
    let all_same = ways.iter().all(|w| difference(first, &w.acc).2);
    md += if all_same {
        "\nThe four averages are identical to the last bit. The sums are kept in f64 and each \
         image is f32: adding f32 values in f64 is exact while their exponents span less than \
         about 29 binary orders of magnitude, so here the order of the additions does not change \
         a single bit. (With a wider dynamic range the sums could differ in their last bits, \
         about 1e-16 relative, from summation order alone.)\n\n"
    } else {
        "\nThe sums are kept in f64; where the iterations are added in another order (several \
         jobs, merged parts) they differ in their last bits from summation order alone, about \
         1e-16 relative per addition. Nothing else differs: each iteration's image is the same \
         whatever ran before it.\n\n"
    };
    md += "\
           ![the average](average.png)\n\n\
           ## The radius sequence needs no statistics (Appendix G)\n\n\
           The original progressive photon mapping keeps, per pixel, the photon count N_i and shrinks \
           the radius by (N_i + alpha M_i) / (N_i + M_i) after finding M_i new photons. Where the photon \
           density is constant, Appendix G shows this gives exactly r_{i+1}^2 / r_i^2 = (i + alpha) / (i + 1), \
           Eq. 15, the global sequence ppm-drive uses. ";
    let _ = write!(
        md,
        "With the expected counts the two agree to {worst_expected:.1e} here (rounding). With random \
         (Poisson) counts the per-pixel sequence wanders around Eq. 15, the more the fewer photons a \
         disc holds; memoryless PPM has no such noise in its radii.\n\n![radius sequences](radius.png)\n"
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_original_update_with_expected_counts_is_eq_16() {
        for alpha in [0.1, 0.5, 2.0 / 3.0, 0.9] {
            let (eq16, expected, poisson) = radius_sequences(200, alpha, 1000.0, 7);
            for (i, (a, b)) in eq16.iter().zip(&expected).enumerate() {
                assert!(
                    (a / b - 1.0).abs() < 1e-12,
                    "alpha {alpha}, i {}: {a} vs {b}",
                    i + 1
                );
            }
            // Poisson counts wander, but with 1000 photons stay within 10 %.
            assert!(
                eq16.iter()
                    .zip(&poisson)
                    .all(|(a, b)| (a / b - 1.0).abs() < 0.1)
            );
            assert_ne!(expected, poisson);
        }
    }

    #[test]
    fn a_shuffle_is_a_permutation_that_depends_on_the_seed() {
        let a = shuffled(50, 1);
        let mut sorted = a.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (1..=50).collect::<Vec<u64>>());
        assert_ne!(a, shuffled(50, 2));
        assert_eq!(a, shuffled(50, 1));
    }
}
