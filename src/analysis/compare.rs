//! `ppm-drive compare A.exr B.exr`: how far image A is from image B (the
//! reference), per channel and over all three: RMSE, relative MSE, the
//! ratio of the means, and the largest absolute error with its pixel.
//!
//! relative MSE = mean over pixels and channels of (a - b)^2 / (b^2 + 1e-2):
//! the epsilon keeps black reference pixels from dominating (the measure of
//! Rousselle et al., used for denoising and rendering benchmarks).

use crate::image::Image;
use serde::Serialize;

/// The epsilon in the denominator of the relative MSE.
pub const REL_MSE_EPSILON: f64 = 1e-2;

/// Which pixels are compared.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Selection {
    /// x, y, width, height: only this rectangle.
    pub region: Option<(usize, usize, usize, usize)>,
    /// Leave out pixels where the reference has a channel above this (light
    /// sources seen directly, saturated pixels).
    pub mask_above: Option<f64>,
}

/// The measures of one channel, or of all three together.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stats {
    pub rmse: f64,
    pub rel_mse: f64,
    /// mean(A) / mean(B); infinite or NaN when B's mean is 0.
    pub mean_ratio: f64,
    pub max_abs_error: f64,
    /// The pixel (x, y) of the largest absolute error.
    pub max_abs_error_at: [usize; 2],
}

/// What `compare` reports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    #[serde(flatten)]
    pub overall: Stats,
    /// R, G and B.
    pub channels: Channels,
    /// How many pixels were compared.
    pub pixels: usize,
}

/// The measures of each channel.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Channels {
    #[serde(rename = "R")]
    pub r: Stats,
    #[serde(rename = "G")]
    pub g: Stats,
    #[serde(rename = "B")]
    pub b: Stats,
}

/// Running sums of one channel (or of all).
#[derive(Clone, Copy, Default)]
struct Sums {
    n: usize,
    sq: f64,
    rel: f64,
    a: f64,
    b: f64,
    max: f64,
    at: [usize; 2],
}

impl Sums {
    fn add(&mut self, a: f64, b: f64, at: [usize; 2]) {
        let d = a - b;
        self.n += 1;
        self.sq += d * d;
        self.rel += d * d / (b * b + REL_MSE_EPSILON);
        self.a += a;
        self.b += b;
        if d.abs() > self.max || self.n == 1 {
            self.max = d.abs();
            self.at = at;
        }
    }

    fn stats(&self) -> Stats {
        let n = self.n.max(1) as f64;
        Stats {
            rmse: (self.sq / n).sqrt(),
            rel_mse: self.rel / n,
            mean_ratio: self.a / self.b,
            max_abs_error: self.max,
            max_abs_error_at: self.at,
        }
    }
}

/// Compares `a` with the reference `b` over the selected pixels.
pub fn compare(a: &Image, b: &Image, sel: &Selection) -> Result<Comparison, String> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(format!(
            "the images differ in size: {}x{} and {}x{}",
            a.width, a.height, b.width, b.height
        ));
    }
    let (x0, y0, w, h) = sel.region.unwrap_or((0, 0, a.width, a.height));
    if w == 0 || h == 0 || x0 + w > a.width || y0 + h > a.height {
        return Err(format!(
            "--region {x0},{y0},{w},{h} is not inside the {}x{} image (x,y,width,height, from the top left)",
            a.width, a.height
        ));
    }
    let (mut all, mut ch) = (Sums::default(), [Sums::default(); 3]);
    for y in y0..y0 + h {
        for x in x0..x0 + w {
            let (pa, pb) = (a.pixel(x, y), b.pixel(x, y));
            if sel
                .mask_above
                .is_some_and(|v| pb.iter().any(|&c| c as f64 > v))
            {
                continue;
            }
            for c in 0..3 {
                let (va, vb) = (pa[c] as f64, pb[c] as f64);
                all.add(va, vb, [x, y]);
                ch[c].add(va, vb, [x, y]);
            }
        }
    }
    if all.n == 0 {
        return Err(format!(
            "--mask-above {} leaves no pixel to compare",
            sel.mask_above.unwrap_or(0.0)
        ));
    }
    Ok(Comparison {
        overall: all.stats(),
        channels: Channels {
            r: ch[0].stats(),
            g: ch[1].stats(),
            b: ch[2].stats(),
        },
        pixels: all.n / 3,
    })
}

impl Comparison {
    /// The text `compare` prints: one row per channel and one for all.
    pub fn text(&self) -> String {
        let mut out = format!(
            "{:<8} {:>12} {:>12} {:>11} {:>13}  {}\n",
            "channel", "rmse", "rel_mse", "mean_ratio", "max_abs_error", "at (x, y)"
        );
        let c = &self.channels;
        for (name, s) in [
            ("R", &c.r),
            ("G", &c.g),
            ("B", &c.b),
            ("all", &self.overall),
        ] {
            out += &format!(
                "{:<8} {:>12.6e} {:>12.6e} {:>11.6} {:>13.6e}  ({}, {})\n",
                name,
                s.rmse,
                s.rel_mse,
                s.mean_ratio,
                s.max_abs_error,
                s.max_abs_error_at[0],
                s.max_abs_error_at[1]
            );
        }
        out + &format!("{} pixels compared\n", self.pixels)
    }

    pub fn json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a comparison serialises") + "\n"
    }
}

/// The RMSE and relative MSE of an average held as sums (`sums / count`)
/// against a reference, without making the average image: what `bench`
/// measures after every iteration. `mask_above`: leave out the pixels where
/// the reference has a channel above it, as `compare --mask-above` does.
pub fn errors_of_sums(
    sums: &[f64],
    count: u64,
    reference: &Image,
    mask_above: Option<f64>,
) -> (f64, f64) {
    let inv = 1.0 / count.max(1) as f64;
    let (mut sq, mut rel, mut n) = (0.0, 0.0, 0usize);
    for (s, r) in sums.chunks_exact(3).zip(reference.data.chunks_exact(3)) {
        if mask_above.is_some_and(|v| r.iter().any(|&c| c as f64 > v)) {
            continue;
        }
        for (&s, &r) in s.iter().zip(r) {
            let (a, b) = (s * inv, r as f64);
            let d = a - b;
            sq += d * d;
            rel += d * d / (b * b + REL_MSE_EPSILON);
        }
        n += 3;
    }
    let n = n.max(1) as f64;
    ((sq / n).sqrt(), rel / n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(w: usize, h: usize, px: &[[f32; 3]]) -> Image {
        Image::from_fn(w, h, |x, y| px[y * w + x])
    }

    #[test]
    fn the_measures_match_hand_computed_values() {
        // A 2x1 image against a reference: errors (1, 0, 0) and (0, 0, -2).
        let b = img(2, 1, &[[1.0, 2.0, 0.0], [0.5, 0.5, 4.0]]);
        let a = img(2, 1, &[[2.0, 2.0, 0.0], [0.5, 0.5, 2.0]]);
        let c = compare(&a, &b, &Selection::default()).unwrap();
        assert!((c.overall.rmse - (5.0f64 / 6.0).sqrt()).abs() < 1e-12);
        let rel = (1.0 / (1.0 + 1e-2) + 4.0 / (16.0 + 1e-2)) / 6.0;
        assert!((c.overall.rel_mse - rel).abs() < 1e-12);
        assert!((c.overall.mean_ratio - 7.0 / 8.0).abs() < 1e-12);
        assert_eq!(c.overall.max_abs_error, 2.0);
        assert_eq!(c.overall.max_abs_error_at, [1, 0]);
        let r = &c.channels.r;
        assert!((r.rmse - (0.5f64).sqrt()).abs() < 1e-12);
        assert!((r.mean_ratio - 2.5 / 1.5).abs() < 1e-12);
        assert_eq!(r.max_abs_error_at, [0, 0]);
        assert_eq!(c.channels.g.rmse, 0.0);
        assert_eq!(c.pixels, 2);
        let json: serde_json::Value = serde_json::from_str(&c.json()).unwrap();
        for k in [
            "rmse",
            "rel_mse",
            "mean_ratio",
            "max_abs_error",
            "max_abs_error_at",
            "channels",
        ] {
            assert!(json.get(k).is_some(), "{k} in {json}");
        }
    }

    #[test]
    fn region_and_mask_select_pixels() {
        let b = img(2, 2, &[[1.0; 3], [9.0; 3], [1.0; 3], [1.0; 3]]);
        let a = img(2, 2, &[[2.0; 3], [0.0; 3], [1.0; 3], [1.0; 3]]);
        let masked = compare(
            &a,
            &b,
            &Selection {
                region: None,
                mask_above: Some(5.0),
            },
        )
        .unwrap();
        assert_eq!(masked.pixels, 3);
        assert_eq!(masked.overall.max_abs_error, 1.0);
        let region = compare(
            &a,
            &b,
            &Selection {
                region: Some((1, 0, 1, 2)),
                mask_above: None,
            },
        )
        .unwrap();
        assert_eq!(region.pixels, 2);
        assert_eq!(region.overall.max_abs_error, 9.0);
        assert_eq!(region.overall.max_abs_error_at, [1, 0]);
        let outside = compare(
            &a,
            &b,
            &Selection {
                region: Some((1, 1, 2, 1)),
                mask_above: None,
            },
        );
        assert!(outside.unwrap_err().contains("not inside the 2x2 image"));
        let none = compare(
            &a,
            &b,
            &Selection {
                region: None,
                mask_above: Some(0.5),
            },
        );
        assert!(none.unwrap_err().contains("leaves no pixel"));
        let small = Image::new(1, 2);
        assert!(
            compare(&small, &b, &Selection::default())
                .unwrap_err()
                .contains("1x2 and 2x2")
        );
    }

    #[test]
    fn errors_of_sums_equal_the_comparison_of_the_average() {
        let b = img(2, 1, &[[1.0, 2.0, 0.0], [0.5, 0.5, 4.0]]);
        let a = img(2, 1, &[[2.0, 2.0, 0.0], [0.5, 0.5, 2.0]]);
        let sums: Vec<f64> = a.data.iter().map(|&v| 4.0 * v as f64).collect();
        let (rmse, rel) = errors_of_sums(&sums, 4, &b, None);
        let c = compare(&a, &b, &Selection::default()).unwrap();
        assert!((rmse - c.overall.rmse).abs() < 1e-12 && (rel - c.overall.rel_mse).abs() < 1e-12);
        let (rmse, rel) = errors_of_sums(&sums, 4, &b, Some(3.0));
        let sel = Selection {
            region: None,
            mask_above: Some(3.0),
        };
        let c = compare(&a, &b, &sel).unwrap();
        assert!((rmse - c.overall.rmse).abs() < 1e-12 && (rel - c.overall.rel_mse).abs() < 1e-12);
    }
}
