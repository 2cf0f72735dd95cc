//! Local reference radii (`--radius-mode knn|footprint`, paper Sec. 4.3):
//! the k-nearest-neighbour estimate against a closed form and the image's
//! independence of the thread count. Their convergence to Mitsuba's images
//! on both examples is in `builtin_mitsuba.rs`, their volume form in
//! `builtin_volume.rs`, the command line (any order, jobs and `--range`
//! splits, `bench --radius-modes`, refusals with exit 2) in `builtin_cli.rs`.

mod common;

use common::{check, diffuse, image_mean, iterations_local, point_lit_sphere, stat};
use ppm_drive::kernel::Kernel;
use ppm_drive::render::world::World;
use ppm_drive::render::{EyeSampler, IterationParams, LocalRadii, Radii, Reference, render};

fn local(reference: Reference, shrink: f64) -> Radii {
    Radii::Local(LocalRadii {
        reference,
        min: 1e-4,
        max: 0.5,
        shrink,
        shrink3: shrink,
    })
}

/// With the radius at the 4th nearest photon, the box kernel counts the 3
/// photons strictly inside it, and `3 / (π d_4²)` is an unbiased density
/// estimate (`π d_4² λ` is Gamma(4)-distributed): L = 1 at iteration 1
/// (factor 1), and at a shrunk radius (factor 0.6, about one photon in the
/// disc). Counting the 4th photon as well would read 4/3. The footprint
/// gives L = 1 too.
#[test]
fn the_knn_estimate_is_unbiased_in_uniform_light() {
    let scene = point_lit_sphere(diffuse(0.5, false), 32);
    for (reference, shrink) in [
        (Reference::Knn { k: 4 }, 1.0),
        (Reference::Knn { k: 4 }, 0.6),
        (Reference::Footprint { pixels: 2.0 }, 0.7),
    ] {
        let imgs = iterations_local(&scene, 32, (0.05, 0.05), 100_000, Kernel::Box, |_| {
            local(reference, shrink)
        });
        for c in 0..3 {
            check(
                &format!("{reference:?} factor {shrink} ch{c}"),
                stat(&imgs, |i| image_mean(i, c)),
                1.0,
                0.01,
            );
        }
    }
}

/// The same iteration renders to the same bits on one thread and on three
/// (the kept photons in batch order, the k-d tree built the same, sums in
/// the tree's order), and differently for another seed or mode.
#[test]
fn local_radii_depend_on_the_seed_only_not_the_thread_count() {
    let mut world = World::new(&point_lit_sphere(diffuse(0.5, false), 24)).unwrap();
    world.boundary_rays = 8;
    let on = |threads: usize, radii: Radii, seed: u64| {
        let p = IterationParams {
            radius: 0.05,
            radius3: 0.05,
            seed,
            photons: 30_000,
            kernel: Kernel::Epanechnikov,
            cancelled: &|| false,
            radii,
            eye: EyeSampler::Independent,
            eye_samples: None,
        };
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| render(&world, &p).unwrap().0)
    };
    let knn = local(Reference::Knn { k: 20 }, 0.8);
    let footprint = local(Reference::Footprint { pixels: 3.0 }, 0.8);
    for radii in [knn, footprint] {
        let one = on(1, radii, 5);
        assert_eq!(one, on(3, radii, 5), "{radii:?}");
        assert_ne!(one, on(1, radii, 6), "{radii:?}");
        assert_ne!(one, on(1, Radii::Global, 5), "{radii:?}");
    }
    assert_ne!(on(1, knn, 5), on(1, footprint, 5));
}
