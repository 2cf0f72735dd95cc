//! The environment against Mitsuba's `envmap` `eval`, and its photon
//! sampling against its own pdf (chi-square) and its power.

use super::*;
use crate::math::Transform;
use crate::render::bsdf_tests::chi2_p;
use std::sync::Arc;

/// The 5x3 map of the Mitsuba script below: texel (x, y) is
/// (1 + x + 10y, 0.5 + 0.25xy, 3 − 0.5x + y).
fn test_map(scale: f32, to_world: Transform) -> EnvMap {
    let (w, h) = (5, 3);
    let texels = (0..h)
        .flat_map(|y| {
            (0..w).map(move |x| {
                let (x, y) = (x as f32, y as f32);
                vec3(1.0 + x + 10.0 * y, 0.5 + 0.25 * x * y, 3.0 - 0.5 * x + y)
            })
        })
        .collect();
    EnvMap {
        width: w,
        height: h,
        texels: Arc::new(texels),
        scale,
        to_world,
    }
}

fn rotation() -> Transform {
    Transform::rotate([0.0, 1.0, 0.0], 30.0).then_after(&Transform::rotate([1.0, 0.0, 0.0], 20.0))
}

fn env(map: EnvMap) -> Environment {
    Environment::new(&Light::EnvMap(map), vec3(0.5, -1.0, 2.0), 3.0).unwrap()
}

/// Mitsuba 3.9.1 (`scalar_rgb`) `envmap.eval` for escaping rays of
/// direction d, from:
///
/// ```python
/// import mitsuba as mi, numpy as np
/// mi.set_variant("scalar_rgb")
/// W, H = 5, 3
/// img = np.zeros((H, W, 3), dtype=np.float32)
/// for y in range(H):
///     for x in range(W):
///         img[y, x] = [1 + x + 10 * y, 0.5 + 0.25 * x * y, 3 - 0.5 * x + y]
/// e = mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(img), "scale": 2.0,
///     "to_world": mi.ScalarTransform4f().rotate([0, 1, 0], 30).rotate([1, 0, 0], 20)})
/// for d in [(0, 1, 0), (0, -1, 0), (0, 0, -1), (0.3, 0.2, 0.9), (-0.6, -0.5, 0.2),
///           (0.01, 0.3, -1), (-0.01, 0.3, -1), (0.2, 0.97, 0.05), (1, 0, 0), (-0.4, 0.1, 0.7)]:
///     d = np.array(d, dtype=float); d /= np.linalg.norm(d)
///     si = mi.SurfaceInteraction3f(); si.wi = mi.Vector3f(-d)
///     print(d, e.eval(si))
/// ```
#[test]
fn envmap_eval_matches_mitsuba() {
    #[rustfmt::skip]
    let want: [([f32; 3], [f32; 3]); 10] = [
        ([0.0000000, 1.0000000, 0.0000000], [10.44444, 1.222222, 4.444445]),
        ([0.0000000, -1.0000000, 0.0000000], [41.55555, 2.777778, 7.555555]),
        ([0.0000000, 0.0000000, -1.0000000], [26.32134, 1.146721, 8.136582]),
        ([0.3094264, 0.2062842, 0.9282791], [19.38099, 1.710646, 5.116538]),
        ([-0.7442084, -0.6201737, 0.2480695], [37.15286, 3.291022, 5.695028]),
        ([0.0095778, 0.2873347, -0.9577824], [22.91363, 1.19151, 7.635237]),
        ([-0.0095778, 0.2873347, -0.9577824], [23.07551, 1.222241, 7.579325]),
        ([0.201681, 0.9781526, 0.0504202], [5.225944, 1.001045, 6.30692]),
        ([1.0000000, 0.0000000, 0.0000000], [22.10302, 1.51012, 6.635615]),
        ([-0.492366, 0.1230915, 0.8616404], [24.06121, 2.174127, 4.748117]),
    ];
    let e = env(test_map(2.0, rotation()));
    for (d, l) in want {
        let got = e.eval(vec3(d[0], d[1], d[2]));
        let l = vec3(l[0], l[1], l[2]);
        assert!(
            (got - l).abs().max_elem() <= 2e-5 * l.max_elem(),
            "{d:?}: {got:?} vs Mitsuba's {l:?}"
        );
    }
}

/// A smooth but strongly varying map (a bright spot, a gradient, a black
/// band) for the sampling tests, under an oblique rotation.
fn sampling_map() -> EnvMap {
    let (w, h) = (16, 9);
    let texels = (0..h)
        .flat_map(|y| {
            (0..w).map(move |x| {
                let spot = if (x, y) == (3, 2) { 30.0 } else { 0.0 };
                let band = if y == 6 { 0.0 } else { 1.0 };
                let g = band * (0.2 + x as f32 / w as f32);
                vec3(g + spot, 0.5 * g, 0.2 * g + 0.1 * y as f32 * band)
            })
        })
        .collect();
    EnvMap {
        width: w,
        height: h,
        texels: Arc::new(texels),
        scale: 1.0,
        to_world: Transform::rotate([1.0, 0.3, -0.2], 50.0),
    }
}

/// ∫ f dω over the sphere by the midpoint rule on an n x 2n grid in
/// (cos θ, φ) about z.
fn sphere_integral(n: usize, f: impl Fn(Vec3) -> f64) -> f64 {
    let (dc, dp) = (2.0 / n as f64, std::f64::consts::PI / n as f64);
    let mut s = 0.0;
    for i in 0..n {
        let c = -1.0 + (i as f64 + 0.5) * dc;
        let r = (1.0 - c * c).sqrt();
        for j in 0..2 * n {
            let p = (j as f64 + 0.5) * dp;
            s += f(vec3((r * p.cos()) as f32, (r * p.sin()) as f32, c as f32));
        }
    }
    s * dc * dp
}

#[test]
fn envmap_pdf_integrates_to_one_and_matches_its_samples() {
    let e = env(sampling_map());
    let total = sphere_integral(1000, |d| e.pdf(d));
    assert!((total - 1.0).abs() < 2e-3, "∫ pdf = {total}");
    let p = chi2_p(
        |rng| Some(e.sample_direction(rng).0),
        |d| e.pdf(d) as f32,
        true,
        7,
    );
    assert!(p > 1e-3, "chi-square p-value {p}");
    // The pdf returned with each sample is the pdf at its direction.
    let mut rng = Rng::new(1, 2, 3);
    for _ in 0..1000 {
        let (d, pdf) = e.sample_direction(&mut rng);
        assert!((d.length() - 1.0).abs() < 1e-5);
        assert!(
            (e.pdf(d) / pdf - 1.0).abs() < 1e-3,
            "{d:?}: {pdf} vs {}",
            e.pdf(d)
        );
    }
}

/// Photons: start outside the bounding sphere, pass within R of its
/// centre, and their mean flux is πR²∫L dω, with ∫L dω by quadrature of
/// the lookup (checked against Mitsuba above).
fn check_photons(e: &Environment, want_integral: [f64; 3]) {
    let (c, r) = (vec3(0.5, -1.0, 2.0), 3.0f32);
    let n = 200_000;
    let mut rng = Rng::new(9, 8, 7);
    let (mut sum, mut sum2) = ([0f64; 3], [0f64; 3]);
    for _ in 0..n {
        let (ray, flux) = e.emit(&mut rng);
        let to_c = c - ray.o;
        assert!(to_c.length() > r * 1.99, "starts inside: {:?}", ray.o);
        let along = to_c.dot(ray.d);
        assert!(along > 0.0 && (to_c - ray.d * along).length() <= r * 1.0001);
        for k in 0..3 {
            let f = [flux.x, flux.y, flux.z][k] as f64;
            sum[k] += f;
            sum2[k] += f * f;
        }
    }
    let area = std::f64::consts::PI * (r as f64).powi(2);
    for k in 0..3 {
        let mean = sum[k] / n as f64;
        let se = ((sum2[k] / n as f64 - mean * mean) / n as f64).sqrt();
        let want = area * want_integral[k];
        assert!(
            (mean - want).abs() < 4.0 * se + 1e-4 * want,
            "channel {k}: mean flux {mean} ± {se} vs {want}"
        );
        let p = [e.power().x, e.power().y, e.power().z][k] as f64;
        assert!((p / want - 1.0).abs() < 0.05, "power {p} vs {want}");
    }
}

#[test]
fn envmap_photons_carry_its_power() {
    let e = env(sampling_map());
    let integral = [0, 1, 2].map(|k| {
        sphere_integral(1500, |d| {
            let l = e.eval(d);
            [l.x, l.y, l.z][k] as f64
        })
    });
    check_photons(&e, integral);
    // No photon's flux exceeds the bound the fixed-point unit is set by.
    let mut rng = Rng::new(3, 3, 3);
    for _ in 0..100_000 {
        assert!(e.emit(&mut rng).1.max_elem() <= e.max_weight() * 1.0001);
    }
}

#[test]
fn constant_photons_carry_its_power() {
    let l = vec3(0.5, 1.0, 2.0);
    let e = Environment::new(&Light::Constant { radiance: l }, vec3(0.5, -1.0, 2.0), 3.0).unwrap();
    assert_eq!(e.eval(vec3(0.0, 0.6, 0.8)), l);
    let four_pi = 4.0 * std::f64::consts::PI;
    check_photons(&e, [0.5 * four_pi, four_pi, 2.0 * four_pi]);
}
