//! The built-in BVH's side of `scripts/embree-probe/run.sh`: for each
//! `NAME=SCENE` of `EMBREE_SCENES`, writes the scene's primitives and 2^20
//! probe rays (random origins in its bounding sphere, random directions),
//! each with the BVH's nearest hit, to `EMBREE_OUT/NAME.prims` and
//! `NAME.rays` ([`common::probe_rays`]), and prints the BVH's nearest hits per second on one thread
//! (best of 5 passes). Without `EMBREE_SCENES` it says so and does nothing.

use ppm_drive::backend::builtin::BuiltinBackend;
use ppm_drive::render::bvh::Prim;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::Instant;

mod common;

fn main() -> std::io::Result<()> {
    let (Ok(scenes), Ok(out)) = (std::env::var("EMBREE_SCENES"), std::env::var("EMBREE_OUT"))
    else {
        println!(
            "embree_dump: nothing to do (scripts/embree-probe/run.sh sets EMBREE_SCENES and EMBREE_OUT)"
        );
        return Ok(());
    };
    for spec in scenes.split(',') {
        let (name, scene) = spec.split_once('=').expect("EMBREE_SCENES: NAME=SCENE,...");
        let backend = BuiltinBackend::load(Path::new(scene), &[], Some((128, 128))).unwrap();
        let world = backend.world();
        let file = |ext: &str| std::fs::File::create(Path::new(&out).join(format!("{name}.{ext}")));
        let mut prims = BufWriter::new(file("prims")?);
        let mut record = |kind: u8, v: [f32; 4]| -> std::io::Result<()> {
            prims.write_all(&[kind])?;
            v.iter().try_for_each(|c| prims.write_all(&c.to_le_bytes()))
        };
        for p in &world.bvh.prims {
            match *p {
                Prim::Triangle { p0, e1, e2, .. } => {
                    for v in [p0, p0 + e1, p0 + e2] {
                        record(0, [v.x, v.y, v.z, 0.0])?;
                    }
                }
                Prim::Sphere {
                    center: c, radius, ..
                } => record(1, [c.x, c.y, c.z, radius])?,
            }
        }
        prims.flush()?;
        let rays = common::probe_rays(world);
        let (mut best, mut ts) = (f64::INFINITY, Vec::new());
        for _ in 0..5 {
            let t = Instant::now();
            ts = rays
                .iter()
                .map(|r| world.bvh.intersect(r, f32::INFINITY).map_or(-1.0, |h| h.t))
                .collect();
            best = best.min(t.elapsed().as_secs_f64());
        }
        let mut out = BufWriter::new(file("rays")?);
        for (r, t) in rays.iter().zip(&ts) {
            for c in [r.o.x, r.o.y, r.o.z, r.d.x, r.d.y, r.d.z, *t] {
                out.write_all(&c.to_le_bytes())?;
            }
        }
        out.flush()?;
        println!(
            "{name:<16} {:7} primitives            built-in {:6.2}M rays/s",
            world.bvh.prims.len(),
            rays.len() as f64 / best / 1e6
        );
    }
    Ok(())
}
