//! The constant-memory average of Eq. 7: per pixel and channel a running
//! `f64` sum and a Welford sum of squared deviations, whatever the number of
//! iterations. Also the binary accumulator file (`.ppmacc`) used by
//! checkpoints and by `--partial`/`merge`, which keeps the sums bit-exact.
//!
//! File layout (little-endian): magic `PPMACC\0\x01`, `u64` header length,
//! header (UTF-8 JSON owned by the caller), `u64` width, height, count, the
//! `3·w·h` sums, the `3·w·h` squared-deviation sums, and a `u64` checksum of
//! everything before it.

use crate::image::Image;
use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::path::Path;

const MAGIC: &[u8; 8] = b"PPMACC\0\x01";

/// Running per-pixel statistics over accepted iterations.
#[derive(Clone, Debug, PartialEq)]
pub struct Accumulator {
    pub width: usize,
    pub height: usize,
    /// Number of images added.
    pub count: u64,
    sum: Vec<f64>,
    m2: Vec<f64>,
}

impl Accumulator {
    pub fn new(width: usize, height: usize) -> Self {
        let n = width * height * 3;
        Accumulator {
            width,
            height,
            count: 0,
            sum: vec![0.0; n],
            m2: vec![0.0; n],
        }
    }

    /// Adds one iteration's image (same size; the driver checks). Welford's
    /// update of the squared deviations uses the means before and after.
    pub fn add(&mut self, img: &Image) {
        assert_eq!((img.width, img.height), (self.width, self.height));
        let n = self.count as f64;
        if self.count == 0 {
            for (s, &x) in self.sum.iter_mut().zip(&img.data) {
                *s = x as f64;
            }
        } else {
            let (inv_old, inv_new) = (1.0 / n, 1.0 / (n + 1.0));
            for ((s, m), &x) in self.sum.iter_mut().zip(self.m2.iter_mut()).zip(&img.data) {
                let x = x as f64;
                let old_mean = *s * inv_old;
                *s += x;
                *m += (x - old_mean) * (x - *s * inv_new);
            }
        }
        self.count += 1;
    }

    /// Combines the statistics of disjoint sets of iterations (Chan, Golub &
    /// LeVeque's pairwise update for the squared deviations).
    pub fn merge(&mut self, other: &Accumulator) {
        assert_eq!((other.width, other.height), (self.width, self.height));
        if other.count == 0 {
            return;
        }
        if self.count == 0 {
            *self = other.clone();
            return;
        }
        let (na, nb) = (self.count as f64, other.count as f64);
        let w = na * nb / (na + nb);
        for j in 0..self.sum.len() {
            let delta = other.sum[j] / nb - self.sum[j] / na;
            self.m2[j] += other.m2[j] + delta * delta * w;
            self.sum[j] += other.sum[j];
        }
        self.count += other.count;
    }

    /// The running sums, 3 per pixel, row-major.
    /// Whether every sum and squared deviation is a finite number (a file
    /// with a valid checksum may still have been crafted).
    pub fn is_finite(&self) -> bool {
        self.sum.iter().chain(&self.m2).all(|v| v.is_finite())
    }

    pub fn sums(&self) -> &[f64] {
        &self.sum
    }

    /// The average image `c̄_N` (Eq. 7), rounded to `f32`.
    pub fn mean(&self) -> Image {
        let inv = if self.count > 0 {
            1.0 / self.count as f64
        } else {
            0.0
        };
        Image {
            width: self.width,
            height: self.height,
            data: self.sum.iter().map(|s| (s * inv) as f32).collect(),
        }
    }

    /// Per-pixel standard error of the mean, `sqrt(s² / N)` with the sample
    /// variance `s²` across iterations: a noise estimate of the average
    /// (zero until two iterations are in).
    pub fn std_error(&self) -> Image {
        let n = self.count as f64;
        let f = if self.count > 1 {
            1.0 / ((n - 1.0) * n)
        } else {
            0.0
        };
        Image {
            width: self.width,
            height: self.height,
            data: self
                .m2
                .iter()
                .map(|m| (m.max(0.0) * f).sqrt() as f32)
                .collect(),
        }
    }

    /// Root-mean-square of the per-pixel standard errors (one number for
    /// progress reports).
    pub fn rms_std_error(&self) -> f64 {
        if self.count < 2 || self.m2.is_empty() {
            return 0.0;
        }
        let n = self.count as f64;
        (self.m2.iter().map(|m| m.max(0.0)).sum::<f64>() / ((n - 1.0) * n * self.m2.len() as f64))
            .sqrt()
    }

    /// The per-pixel relative standard error of the mean: the RMS, over the
    /// pixels whose luminance (Rec. 709) is at least `lit_fraction` of the
    /// mean luminance, of |standard error| / |mean| (RGB vectors). `None`
    /// until two images are in (no spread) or when no pixel is lit.
    pub fn relative_noise(&self, lit_fraction: f64) -> Option<RelativeNoise> {
        let (variance, lit) = self.relative_variance(&self.mean(), lit_fraction)?;
        Some(RelativeNoise {
            relative: (variance / self.count as f64).sqrt(),
            lit,
            pixels: self.width * self.height,
        })
    }

    /// The spread of one image about the mean, relative to `mean` (an
    /// image of the same size): the mean, over the pixels whose luminance
    /// (Rec. 709) in `mean` is at least `lit_fraction` of its mean
    /// luminance, of |s|² / |mean|² (RGB vectors; s² the per-pixel sample
    /// variance across the images), and the number of those pixels. `None`
    /// until two images are in, for another size, or when no pixel is lit.
    ///
    /// With this accumulator's own mean, few images make it biased high
    /// (the noisy mean is in the denominator, and noisy bright pixels pass
    /// the threshold); a mean from more images of the same expectation
    /// (`--photons auto`'s pooled pilot cells) lessens both.
    pub fn relative_variance(&self, mean: &Image, lit_fraction: f64) -> Option<(f64, usize)> {
        if self.count < 2 || (mean.width, mean.height) != (self.width, self.height) {
            return None;
        }
        let luminance =
            |p: &[f32]| 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64;
        let lum: Vec<f64> = mean.data.chunks_exact(3).map(luminance).collect();
        let threshold = lit_fraction * lum.iter().sum::<f64>() / lum.len().max(1) as f64;
        let inv = 1.0 / (self.count - 1) as f64;
        let (mut sum, mut lit) = (0.0, 0);
        for ((m, m2), &l) in mean
            .data
            .chunks_exact(3)
            .zip(self.m2.chunks_exact(3))
            .zip(&lum)
        {
            if l >= threshold && l > 0.0 {
                let spread: f64 = m2.iter().map(|v| v.max(0.0) * inv).sum();
                sum += spread / m.iter().map(|&x| (x as f64).powi(2)).sum::<f64>();
                lit += 1;
            }
        }
        (lit > 0).then(|| (sum / lit as f64, lit))
    }

    /// Writes the accumulator with a caller-owned header to `w`.
    pub fn write_to(&self, header: &[u8], w: &mut impl Write) -> io::Result<()> {
        let mut w = Checksummed::new(w);
        w.put(MAGIC)?;
        w.put(&(header.len() as u64).to_le_bytes())?;
        w.put(header)?;
        for v in [self.width as u64, self.height as u64, self.count] {
            w.put(&v.to_le_bytes())?;
        }
        let mut buf = Vec::with_capacity(8 * 4096);
        for chunk in self.sum.chunks(4096).chain(self.m2.chunks(4096)) {
            buf.clear();
            chunk
                .iter()
                .for_each(|v| buf.extend_from_slice(&v.to_le_bytes()));
            w.put(&buf)?;
        }
        let sum = w.hash;
        w.inner.write_all(&sum.to_le_bytes())
    }

    /// Saves atomically to `path`.
    pub fn save(&self, path: &Path, header: &[u8]) -> io::Result<()> {
        crate::fsutil::write_atomic(path, |tmp| {
            let mut f = BufWriter::new(File::create(tmp)?);
            self.write_to(header, &mut f)?;
            f.flush()
        })
    }

    /// Loads an accumulator file, returning it with its header. Truncated or
    /// corrupt files are refused, and every size the file states is checked
    /// against the file's length before anything is allocated.
    pub fn load(path: &Path) -> Result<(Accumulator, Vec<u8>), String> {
        let file = File::open(path).map_err(|e| format!("cannot open {}: {e}", path.display()))?;
        let length = file
            .metadata()
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?
            .len();
        let bad = |why: &str| {
            format!(
                "{} is not a valid ppm-drive accumulator file ({why})",
                path.display()
            )
        };
        let mut r = ChecksummedReader {
            inner: BufReader::new(file),
            hash: FNV_OFFSET,
        };
        let mut magic = [0u8; 8];
        r.get(&mut magic).map_err(|_| bad("too short"))?;
        if &magic != MAGIC {
            return Err(bad("wrong magic number"));
        }
        let hlen = r.u64().map_err(|_| bad("truncated"))?;
        // magic, header length, header, width, height, count, checksum.
        if hlen > 1 << 30 || hlen.saturating_add(8 + 8 + 24 + 8) > length {
            return Err(bad(&format!(
                "its header claims {hlen} bytes, more than the file's {length}"
            )));
        }
        let mut header = vec![0u8; hlen as usize];
        r.get(&mut header).map_err(|_| bad("truncated header"))?;
        let (w, h, count) = (r.u64(), r.u64(), r.u64());
        let (w, h, count) = match (w, h, count) {
            (Ok(w), Ok(h), Ok(c)) => (w, h, c),
            _ => return Err(bad("truncated")),
        };
        // Two f64 sums per pixel and channel follow, then the checksum.
        let want = w
            .checked_mul(h)
            .filter(|&p| p > 0 && p <= crate::image::MAX_PIXELS as u64)
            .and_then(|p| p.checked_mul(2 * 3 * 8))
            .and_then(|d| d.checked_add(8 + 8 + hlen + 24 + 8));
        if want != Some(length) {
            return Err(bad(&format!(
                "it claims a {w}x{h} image, which does not match its length of {length} bytes: truncated or crafted"
            )));
        }
        let (w, h) = (w as usize, h as usize);
        let mut acc = Accumulator::new(w, h);
        acc.count = count;
        let mut buf = vec![0u8; 8 * 4096];
        for target in [&mut acc.sum, &mut acc.m2] {
            for chunk in target.chunks_mut(4096) {
                let bytes = &mut buf[..8 * chunk.len()];
                r.get(bytes).map_err(|_| bad("truncated data"))?;
                for (v, b) in chunk.iter_mut().zip(bytes.chunks_exact(8)) {
                    *v = f64::from_le_bytes(b.try_into().unwrap());
                }
            }
        }
        let expect = r.hash;
        let mut tail = [0u8; 8];
        r.inner
            .read_exact(&mut tail)
            .map_err(|_| bad("missing checksum"))?;
        if u64::from_le_bytes(tail) != expect {
            return Err(bad("checksum mismatch"));
        }
        Ok((acc, header))
    }
}

/// Pixels count in a noise estimate ([`Accumulator::relative_noise`]) when
/// their luminance is at least this fraction of the mean luminance.
pub const LIT_FRACTION: f64 = 0.25;

/// What [`Accumulator::relative_noise`] measures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelativeNoise {
    /// RMS over the lit pixels of |standard error| / |mean|.
    pub relative: f64,
    /// The lit pixels, of all `pixels`.
    pub lit: usize,
    pub pixels: usize,
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

fn fnv(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h = (h ^ b as u64).wrapping_mul(FNV_PRIME);
    }
    h
}

struct Checksummed<'a, W: Write> {
    inner: &'a mut W,
    hash: u64,
}

impl<'a, W: Write> Checksummed<'a, W> {
    fn new(inner: &'a mut W) -> Self {
        Checksummed {
            inner,
            hash: FNV_OFFSET,
        }
    }
    fn put(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.hash = fnv(self.hash, bytes);
        self.inner.write_all(bytes)
    }
}

struct ChecksummedReader<R: Read> {
    inner: R,
    hash: u64,
}

impl<R: Read> ChecksummedReader<R> {
    fn get(&mut self, buf: &mut [u8]) -> io::Result<()> {
        self.inner.read_exact(buf)?;
        self.hash = fnv(self.hash, buf);
        Ok(())
    }
    fn u64(&mut self) -> io::Result<u64> {
        let mut b = [0u8; 8];
        self.get(&mut b)?;
        Ok(u64::from_le_bytes(b))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(seed: u64) -> Image {
        Image::from_fn(5, 3, |x, y| {
            let h = crate::seed::splitmix64(seed ^ (x as u64 * 31 + y as u64));
            let v = (h >> 11) as f32 / (1u64 << 53) as f32;
            [v, 2.0 * v - 0.5, 1e20 * v]
        })
    }

    fn naive(images: &[Image]) -> (Vec<f64>, Vec<f64>) {
        let n = images.len() as f64;
        let k = images[0].data.len();
        let mean: Vec<f64> = (0..k)
            .map(|j| images.iter().map(|i| i.data[j] as f64).sum::<f64>() / n)
            .collect();
        let var = (0..k)
            .map(|j| {
                images
                    .iter()
                    .map(|i| (i.data[j] as f64 - mean[j]).powi(2))
                    .sum::<f64>()
                    / (n - 1.0)
            })
            .collect();
        (mean, var)
    }

    #[test]
    fn welford_matches_two_pass_statistics() {
        let images: Vec<Image> = (0..50).map(img).collect();
        let mut acc = Accumulator::new(5, 3);
        images.iter().for_each(|i| acc.add(i));
        let (mean, var) = naive(&images);
        let got_mean = acc.mean();
        let got_se = acc.std_error();
        for j in 0..mean.len() {
            assert!(((got_mean.data[j] as f64 - mean[j]) / mean[j].abs().max(1e-30)).abs() < 1e-6);
            let se = (var[j] / 50.0).sqrt();
            assert!(
                ((got_se.data[j] as f64 - se) / se.max(1e-30)).abs() < 1e-5,
                "j={j}"
            );
        }
    }

    #[test]
    fn relative_noise_is_the_spread_over_lit_pixels() {
        let mut acc = Accumulator::new(2, 1);
        // Pixel 0 alternates 0.9 / 1.1: sample variance 0.04 / 3, standard
        // error of the mean of 4 sqrt(0.04 / 3) / 2 (the mean is 1); pixel 1
        // is black and not counted.
        for v in [0.9f32, 1.1, 0.9, 1.1] {
            acc.add(&Image {
                width: 2,
                height: 1,
                data: vec![v, v, v, 0.0, 0.0, 0.0],
            });
            assert_eq!(acc.relative_noise(0.25).is_none(), acc.count == 1);
        }
        let n = acc.relative_noise(0.25).unwrap();
        assert_eq!((n.lit, n.pixels), (1, 2));
        let want = (0.04f64 / 3.0).sqrt() / 2.0;
        assert!((n.relative - want).abs() < 1e-6, "{} vs {want}", n.relative);
    }

    #[test]
    fn relative_variance_divides_by_the_given_mean() {
        let mut acc = Accumulator::new(2, 1);
        for v in [0.9f32, 1.1] {
            acc.add(&Image {
                width: 2,
                height: 1,
                data: vec![v, v, v, 0.5, 0.5, 0.5],
            });
        }
        // Pixel 0: sample variance 0.02 per channel over a mean of 2 there;
        // pixel 1 is dark in that mean, so not counted.
        let mean = Image {
            width: 2,
            height: 1,
            data: vec![2.0, 2.0, 2.0, 0.1, 0.1, 0.1],
        };
        let (v, lit) = acc.relative_variance(&mean, 0.25).unwrap();
        assert_eq!(lit, 1);
        assert!((v / (0.02 / 4.0) - 1.0).abs() < 1e-5, "{v}");
        let other = Image::new(1, 1);
        assert!(acc.relative_variance(&other, 0.25).is_none());
        let mut one = Accumulator::new(2, 1);
        one.add(&mean);
        assert!(one.relative_variance(&mean, 0.25).is_none());
    }

    /// Why `--photons auto`'s pilot divides by the mean of all its cells:
    /// with two images a cell's own mean overstates the relative variance
    /// (here by about 6 %, 1.5 % with the mean of eight such cells; real
    /// images add the lit threshold's pick of noisy bright pixels).
    #[test]
    fn a_pooled_mean_removes_most_of_the_few_image_bias() {
        let (w, h) = (200, 200);
        let mut state = 7u64;
        let mut uniform = || {
            state = crate::seed::splitmix64(state);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        // Pixel values 1 + uniform noise of variance 0.09 (grey).
        let half_width = 0.3 * 3f64.sqrt();
        let cells: Vec<Accumulator> = (0..8)
            .map(|_| {
                let mut acc = Accumulator::new(w, h);
                for _ in 0..2 {
                    let data = (0..w * h)
                        .flat_map(|_| [(1.0 + half_width * (2.0 * uniform() - 1.0)) as f32; 3])
                        .collect();
                    acc.add(&Image {
                        width: w,
                        height: h,
                        data,
                    });
                }
                acc
            })
            .collect();
        let mut pooled = cells[0].clone();
        cells[1..].iter().for_each(|c| pooled.merge(c));
        let mean = pooled.mean();
        let own = |c: &Accumulator| c.relative_variance(&c.mean(), 0.25).unwrap().0;
        let shared = |c: &Accumulator| c.relative_variance(&mean, 0.25).unwrap().0;
        let avg = |f: &dyn Fn(&Accumulator) -> f64| cells.iter().map(f).sum::<f64>() / 8.0 / 0.09;
        let (own, shared) = (avg(&own), avg(&shared));
        assert!(own > 1.04, "own mean: {own} (pooled {shared})");
        assert!(
            (shared - 1.0).abs() < 0.025,
            "pooled mean: {shared} (own {own})"
        );
    }

    #[test]
    fn merge_equals_sequential() {
        let images: Vec<Image> = (0..30).map(img).collect();
        let mut all = Accumulator::new(5, 3);
        images.iter().for_each(|i| all.add(i));
        let (mut a, mut b) = (Accumulator::new(5, 3), Accumulator::new(5, 3));
        images[..11].iter().for_each(|i| a.add(i));
        images[11..].iter().for_each(|i| b.add(i));
        a.merge(&b);
        assert_eq!(a.count, 30);
        for j in 0..all.sum.len() {
            assert!(((a.sum[j] - all.sum[j]) / all.sum[j]).abs() < 1e-14);
            assert!(((a.m2[j] - all.m2[j]) / all.m2[j]).abs() < 1e-10);
        }
    }

    #[test]
    fn file_round_trip_is_exact_and_detects_corruption() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.ppmacc");
        let mut acc = Accumulator::new(5, 3);
        (0..4).for_each(|s| acc.add(&img(s)));
        acc.save(&p, b"{\"hello\":1}").unwrap();
        let (back, header) = Accumulator::load(&p).unwrap();
        assert_eq!(back, acc);
        assert_eq!(header, b"{\"hello\":1}");
        let mut bytes = std::fs::read(&p).unwrap();
        let mid = bytes.len() / 2;
        bytes[mid] ^= 1;
        std::fs::write(&p, &bytes).unwrap();
        assert!(Accumulator::load(&p).unwrap_err().contains("checksum"));
        std::fs::write(&p, &bytes[..mid]).unwrap();
        assert!(Accumulator::load(&p).unwrap_err().contains("truncated"));
    }

    /// A small file whose header claims a huge image or a huge header is
    /// refused from its length, before anything is allocated.
    #[test]
    fn crafted_sizes_are_refused_before_allocating() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.ppmacc");
        let acc = Accumulator::new(2, 2);
        acc.save(&p, b"{}").unwrap();
        let good = std::fs::read(&p).unwrap();
        // Width sits after the magic (8), the header length (8) and the header (2).
        let mut huge = good.clone();
        huge[18..26].copy_from_slice(&(1u64 << 31).to_le_bytes());
        std::fs::write(&p, &huge).unwrap();
        let e = Accumulator::load(&p).unwrap_err();
        assert!(e.contains("claims a 2147483648x2 image"), "{e}");
        let mut header = good.clone();
        header[8..16].copy_from_slice(&(1u64 << 29).to_le_bytes());
        std::fs::write(&p, &header).unwrap();
        let e = Accumulator::load(&p).unwrap_err();
        assert!(e.contains("header claims 536870912 bytes"), "{e}");
    }
}
