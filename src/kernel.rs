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
