//! What the CLI tests share: the fake renderer (tests/fixtures/fake_renderer.py,
//! a tiny Python program that writes OpenEXR files), the values it writes,
//! and a scratch directory to run the binary in.
#![allow(dead_code)]

use ppm_drive::image::read_exr;
use ppm_drive::schedule::{self, Dim};
use ppm_drive::seed::{iteration_seed, splitmix64};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

pub const BIN: &str = env!("CARGO_BIN_EXE_ppm-drive");

pub fn fake() -> String {
    format!(
        "{}/tests/fixtures/fake_renderer.py",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// A command template for the fake renderer with extra flags.
pub fn template(extra: &str) -> String {
    format!(
        "python3 {} --seed {{seed}} --radius {{radius}} --iteration {{iteration}} --photons {{photons}} --output {{output}} {extra}",
        fake()
    )
}

pub struct Dir(pub tempfile::TempDir);

impl Dir {
    pub fn new() -> Dir {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("scene.txt"), "scene").unwrap();
        Dir(d)
    }
    pub fn p(&self, name: &str) -> PathBuf {
        self.0.path().join(name)
    }
    pub fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(self.0.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
    pub fn cmd(&self, args: &[&str]) -> Command {
        let mut c = Command::new(BIN);
        c.current_dir(self.0.path()).args(args).stdin(Stdio::null());
        c
    }
    pub fn run(&self, args: &[&str]) -> Output {
        self.cmd(args).output().unwrap()
    }
    /// `render scene.txt --backend command --command T --radius 0.1 ARGS`.
    pub fn render(&self, extra_template: &str, args: &[&str]) -> Output {
        let t = template(extra_template);
        let mut all = vec![
            "render",
            "scene.txt",
            "--backend",
            "command",
            "--command",
            &t,
            "--radius",
            "0.1",
        ];
        all.extend_from_slice(args);
        self.run(&all)
    }
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The value the fake renderer writes (see its header), computed here.
pub fn fake_value(seed: u64, radius: f64, x: usize, y: usize, c: usize, w: usize, h: usize) -> f64 {
    let u = (splitmix64(seed ^ splitmix64((x + w * (y + h * c)) as u64)) >> 11) as f64
        / (1u64 << 53) as f64;
    0.25 + u + radius * 0.001
}

pub fn expected_mean(n: u64, master: u64, r1: f64, alpha: f64, half: bool) -> Vec<f64> {
    let (w, h) = (16, 12);
    let mut out = vec![0.0; w * h * 3];
    for i in 1..=n {
        let (s, r) = (
            iteration_seed(master, i),
            schedule::radius(r1, i, alpha, Dim::Surface),
        );
        for y in 0..h {
            for x in 0..w {
                for c in 0..3 {
                    let v = fake_value(s, r, x, y, c, w, h);
                    let v = if half {
                        half::f16::from_f64(v).to_f64()
                    } else {
                        v as f32 as f64
                    };
                    out[3 * (y * w + x) + c] += v / n as f64;
                }
            }
        }
    }
    out
}

pub fn assert_image_close(path: &Path, want: &[f64], tol: f64) {
    let img = read_exr(path, None).unwrap();
    assert_eq!((img.width, img.height), (16, 12));
    for (k, (&g, &w)) in img.data.iter().zip(want).enumerate() {
        assert!(((g as f64 - w) / w).abs() < tol, "value {k}: {g} vs {w}");
    }
}
