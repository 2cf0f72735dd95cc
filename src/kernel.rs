//! The density-estimation kernels a backend may be asked to use (paper Eq. 1;
//! Sec. 5 and Fig. 8 show that any kernel with unit integral works with the
//! memoryless schedule). The driver only names the kernel and passes it on.

use std::fmt;
use std::str::FromStr;

/// A radially symmetric kernel `k_r` with unit integral over its support.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kernel {
    /// Constant `1/(π r²)` inside the radius.
    Box,
    /// Gaussian with standard deviation equal to the radius, truncated and
    /// renormalised (Fig. 8).
    Gaussian,
    /// `∝ 1 − (d/r)²` inside the radius.
    Epanechnikov,
    /// `∝ (1 − (d/r)²)²` inside the radius.
    Biweight,
}

impl Kernel {
    pub const ALL: [Kernel; 4] = [
        Kernel::Box,
        Kernel::Gaussian,
        Kernel::Epanechnikov,
        Kernel::Biweight,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Kernel::Box => "box",
            Kernel::Gaussian => "gaussian",
            Kernel::Epanechnikov => "epanechnikov",
            Kernel::Biweight => "biweight",
        }
    }
}

/// The Gaussian is truncated at this many standard deviations.
pub const GAUSSIAN_TRUNCATION: f64 = 3.0;

impl Kernel {
    /// Support radius in units of the gather radius r: 1 for the compact
    /// kernels, `GAUSSIAN_TRUNCATION` for the Gaussian (σ = r).
    pub fn support(self) -> f64 {
        match self {
            Kernel::Gaussian => GAUSSIAN_TRUNCATION,
            _ => 1.0,
        }
    }

    /// The 2D kernel `k_r` at squared distance `d2` for radius `r` (Eq. 1),
    /// normalised to unit integral over the plane. Zero outside the support.
    pub fn eval2(self, d2: f64, r: f64) -> f64 {
        let u2 = d2 / (r * r);
        let inv_area = 1.0 / (std::f64::consts::PI * r * r);
        match self {
            Kernel::Box => {
                if u2 < 1.0 {
                    inv_area
                } else {
                    0.0
                }
            }
            // ∫ (1 − u²) dA = π r²/2; ∫ (1 − u²)² dA = π r²/3.
            Kernel::Epanechnikov => {
                if u2 < 1.0 {
                    2.0 * inv_area * (1.0 - u2)
                } else {
                    0.0
                }
            }
            Kernel::Biweight => {
                if u2 < 1.0 {
                    3.0 * inv_area * (1.0 - u2) * (1.0 - u2)
                } else {
                    0.0
                }
            }
            // exp(−u²/2) integrates to 2π r² (1 − exp(−T²/2)) within T σ.
            Kernel::Gaussian => {
                let t2 = GAUSSIAN_TRUNCATION * GAUSSIAN_TRUNCATION;
                if u2 < t2 {
                    (-0.5 * u2).exp() * 0.5 * inv_area / (1.0 - (-0.5 * t2).exp())
                } else {
                    0.0
                }
            }
        }
    }

    /// The share of the kernel's mass within `u` supports of its centre
    /// (`u` in [0, 1]): `2π ∫_0^{u s} k_r(ρ) ρ dρ` for support `s`, which
    /// does not depend on r. 0 at the centre, 1 at the support.
    pub fn mass_within(self, u: f64) -> f64 {
        let u2 = u.clamp(0.0, 1.0).powi(2);
        match self {
            Kernel::Box => u2,
            Kernel::Epanechnikov => 2.0 * u2 - u2 * u2,
            Kernel::Biweight => 1.0 - (1.0 - u2).powi(3),
            Kernel::Gaussian => {
                let t2 = GAUSSIAN_TRUNCATION * GAUSSIAN_TRUNCATION;
                (1.0 - (-0.5 * t2 * u2).exp()) / (1.0 - (-0.5 * t2).exp())
            }
        }
    }

    /// The largest value of `eval2` for radius `r` (at the centre).
    pub fn peak2(self, r: f64) -> f64 {
        self.eval2(0.0, r)
    }

    /// The 3D kernel for volume photons (Sec. 4.2: the same profile as
    /// `eval2`, normalised to unit integral over space) at squared distance
    /// `d2` for radius `r`. Zero outside the support.
    pub fn eval3(self, d2: f64, r: f64) -> f64 {
        let u2 = d2 / (r * r);
        let t2 = self.support() * self.support();
        if u2 >= t2 {
            return 0.0;
        }
        let profile = match self {
            Kernel::Box => 1.0,
            Kernel::Epanechnikov => 1.0 - u2,
            Kernel::Biweight => (1.0 - u2) * (1.0 - u2),
            Kernel::Gaussian => (-0.5 * u2).exp(),
        };
        profile / (self.profile_volume() * r * r * r)
    }

    /// The share of the 3-D kernel's mass within `u` supports of its
    /// centre (`u` in [0, 1]): `4π ∫_0^{u s} k³_r(ρ) ρ² dρ` for support `s`,
    /// which does not depend on r. 0 at the centre, 1 at the support.
    pub fn mass_within3(self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        let (u3, u5) = (u.powi(3), u.powi(5));
        match self {
            Kernel::Box => u3,
            Kernel::Epanechnikov => (5.0 * u3 - 3.0 * u5) / 2.0,
            Kernel::Biweight => (35.0 * u3 - 42.0 * u5 + 15.0 * u.powi(7)) / 8.0,
            Kernel::Gaussian => {
                let g = |x: f64| {
                    (std::f64::consts::PI / 2.0).sqrt() * erf(x / 2f64.sqrt())
                        - x * (-0.5 * x * x).exp()
                };
                g(GAUSSIAN_TRUNCATION * u) / g(GAUSSIAN_TRUNCATION)
            }
        }
    }

    /// The largest value of `eval3` for radius `r` (at the centre).
    pub fn peak3(self, r: f64) -> f64 {
        self.eval3(0.0, r)
    }

    /// `∫ profile(|u|²) d³u` over the support, for unit radius.
    fn profile_volume(self) -> f64 {
        use std::f64::consts::PI;
        match self {
            Kernel::Box => 4.0 / 3.0 * PI,
            // 4π ∫_0^1 (1 − u²) u² du = 4π · 2/15.
            Kernel::Epanechnikov => 8.0 / 15.0 * PI,
            // 4π ∫_0^1 (1 − u²)² u² du = 4π · 8/105.
            Kernel::Biweight => 32.0 / 105.0 * PI,
            // 4π ∫_0^T e^{−u²/2} u² du = 4π (√(π/2) erf(T/√2) − T e^{−T²/2}).
            Kernel::Gaussian => {
                let t = GAUSSIAN_TRUNCATION;
                4.0 * PI * ((PI / 2.0).sqrt() * erf(t / 2f64.sqrt()) - t * (-0.5 * t * t).exp())
            }
        }
    }
}

/// The error function by its Maclaurin series (accurate to rounding for
/// the small arguments `profile_volume` needs, |x| < 3).
fn erf(x: f64) -> f64 {
    let (mut term, mut sum) = (x, x);
    for n in 1..60 {
        term *= -x * x / n as f64;
        sum += term / (2 * n + 1) as f64;
    }
    sum * 2.0 / std::f64::consts::PI.sqrt()
}

impl fmt::Display for Kernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Kernel {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Kernel::ALL
            .into_iter()
            .find(|k| k.name() == s || (s == "gauss" && *k == Kernel::Gaussian))
            .ok_or_else(|| {
                format!("unknown kernel '{s}' (choose box, gaussian, epanechnikov or biweight)")
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_volume_kernels_integrate_to_one() {
        // 4π ∫ k(ρ) ρ² dρ by the midpoint rule, for two radii.
        for k in Kernel::ALL {
            for r in [0.3, 2.0] {
                let (s, n) = (k.support() * r, 20_000);
                let h = s / n as f64;
                let total: f64 = (0..n)
                    .map(|i| {
                        let rho = (i as f64 + 0.5) * h;
                        4.0 * std::f64::consts::PI * k.eval3(rho * rho, r) * rho * rho * h
                    })
                    .sum();
                assert!((total - 1.0).abs() < 1e-6, "{k}: {total}");
                assert_eq!(k.eval3(s * s * 1.0001, r), 0.0);
            }
        }
        assert!((erf(1.0) - 0.842_700_792_949_714_9).abs() < 1e-15);
        // The cumulative 3-D mass is the integral of eval3 up to u supports.
        for k in Kernel::ALL {
            let (r, n) = (0.5, 20_000);
            for u in [0.0, 0.3, 0.7, 1.0] {
                let h = u * k.support() * r / n as f64;
                let mass: f64 = (0..n)
                    .map(|i| {
                        let rho = (i as f64 + 0.5) * h;
                        4.0 * std::f64::consts::PI * k.eval3(rho * rho, r) * rho * rho * h
                    })
                    .sum();
                assert!((mass - k.mass_within3(u)).abs() < 1e-6, "{k} at {u}");
            }
        }
    }

    #[test]
    fn mass_within_is_the_integral_of_the_kernel() {
        for k in Kernel::ALL {
            let r = 0.7;
            let s = k.support() * r;
            for u in [0.0, 0.1, 0.35, 0.5, 0.8, 1.0] {
                let n = 100_000;
                let h = u * s / n as f64;
                let mass: f64 = (0..n)
                    .map(|i| {
                        let rho = (i as f64 + 0.5) * h;
                        k.eval2(rho * rho, r) * 2.0 * std::f64::consts::PI * rho * h
                    })
                    .sum();
                let got = k.mass_within(u);
                assert!((got - mass).abs() < 1e-6, "{k} u={u}: {got} vs {mass}");
            }
        }
    }

    #[test]
    fn every_kernel_integrates_to_one_over_its_support() {
        for k in Kernel::ALL {
            for r in [0.01, 1.0, 7.5] {
                // Midpoint rule in polar coordinates: ∫ k(ρ) 2πρ dρ.
                let n = 200_000;
                let rmax = k.support() * r;
                let h = rmax / n as f64;
                let total: f64 = (0..n)
                    .map(|i| {
                        let rho = (i as f64 + 0.5) * h;
                        k.eval2(rho * rho, r) * 2.0 * std::f64::consts::PI * rho * h
                    })
                    .sum();
                assert!((total - 1.0).abs() < 1e-6, "{k} r={r}: {total}");
                assert_eq!(k.eval2((rmax * 1.0001).powi(2), r), 0.0);
            }
        }
    }
}
