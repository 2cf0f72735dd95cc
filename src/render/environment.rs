//! The environment at infinity: Mitsuba's `constant` and `envmap`
//! emitters (src/emitters/constant.cpp, src/emitters/envmap.cpp) as the
//! renderer sees them. Eye paths that escape the scene look it up
//! ([`Environment::eval`]); photons leave it towards the scene's bounding
//! sphere ([`Environment::emit`]).
//!
//! **Lookup** (as envmap.cpp's `direction_to_uv` and `eval_spectrum`): a
//! world direction `d` is taken into the emitter's frame by the inverse of
//! `to_world` (a rotation), then u = atan2(x, −z)/2π wrapped into [0, 1),
//! v = acos(y)/π. The radiance is bilinear in (x, y) = (u·w − ½, v·(h − 1))
//! between texel centres: periodic in x (column w − 1 neighbours column 0),
//! clamped in y (row 0 is the +y pole, row h − 1 the −y pole).
//!
//! **Photons.** The map is cut into the w x (h − 1) cells between texel
//! centres. A cell is chosen with probability proportional to the mean
//! luminance of its four corner texels times its solid angle (the
//! luminance x sin θ weighting of Mitsuba's warp, integrated over the
//! cell); a row first, then a column within it (a 2-D [`Distribution`]),
//! then a direction uniformly in solid angle inside the cell: pdf =
//! P(cell)/Ω(cell). The radiance inside a cell is zero only if all four
//! corners are, so every direction with radiance can be sampled and the
//! estimator is unbiased. A photon travels along −d from a point of a disc
//! of the bounding-sphere radius R perpendicular to d, centred 2R out from
//! the sphere's centre along d (outside the sphere), with flux
//! L(d)·πR²/pdf(d): its expectation is the power πR²∫L dω that crosses the
//! sphere's cross-section. `constant` samples d uniformly (pdf 1/4π).

use super::bvh::Ray;
use super::sampling::{Distribution, Rng, concentric_disk, sin_cos_turn, uniform_sphere};
use crate::math::{Vec3, vec3};
use crate::scene::{EnvMap, Light, Rgb};
use std::f32::consts::PI;

/// Mitsuba's `luminance` of linear sRGB (include/mitsuba/core/spectrum.h).
fn luminance(c: Rgb) -> f64 {
    0.212671 * c.x as f64 + 0.715160 * c.y as f64 + 0.072169 * c.z as f64
}

/// The environment of a scene, ready to look up and to emit photons.
pub struct Environment {
    source: Source,
    /// The scene's bounding sphere, which photons are aimed at.
    center: Vec3,
    radius: f32,
    /// ∫ L dω per channel.
    radiance_integral: Rgb,
    /// The largest `L(d)/pdf(d)` per channel over the directions.
    max_ratio: f32,
}

enum Source {
    Constant(Rgb),
    Map(LatLong),
}

/// An `envmap`'s texels (scaled) and its sampling tables.
struct LatLong {
    width: usize,
    height: usize,
    texels: Vec<Rgb>,
    /// `to_world`'s images of the local x, y and z axes (unit).
    axes: [Vec3; 3],
    /// cos θ of each row of texels (θ = π y/(h − 1)).
    cos_theta: Vec<f64>,
    /// The cell rows, by weight, and within each row its cells.
    rows: Distribution,
    cols: Vec<Distribution>,
}

impl LatLong {
    fn new(m: &EnvMap) -> LatLong {
        let (w, h) = (m.width, m.height);
        let texels: Vec<Rgb> = m.texels.iter().map(|t| *t * m.scale).collect();
        let axes = [
            vec3(1.0, 0.0, 0.0),
            vec3(0.0, 1.0, 0.0),
            vec3(0.0, 0.0, 1.0),
        ]
        .map(|a| m.to_world.vector(a).normalize());
        let cos_theta = (0..h)
            .map(|y| (std::f64::consts::PI * y as f64 / (h - 1) as f64).cos())
            .collect();
        let mut map = LatLong {
            width: w,
            height: h,
            texels,
            axes,
            cos_theta,
            rows: Distribution::default(),
            cols: Vec::with_capacity(h - 1),
        };
        let mut row_weights = Vec::with_capacity(h - 1);
        for j in 0..h - 1 {
            let cols = Distribution::new((0..w).map(|i| map.corner_luminance(i, j)));
            row_weights.push(cols.total() * map.cell_solid_angle(j));
            map.cols.push(cols);
        }
        map.rows = Distribution::new(row_weights);
        map
    }

    #[inline]
    fn texel(&self, i: usize, j: usize) -> Rgb {
        self.texels[j * self.width + i]
    }

    /// The four corner texels of cell (i, j).
    fn corners(&self, i: usize, j: usize) -> [Rgb; 4] {
        let i1 = (i + 1) % self.width;
        [
            self.texel(i, j),
            self.texel(i1, j),
            self.texel(i, j + 1),
            self.texel(i1, j + 1),
        ]
    }

    /// The mean luminance of cell (i, j)'s corners.
    fn corner_luminance(&self, i: usize, j: usize) -> f64 {
        self.corners(i, j)
            .iter()
            .map(|&c| luminance(c))
            .sum::<f64>()
            / 4.0
    }

    /// The solid angle of a cell of row j.
    fn cell_solid_angle(&self, j: usize) -> f64 {
        std::f64::consts::TAU / self.width as f64 * (self.cos_theta[j] - self.cos_theta[j + 1])
    }

    /// The direction `d` (world) in the map's (u, v) coordinates.
    #[inline]
    fn uv(&self, d: Vec3) -> (f32, f32) {
        let l = vec3(
            d.dot(self.axes[0]),
            d.dot(self.axes[1]),
            d.dot(self.axes[2]),
        );
        let u = l.x.atan2(-l.z) * (0.5 / PI);
        let v = (l.y / l.length()).clamp(-1.0, 1.0).acos() * (1.0 / PI);
        (u - u.floor(), v)
    }

    /// Bilinear lookup between texel centres at (u, v).
    fn lookup(&self, (u, v): (f32, f32)) -> Rgb {
        let (w, h) = (self.width, self.height);
        let x = u * w as f32 - 0.5;
        let x0 = x.floor();
        let fx = x - x0;
        let i0 = (x0 as i64).rem_euclid(w as i64) as usize;
        let i1 = (i0 + 1) % w;
        let y = (v * (h - 1) as f32).clamp(0.0, (h - 1) as f32);
        let y0 = y.floor().min((h - 2) as f32);
        let fy = y - y0;
        let j = y0 as usize;
        let top = self.texel(i0, j) * (1.0 - fx) + self.texel(i1, j) * fx;
        let bottom = self.texel(i0, j + 1) * (1.0 - fx) + self.texel(i1, j + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// The cell holding (u, v).
    fn cell(&self, (u, v): (f32, f32)) -> (usize, usize) {
        let i = ((u * self.width as f32 - 0.5).floor() as i64).rem_euclid(self.width as i64);
        let j = ((v * (self.height - 1) as f32).floor().max(0.0) as usize).min(self.height - 2);
        (i as usize, j)
    }

    fn cell_pdf(&self, i: usize, j: usize) -> f64 {
        self.rows.pdf(j) * self.cols[j].pdf(i) / self.cell_solid_angle(j)
    }

    /// A direction (world) and its solid-angle pdf.
    fn sample(&self, rng: &mut Rng) -> (Vec3, f64) {
        let (j, _) = self.rows.sample(rng.f32());
        let (i, _) = self.cols[j].sample(rng.f32());
        let (r1, r2) = rng.f32x2();
        let u = (i as f32 + 0.5 + r1) / self.width as f32;
        let (c0, c1) = (self.cos_theta[j], self.cos_theta[j + 1]);
        let cos = (c0 - r2 as f64 * (c0 - c1)) as f32;
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let (sp, cp) = sin_cos_turn(u);
        // Mitsuba's uv_to_direction: (sin φ sin θ, cos θ, −cos φ sin θ).
        let l = vec3(sp * sin, cos, -cp * sin);
        let d = self.axes[0] * l.x + self.axes[1] * l.y + self.axes[2] * l.z;
        (d, self.cell_pdf(i, j))
    }

    /// ∫ L dω, by the cells' corner means (it weights the lights, so an
    /// estimate serves; the photons' flux is exact).
    fn integral(&self) -> Rgb {
        let mut s = [0f64; 3];
        for j in 0..self.height - 1 {
            let omega = self.cell_solid_angle(j);
            for i in 0..self.width {
                let c = self.corners(i, j);
                let m = (c[0] + c[1] + c[2] + c[3]) * 0.25;
                s[0] += m.x as f64 * omega;
                s[1] += m.y as f64 * omega;
                s[2] += m.z as f64 * omega;
            }
        }
        vec3(s[0] as f32, s[1] as f32, s[2] as f32)
    }

    /// The largest L/pdf: in a cell, L is at most its largest corner
    /// channel and the pdf is constant.
    fn max_ratio(&self) -> f32 {
        let mut best = 0f64;
        for j in 0..self.height - 1 {
            for i in 0..self.width {
                let pdf = self.cell_pdf(i, j);
                if pdf > 0.0 {
                    let c = self.corners(i, j);
                    let m = c.iter().fold(0f32, |m, t| m.max(t.max_elem()));
                    best = best.max(m as f64 / pdf);
                }
            }
        }
        best as f32
    }
}

impl Environment {
    /// The environment of `light` if it is one, around the bounding sphere
    /// (`center`, `radius`).
    pub fn new(light: &Light, center: Vec3, radius: f32) -> Option<Environment> {
        let source = match light {
            Light::Constant { radiance } => Source::Constant(*radiance),
            Light::EnvMap(m) => Source::Map(LatLong::new(m)),
            _ => return None,
        };
        let (radiance_integral, max_ratio) = match &source {
            Source::Constant(l) => (*l * (4.0 * PI), l.max_elem() * 4.0 * PI),
            Source::Map(m) => (m.integral(), m.max_ratio()),
        };
        Some(Environment {
            source,
            center,
            radius,
            radiance_integral,
            max_ratio,
        })
    }

    /// The radiance arriving along −`d` from direction `d` (world, unit):
    /// what an escaping ray of direction `d` sees.
    #[inline]
    pub fn eval(&self, d: Vec3) -> Rgb {
        match &self.source {
            Source::Constant(l) => *l,
            Source::Map(m) => m.lookup(m.uv(d)),
        }
    }

    /// The solid-angle density of [`Self::sample_direction`] at `d`.
    pub fn pdf(&self, d: Vec3) -> f64 {
        match &self.source {
            Source::Constant(_) => 1.0 / (4.0 * std::f64::consts::PI),
            Source::Map(m) => {
                let (i, j) = m.cell(m.uv(d));
                m.cell_pdf(i, j)
            }
        }
    }

    /// A direction towards the environment and its solid-angle pdf.
    pub fn sample_direction(&self, rng: &mut Rng) -> (Vec3, f64) {
        match &self.source {
            Source::Constant(_) => (
                uniform_sphere(rng.f32x2()),
                1.0 / (4.0 * std::f64::consts::PI),
            ),
            Source::Map(m) => m.sample(rng),
        }
    }

    /// The power entering the bounding sphere, πR²∫L dω (W per channel).
    pub fn power(&self) -> Rgb {
        self.radiance_integral * (PI * self.radius * self.radius)
    }

    /// The largest flux [`Self::emit`] returns (per channel).
    pub fn max_weight(&self) -> f32 {
        self.max_ratio * PI * self.radius * self.radius
    }

    /// A photon: a ray towards the scene and its flux, whose expectation is
    /// [`Self::power`].
    pub fn emit(&self, rng: &mut Rng) -> (Ray, Rgb) {
        let (d, pdf) = self.sample_direction(rng);
        let l = self.eval(d);
        let r = self.radius;
        let (s, t) = d.basis();
        let (a, b) = concentric_disk(rng.f32x2());
        let o = self.center + d * (2.0 * r) + s * (a * r) + t * (b * r);
        let flux = if pdf > 0.0 {
            l * ((PI * r * r) as f64 / pdf) as f32
        } else {
            Vec3::ZERO
        };
        (Ray { o, d: -d }, flux)
    }
}

#[cfg(test)]
#[path = "environment_tests.rs"]
mod tests;
