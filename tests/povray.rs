//! `--backend povray` against the real POV-Ray 3.7 (Debian's `povray`),
//! with small images and few photons. The file runs with `harness = false`:
//! `main` lists the tests, which show as `ignored (SKIPPED: ...)` where
//! POV-Ray is missing (and fail instead under `PPM_DRIVE_NO_SKIP=1`, as in
//! `.ci/run`).
//!
//! What is measured (numbers in the assertions' comments and the README):
//! seeds change the caustic and repeat it exactly; the average of N
//! fixed-radius iterations has about 1/N of one iteration's variance in the
//! caustic (the error correlation between iterations is bounded); with the
//! shrinking radius of Eq. 15 the error against a high-photon reference
//! falls with N; the bounding-box specks leave the mean caustic brightness
//! unbiased; the sub-pixel camera shift converges to the box-filtered image;
//! media photons are gathered at the volume radius. The failure modes,
//! through the binary, are in `tests/povray_cli.rs`.

mod common;

use ppm_drive::backend::povray::PovrayBackend;
use ppm_drive::backend::{Backend, Control, IterationSpec};
use ppm_drive::image::Image;
use ppm_drive::kernel::Kernel;
use ppm_drive::schedule::{self, Dim};
use ppm_drive::seed::iteration_seed;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const BIN: &str = env!("CARGO_BIN_EXE_ppm-drive");
const INSTALL: &str = "apt-get install povray";
const SIZE: usize = 64;

fn fixture(name: &str) -> PathBuf {
    common::povray_fixture(name)
}

fn backend(scene: &str, defines: &[(&str, &str)], size: usize) -> PovrayBackend {
    let d: Vec<(String, String)> = defines
        .iter()
        .map(|(n, v)| (n.to_string(), v.to_string()))
        .collect();
    let b = PovrayBackend::new(&fixture(scene), &d, Some((size, size))).unwrap();
    b.preflight().unwrap();
    b
}

/// One iteration spec: seed, radius and photons as given.
fn spec(
    work: &Path,
    index: u64,
    seed: u64,
    radius: f64,
    photons: u64,
    threads: usize,
) -> IterationSpec {
    IterationSpec {
        index,
        radius,
        radius3: radius,
        reference_radius: radius,
        reference_radius3: radius,
        seed,
        master_seed: 0,
        photons,
        eye_samples: None,
        kernel: Kernel::Box,
        scene: PathBuf::new(),
        defines: vec![],
        size: None,
        expect_size: None,
        work_dir: work.to_path_buf(),
        threads,
    }
}

/// Renders the specs two at a time (one POV-Ray thread each).
fn render_all(b: &PovrayBackend, specs: &[IterationSpec]) -> Vec<Image> {
    let mut out: Vec<Option<Image>> = vec![None; specs.len()];
    for (pair, slots) in specs.chunks(2).zip(out.chunks_mut(2)) {
        std::thread::scope(|s| {
            for (sp, slot) in pair.iter().zip(slots.iter_mut()) {
                s.spawn(move || {
                    *slot = Some(b.render(sp, &Control::default()).expect("POV-Ray renders"));
                });
            }
        });
    }
    out.into_iter().map(Option::unwrap).collect()
}

/// Luminance-like sum of the channels per pixel.
fn values(img: &Image) -> Vec<f64> {
    img.data
        .chunks(3)
        .map(|p| p.iter().map(|&v| v as f64).sum())
        .collect()
}

fn mean_of(imgs: &[Vec<f64>]) -> Vec<f64> {
    let n = imgs.len() as f64;
    (0..imgs[0].len())
        .map(|k| imgs.iter().map(|v| v[k]).sum::<f64>() / n)
        .collect()
}

/// Pixels lit by photons: those that differ between any of the images
/// (the ray-traced part is identical in every iteration).
fn photon_mask(imgs: &[Vec<f64>]) -> Vec<bool> {
    (0..imgs[0].len())
        .map(|k| imgs.iter().any(|v| v[k] != imgs[0][k]))
        .collect()
}

/// Mean over masked pixels of (a - r1)(a - r2): with two references
/// independent of each other and of `a`, an unbiased estimate of the mean
/// squared error of `a` around their common expectation, free of the
/// references' own noise.
fn cross_mse(a: &[f64], r1: &[f64], r2: &[f64], mask: &[bool]) -> f64 {
    let (mut s, mut n) = (0.0, 0.0);
    for k in 0..a.len() {
        if mask[k] {
            s += (a[k] - r1[k]) * (a[k] - r2[k]);
            n += 1.0;
        }
    }
    s / n
}

fn seeds_change_the_caustic_and_the_same_seed_repeats_it() {
    let work = tempfile::tempdir().unwrap();
    let b = backend("caustic.pov", &[], SIZE);
    let r = 0.05;
    let imgs = render_all(
        &b,
        &[
            spec(work.path(), 1, 11 << 33, r, 5000, 1),
            spec(work.path(), 2, 11 << 33, r, 5000, 2),
            spec(work.path(), 3, 12 << 33, r, 5000, 1),
        ],
    );
    let v: Vec<Vec<f64>> = imgs.iter().map(values).collect();
    // Same seed: the same pixels, bit for bit, whatever the thread count.
    assert_eq!(imgs[0].data, imgs[1].data);
    let differ = v[0].iter().zip(&v[2]).filter(|(a, b)| a != b).count();
    let lit = v[0].iter().filter(|&&x| x > 0.0).count();
    eprintln!("pixels changed by the seed: {differ} of {lit} lit");
    assert!(differ > 100, "a new seed changed only {differ} pixels");
    // Only photon-lit pixels change: the direct light is ray traced.
    assert!(differ < lit / 2, "{differ} of {lit} lit pixels changed");
    // Without the specks every seed shoots the same photons: the second
    // image is refused as a repeat.
    let plain = backend("caustic.pov", &[("PPM_Decorrelate", "0")], SIZE);
    plain
        .render(
            &spec(work.path(), 4, 11 << 33, r, 5000, 1),
            &Control::default(),
        )
        .unwrap();
    let again = plain.render(
        &spec(work.path(), 5, 12 << 33, r, 5000, 1),
        &Control::default(),
    );
    match again {
        Err(ppm_drive::backend::BackendError::Failed(e)) => {
            assert!(e.contains("the same image as for iteration 4"), "{e}")
        }
        other => panic!("expected the repeat to fail: {other:?}"),
    }
    // The work directory is left empty but for the built-in ppm.inc.
    let left: Vec<String> = std::fs::read_dir(work.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["ppm.inc"]);
}

/// MSE(mean of n) / MSE(one) over the photon-lit pixels of `b`'s images
/// at a fixed radius, against two references with 16x the photons, and the
/// number of photon-lit pixels.
fn variance_ratio(b: &PovrayBackend, r: f64, m: u64, n: usize) -> (f64, usize) {
    let work = tempfile::tempdir().unwrap();
    let mut specs: Vec<IterationSpec> = (0..n as u64)
        .map(|i| spec(work.path(), i + 1, iteration_seed(7, i + 1), r, m, 1))
        .collect();
    specs.push(spec(work.path(), 101, iteration_seed(8, 1), r, 16 * m, 1));
    specs.push(spec(work.path(), 102, iteration_seed(8, 2), r, 16 * m, 1));
    let imgs: Vec<Vec<f64>> = render_all(b, &specs).iter().map(values).collect();
    let (its, refs) = imgs.split_at(n);
    let mask = photon_mask(its);
    let lit = mask.iter().filter(|&&x| x).count();
    let single: f64 = its
        .iter()
        .map(|v| cross_mse(v, &refs[0], &refs[1], &mask))
        .sum::<f64>()
        / n as f64;
    let avg = cross_mse(&mean_of(its), &refs[0], &refs[1], &mask);
    (avg / single, lit)
}

/// The mean pairwise error correlation between iterations that gives
/// Var(mean of N) / Var(one) = (1 + (N-1) rho) / N.
fn correlation(ratio: f64, n: usize) -> f64 {
    (ratio * n as f64 - 1.0) / (n as f64 - 1.0)
}

fn fixed_radius_average_has_one_nth_of_the_variance() {
    let n = 8;
    let (ratio, lit) = variance_ratio(&backend("caustic.pov", &[], SIZE), 0.04, 4000, n);
    let rho = correlation(ratio, n);
    eprintln!(
        "caustic: photon-lit pixels {lit}; MSE(mean of {n}) / MSE(one) = {ratio:.4} (ideal {:.4}), error correlation rho = {rho:+.4}",
        1.0 / n as f64
    );
    assert!(lit > 200, "only {lit} photon-lit pixels");
    // Measured: ratio 0.117, rho -0.009. The cross-MSE of an average of 8
    // has a relative standard error of roughly 20 % over a thousand
    // spatially correlated pixels, so 0.2 (rho < 0.09) is a loose but real
    // bound: without the specks the ratio is exactly 1.
    assert!(ratio < 0.2, "variance ratio {ratio} (rho {rho})");
    assert!(ratio > 0.05, "variance ratio {ratio} suspiciously small");
}

fn a_light_inside_its_target_is_decorrelated_too() {
    // examples/light-fixture: the light sits inside the glass, where
    // PPM_TargetAround moves the photon grid; every room pixel is photon lit.
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/light-fixture/scene.pov");
    // The camera shift is fixed: its own noise is tested separately.
    let d = [("PPM_PixelShift".to_string(), "<0, 0>".to_string())];
    let b = PovrayBackend::new(&scene, &d, Some((48, 48))).unwrap();
    b.preflight().unwrap();
    let n = 8;
    let (ratio, lit) = variance_ratio(&b, 0.06, 20000, n);
    let rho = correlation(ratio, n);
    eprintln!(
        "light-fixture: photon-lit pixels {lit}; MSE(mean of {n}) / MSE(one) = {ratio:.4}, rho = {rho:+.4}"
    );
    assert!(lit > 1000, "only {lit} photon-lit pixels");
    // Same bound as for the caustic (measured: see the README).
    assert!(
        ratio < 0.2 && ratio > 0.05,
        "variance ratio {ratio} (rho {rho})"
    );
}

/// Sum over pixels of `a - base`: the photon-mapped light in the image.
fn photon_sum(a: &[f64], base: &[f64]) -> f64 {
    a.iter().zip(base).map(|(x, b)| x - b).sum()
}

fn mean_and_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

fn the_specks_leave_the_mean_caustic_brightness_unbiased() {
    // POV-Ray's photons sit on a fixed grid, whose total light on the
    // caustic swings by +-15 % as the spacing changes (measured over photon
    // counts 50k..79k: 1444 to 1937, a beat between grid and sphere). The
    // reference is the other decorrelation trick of the notes: the plain
    // target (no specks) at 24 spacings stratified over [1, 1.25) x base,
    // about four periods of the swing at 64k photons, six points each.
    let work = tempfile::tempdir().unwrap();
    let (r, m, k, kp) = (0.04, 64000u64, 12u64, 24u64);
    let b = backend("caustic.pov", &[], SIZE);
    let plain = backend("caustic.pov", &[("PPM_Decorrelate", "0")], SIZE);
    let specked: Vec<IterationSpec> = (1..=k)
        .map(|i| spec(work.path(), i, iteration_seed(9, i), r, m, 1))
        .collect();
    let mut spaced: Vec<IterationSpec> = (0..kp)
        .map(|j| {
            let f = 1.0 + 0.25 * (j as f64 + 0.5) / kp as f64;
            let mj = (m as f64 / (f * f)).round() as u64;
            spec(work.path(), 100 + j, 0, r, mj, 1)
        })
        .collect();
    // One photon: the ray-traced part alone.
    spaced.push(spec(work.path(), 200, 0, r, 1, 1));
    let a: Vec<Vec<f64>> = render_all(&b, &specked).iter().map(values).collect();
    let p: Vec<Vec<f64>> = render_all(&plain, &spaced).iter().map(values).collect();
    let base = &p[kp as usize];
    let sums = |imgs: &[Vec<f64>]| {
        imgs.iter()
            .map(|v| photon_sum(v, base))
            .collect::<Vec<f64>>()
    };
    let (ms, ses) = mean_and_se(&sums(&a));
    let (mp, sep) = mean_and_se(&sums(&p[..kp as usize]));
    let bias = ms / mp - 1.0;
    let se = (ses * ses + sep * sep).sqrt() / mp;
    eprintln!(
        "photon light in the image: specks {ms:.1} +- {ses:.1}, plain over spacings {mp:.1} +- {sep:.1}: bias {bias:+.4} +- {se:.4}"
    );
    // Measured: specks 1668 +- 8 and 1692 +- 15 (two sets of 12 seeds);
    // plain over 24 spacings 1671 +- 31 (photon counts 50k..79k) and, as
    // here, 1685 +- 35: bias +0.46 % +- 2.2 %. Both agree with 256k photons
    // (1678 +- 4). The se of the plain mean overstates its error, as the
    // spacings are stratified. 3 % is twice the largest difference seen and
    // would catch the +-15 % of a grid that the specks failed to move, or a
    // photon power scaled wrongly with the moved cone. (At 4k photons the
    // specked mean is about 4 % low: see the caveat in ppm.inc.)
    assert!(bias.abs() < 0.03, "bias {bias} +- {se}");
}

fn with_the_shrinking_radius_the_error_falls_with_n() {
    let work = tempfile::tempdir().unwrap();
    let b = backend("caustic.pov", &[], SIZE);
    let (r1, alpha, m, n) = (0.08, 0.7, 3000u64, 16u64);
    let specs: Vec<IterationSpec> = (1..=n)
        .map(|i| {
            // r_i of Eq. 16: r^2 shrinks by (i + alpha)/(i + 1) a step (Eq. 15).
            let r = schedule::radius(r1, i, alpha, Dim::Surface);
            spec(work.path(), i, iteration_seed(3, i), r, m, 1)
        })
        .collect();
    let its: Vec<Vec<f64>> = render_all(&b, &specs).iter().map(values).collect();
    // Reference: r = r1/4 with 2M photons, a seed of its own: its variance
    // is (3000 r1^2) / (2e6 r1^2/16) = 2.4 % and its bias 1/16 of
    // iteration 1's (Eq. 5: bias ~ r^2).
    let rb = backend("caustic.pov", &[("PPM_GatherMax", "4e6")], SIZE);
    let reference = &values(
        &render_all(
            &rb,
            &[spec(
                work.path(),
                1000,
                iteration_seed(4, 1),
                r1 / 4.0,
                2_000_000,
                2,
            )],
        )[0],
    );
    let mask = photon_mask(&its);
    let rmse = |k: usize| {
        let avg = mean_of(&its[..k]);
        let (mut s, mut c) = (0.0, 0.0);
        for p in 0..avg.len() {
            if mask[p] {
                s += (avg[p] - reference[p]).powi(2);
                c += 1.0;
            }
        }
        (s / c).sqrt()
    };
    let e: Vec<f64> = [1, 2, 4, 8, 16].iter().map(|&k| rmse(k)).collect();
    let peak = |v: &[f64]| {
        v.iter()
            .zip(&mask)
            .filter(|(_, m)| **m)
            .map(|(x, _)| *x)
            .fold(0.0, f64::max)
    };
    eprintln!(
        "RMSE vs reference at N = 1, 2, 4, 8, 16: {:?}; caustic peak N=1 {:.3}, mean of 16 {:.3}, reference {:.3}",
        e,
        peak(&its[0]),
        peak(&mean_of(&its)),
        peak(reference)
    );
    // Measured: 4.28, 4.00, 3.78, 3.60, 3.51 and the peak 156 -> 183
    // (reference 234). The error is mostly bias at the sharp caustic edge,
    // which falls slowly at alpha = 0.7 (Eq. 18/19: O(N^(alpha-1)) for
    // large N); it must fall at every doubling we check and by 10 % overall,
    // and the caustic must sharpen.
    assert!(
        e[4] < e[2] && e[2] < e[0] && e[4] < 0.9 * e[0],
        "RMSE did not fall: {e:?}"
    );
    assert!(
        peak(&mean_of(&its)) > 1.05 * peak(&its[0]),
        "the caustic did not sharpen"
    );
}

fn the_sub_pixel_camera_shift_converges_to_the_box_filtered_image() {
    let work = tempfile::tempdir().unwrap();
    let n = 16u64;
    let b = backend("checker.pov", &[], SIZE);
    let specs: Vec<IterationSpec> = (1..=n)
        .map(|i| spec(work.path(), i, iteration_seed(5, i), 0.05, 100, 1))
        .collect();
    let its: Vec<Vec<f64>> = render_all(&b, &specs).iter().map(values).collect();
    // The box-filtered image: 4x the resolution, unshifted, averaged 4x4.
    let k = 4;
    let hi = backend("checker.pov", &[("PPM_PixelShift", "<0, 0>")], k * SIZE);
    let fine = values(&render_all(&hi, &[spec(work.path(), 99, 0, 0.05, 100, 2)])[0]);
    let reference: Vec<f64> = (0..SIZE * SIZE)
        .map(|p| {
            let (x, y) = (p % SIZE, p / SIZE);
            let mut s = 0.0;
            for dy in 0..k {
                for dx in 0..k {
                    s += fine[(k * y + dy) * k * SIZE + k * x + dx];
                }
            }
            s / (k * k) as f64
        })
        .collect();
    let centred = backend("checker.pov", &[("PPM_PixelShift", "<0, 0>")], SIZE);
    let one = values(&render_all(&centred, &[spec(work.path(), 98, 0, 0.05, 100, 2)])[0]);
    let rms = |a: &[f64]| {
        (a.iter()
            .zip(&reference)
            .map(|(x, r)| (x - r).powi(2))
            .sum::<f64>()
            / a.len() as f64)
            .sqrt()
    };
    let mean = |a: &[f64]| a.iter().sum::<f64>() / a.len() as f64;
    let avg = mean_of(&its);
    let bias = mean(&avg) / mean(&reference) - 1.0;
    eprintln!(
        "RMS error vs box-filtered reference: unshifted {:.5}, one shifted {:.5}, mean of {n} shifted {:.5}; mean brightness bias {bias:+.5}",
        rms(&one),
        rms(&its[0]),
        rms(&avg)
    );
    // Measured: RMS error 0.509 unshifted, 0.581 for one shifted
    // iteration, 0.247 for the mean of 16 (16 independent shifts divide the
    // single-shift error by ~4, down to the reference's own 4x4 quadrature
    // error), and mean brightness bias -0.1 %.
    assert!(
        rms(&avg) < 0.6 * rms(&one),
        "{} vs {}",
        rms(&avg),
        rms(&one)
    );
    // Unbiased: a uniform shift keeps the image mean (up to edge pixels).
    assert!(bias.abs() < 0.01, "mean brightness bias {bias}");
}

/// Media photons are gathered at --radius3 (Eq. 20): the same photons give
/// another image at another volume radius; the average of 4 iterations
/// agrees with one render of 4x the photons at half the radii, within 4
/// standard errors of the iterations' spread plus 5 % for the radius bias.
/// The summary and the report give POV-Ray's photon counts.
fn media_photons_use_radius3_and_agree_with_more_photons() {
    let b = backend("media.pov", &[("PPM_GatherMax", "3e6")], 32);
    let work = tempfile::tempdir().unwrap();
    let mut s = spec(work.path(), 1, 11, 0.04, 64_000, 1);
    s.radius3 = 0.06;
    let small = b.render(&s, &Control::default()).unwrap();
    s.index = 2;
    s.radius3 = 0.24;
    let large = b.render(&s, &Control::default()).unwrap();
    assert_ne!(
        values(&small),
        values(&large),
        "--radius3 must reach the media gather"
    );
    let specs: Vec<IterationSpec> = (1..=4u64)
        .map(|i| {
            let mut s = spec(
                work.path(),
                10 + i,
                iteration_seed(3, i),
                schedule::radius(0.04, i, 0.7, Dim::Surface),
                64_000,
                1,
            );
            s.radius3 = schedule::radius(0.15, i, 0.7, Dim::Volume);
            s
        })
        .collect();
    let imgs: Vec<Vec<f64>> = render_all(&b, &specs).iter().map(values).collect();
    let means: Vec<f64> = imgs
        .iter()
        .map(|v| v.iter().sum::<f64>() / v.len() as f64)
        .collect();
    let m = means.iter().sum::<f64>() / 4.0;
    let se = (means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 3.0 / 4.0).sqrt();
    let mut r = spec(work.path(), 99, 5, 0.02, 256_000, 2);
    r.radius3 = 0.075;
    let reference = values(&b.render(&r, &Control::default()).unwrap());
    let want = reference.iter().sum::<f64>() / reference.len() as f64;
    eprintln!(
        "media: mean of 4 iterations {m:.4} +- {se:.4}, 4x photons at half the radii {want:.4}"
    );
    assert!((m - want).abs() <= 4.0 * se + 0.05 * want, "{m} vs {want}");
    // Through the CLI: the counts in the summary and the report.
    let d = tempfile::tempdir().unwrap();
    std::fs::copy(fixture("media.pov"), d.path().join("media.pov")).unwrap();
    let o = Command::new(BIN)
        .current_dir(d.path())
        .args([
            "render",
            "media.pov",
            "--radius",
            "0.04",
            "--radius3",
            "0.15",
            "--photons",
            "64000",
            "--size",
            "24x24",
            "-n",
            "1",
            "-D",
            "PPM_GatherMax=3e6",
            "-o",
            "m.exr",
            "--report",
            "r.json",
        ])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("photons per iteration (povray's statistics):") && e.contains(" stored"),
        "{e}"
    );
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("r.json")).unwrap()).unwrap();
    assert!(
        report["iterations"][0]["photons_stored"].as_u64().unwrap() > 100_000,
        "{report}"
    );
}

fn main() -> std::process::ExitCode {
    let povray = common::Need::program("povray", INSTALL);
    let all = trials!(&povray;
        seeds_change_the_caustic_and_the_same_seed_repeats_it,
        fixed_radius_average_has_one_nth_of_the_variance,
        a_light_inside_its_target_is_decorrelated_too,
        the_specks_leave_the_mean_caustic_brightness_unbiased,
        with_the_shrinking_radius_the_error_falls_with_n,
        the_sub_pixel_camera_shift_converges_to_the_box_filtered_image,
        media_photons_use_radius3_and_agree_with_more_photons,
    );
    common::run(all)
}
