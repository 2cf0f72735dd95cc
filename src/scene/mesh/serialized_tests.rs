//! Tests of the serialized reader: the shapes of
//! tests/data/serialized/*.serialized (written from the format's
//! description by tests/data/gen_serialized.py) against what Mitsuba 3.9.1
//! loads from them, against the same meshes as OBJ, and corrupt files.

use std::io::Write;

use super::{load_obj, parse_serialized};
use crate::math::Transform;
use crate::scene::shapes::world_mesh;

const V4: &[u8] = include_bytes!("../../../tests/data/serialized/shapes.serialized");
const V3: &[u8] = include_bytes!("../../../tests/data/serialized/shapes-v3.serialized");

/// One shape as Mitsuba 3.9.1 (`scalar_rgb`) has it after loading:
/// mi.traverse's vertex_positions, vertex_normals (computed by Mitsuba when
/// the file has none), vertex_texcoords and faces. Printed by
/// `tests/data/mitsuba_serialized_values.py` (command in its docstring).
struct MitsubaShape {
    index: u32,
    /// Loaded with to_world = translate(0, 0, 1) · rotate(x, 90°) · scale(2, 1, 1).
    to_world: bool,
    positions: &'static [f64],
    normals: &'static [f64],
    uvs: &'static [f64],
    faces: &'static [u32],
}

const MITSUBA: &[MitsubaShape] = &[
    MitsubaShape {
        index: 0,
        to_world: false,
        positions: &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.5, 0.0, 1.0, 0.25],
        normals: &[
            0.0,
            0.0,
            1.0,
            0.5773503184318542,
            0.5773503184318542,
            0.5773503184318542,
            0.0,
            -0.6000000238418579,
            0.800000011920929,
            0.6000000238418579,
            0.0,
            0.800000011920929,
        ],
        uvs: &[0.0, 0.0, 1.0, 0.0, 1.0, 0.75, 0.25, 1.0],
        faces: &[0, 1, 2, 0, 2, 3],
    },
    MitsubaShape {
        index: 0,
        to_world: true,
        positions: &[
            0.0,
            0.0,
            1.0,
            1.9999998807907104,
            0.0,
            1.0,
            1.9999998807907104,
            -0.5000000596046448,
            2.0,
            0.0,
            -0.2500000298023224,
            2.0,
        ],
        normals: &[
            0.0,
            -1.0,
            -4.371138828673793e-08,
            0.3333333134651184,
            -0.6666666865348816,
            0.6666666269302368,
            0.0,
            -0.8000000715255737,
            -0.6000000834465027,
            0.3511234223842621,
            -0.9363291263580322,
            -4.09282456814708e-08,
        ],
        uvs: &[0.0, 0.0, 1.0, 0.0, 1.0, 0.75, 0.25, 1.0],
        faces: &[0, 1, 2, 0, 2, 3],
    },
    MitsubaShape {
        index: 1,
        to_world: false,
        positions: &[0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        normals: &[
            -0.5773502588272095,
            -0.5773502588272095,
            -0.5773502588272095,
            -0.2754214107990265,
            0.9210245609283447,
            -0.2754214107990265,
            0.9210244417190552,
            -0.2754213809967041,
            -0.2754213809967041,
            -0.2754213809967041,
            -0.2754213809967041,
            0.9210244417190552,
        ],
        uvs: &[],
        faces: &[0, 1, 2, 0, 2, 3, 0, 3, 1, 2, 1, 3],
    },
    MitsubaShape {
        index: 1,
        to_world: true,
        positions: &[
            0.0,
            0.0,
            1.0,
            0.0,
            -4.371138828673793e-08,
            2.0,
            1.9999998807907104,
            0.0,
            1.0,
            0.0,
            -1.0,
            0.9999999403953552,
        ],
        normals: &[
            -0.5773504376411438,
            0.5773503184318542,
            -0.5773501992225647,
            -0.38795632123947144,
            0.28851205110549927,
            0.875357449054718,
            0.974888801574707,
            0.15746740996837616,
            -0.157467320561409,
            -0.38795626163482666,
            -0.8753573894500732,
            -0.28851214051246643,
        ],
        uvs: &[],
        faces: &[0, 1, 2, 0, 2, 3, 0, 3, 1, 2, 1, 3],
    },
    MitsubaShape {
        index: 2,
        to_world: false,
        positions: &[
            0.10000000149011612,
            0.0,
            0.0,
            2.0,
            0.0,
            0.0,
            2.0,
            1.0,
            0.0,
            0.10000000149011612,
            1.0,
            0.0,
        ],
        normals: &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0],
        uvs: &[0.0, 0.0, 0.5, 0.0, 0.5, 0.5, 0.0, 0.5],
        faces: &[0, 1, 2, 0, 2, 3],
    },
    MitsubaShape {
        index: 2,
        to_world: true,
        positions: &[
            0.19999998807907104,
            0.0,
            1.0,
            3.999999761581421,
            0.0,
            1.0,
            3.999999761581421,
            -4.371138828673793e-08,
            2.0,
            0.19999998807907104,
            -4.371138828673793e-08,
            2.0,
        ],
        normals: &[
            0.0,
            -1.0,
            -4.371138828673793e-08,
            0.0,
            -1.0,
            -4.371139183945161e-08,
            0.0,
            -1.0,
            -4.371138828673793e-08,
            0.0,
            -1.0,
            -4.371139183945161e-08,
        ],
        uvs: &[0.0, 0.0, 0.5, 0.0, 0.5, 0.5, 0.0, 0.5],
        faces: &[0, 1, 2, 0, 2, 3],
    },
];

fn to_world() -> Transform {
    Transform::translate([0.0, 0.0, 1.0])
        .then_after(&Transform::rotate([1.0, 0.0, 0.0], 90.0))
        .then_after(&Transform::scale([2.0, 1.0, 1.0]))
}

fn flat3(v: &[crate::math::Vec3]) -> Vec<f64> {
    v.iter()
        .flat_map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect()
}

fn assert_close(what: &str, ours: &[f64], theirs: &[f64]) {
    assert_eq!(ours.len(), theirs.len(), "{what}: {ours:?} vs {theirs:?}");
    for (a, b) in ours.iter().zip(theirs) {
        assert!(
            (a - b).abs() <= 1e-6,
            "{what}: {ours:?} vs Mitsuba's {theirs:?}"
        );
    }
}

/// Positions, normals (the file's, or computed), uvs and faces in world
/// space agree with Mitsuba's to 1e-6, for both format versions (the
/// version 3 file holds the first two shapes).
#[test]
fn shapes_agree_with_mitsuba() {
    for (file, bytes) in [("v4", V4), ("v3", V3)] {
        for s in MITSUBA.iter().filter(|s| file == "v4" || s.index < 2) {
            let raw = parse_serialized(bytes, s.index).unwrap();
            let t = if s.to_world {
                to_world()
            } else {
                Transform::IDENTITY
            };
            let (m, dropped) = world_mesh(raw, &t, false).unwrap();
            let what = format!("{file} shape {} (to_world {})", s.index, s.to_world);
            assert_eq!(dropped, 0);
            assert_close(
                &format!("{what} positions"),
                &flat3(&m.positions),
                s.positions,
            );
            assert_close(
                &format!("{what} normals"),
                &flat3(m.normals.as_ref().unwrap()),
                s.normals,
            );
            let uvs: Vec<f64> = m
                .uvs
                .iter()
                .flatten()
                .flatten()
                .map(|&u| u as f64)
                .collect();
            assert_close(&format!("{what} uvs"), &uvs, s.uvs);
            let faces: Vec<u32> = m.triangles.iter().flatten().copied().collect();
            assert_eq!(faces, s.faces, "{what}");
        }
    }
}

/// The same meshes written as OBJ (tests/data/serialized/shape{0,1,2}.obj,
/// by the same script) read into the identical Mesh: the quad's normals and
/// uvs, the tetrahedron without either, the double-precision pair rounded
/// to the same floats.
#[test]
fn shapes_equal_their_obj() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/serialized");
    for i in 0..3 {
        // the script wrote 1 - v, which the OBJ reader flips back
        let obj = load_obj(&dir.join(format!("shape{i}.obj"))).unwrap();
        assert_eq!(parse_serialized(V4, i).unwrap(), obj, "shape {i}");
        if i < 2 {
            assert_eq!(parse_serialized(V3, i).unwrap(), obj, "v3 shape {i}");
        }
    }
    let m = parse_serialized(V4, 2).unwrap();
    assert!(m.normals.is_none() && m.uvs.is_some());
    assert_eq!(m.positions[0].x, 0.1f32);
}

/// One zlib-compressed version 4 shape stream with `flags`, the counts and
/// `payload`, as a whole file (with its dictionary).
fn file_with(flags: u32, vertices: u64, faces: u64, payload: &[u8]) -> Vec<u8> {
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
    z.write_all(&flags.to_le_bytes()).unwrap();
    z.write_all(b"x\0").unwrap();
    z.write_all(&vertices.to_le_bytes()).unwrap();
    z.write_all(&faces.to_le_bytes()).unwrap();
    z.write_all(payload).unwrap();
    let mut out = vec![0x1c, 0x04, 4, 0];
    out.extend(z.finish().unwrap());
    out.extend(0u64.to_le_bytes());
    out.extend(1u32.to_le_bytes());
    out
}

fn error(bytes: &[u8], index: u32) -> String {
    parse_serialized(bytes, index).expect_err("must fail").0
}

#[test]
fn corrupt_files_are_errors() {
    // every truncation of the file: an error for shapes 1 and 2 (the
    // dictionary is cut), and for shape 0 until its stream is whole (it
    // ends where shape 1 starts); never a panic
    let shape1 = u64::from_le_bytes(V4[V4.len() - 20..V4.len() - 12].try_into().unwrap());
    for n in 0..V4.len() {
        for i in 0..3 {
            let r = parse_serialized(&V4[..n], i);
            if i > 0 || (n as u64) < shape1 {
                assert!(r.is_err(), "{n} bytes, shape {i}");
            }
        }
    }
    // any flipped byte: no panic (a flip in a stored float may still parse)
    for k in 0..V4.len() {
        let mut b = V4.to_vec();
        b[k] ^= 0x5a;
        for i in 0..3 {
            let _ = parse_serialized(&b, i);
        }
    }
    let mut bad = V4.to_vec();
    bad[0] = 0;
    assert!(error(&bad, 0).contains("not a Mitsuba serialized mesh"));
    let mut v5 = V4.to_vec();
    v5[2] = 5;
    assert!(error(&v5, 0).contains("version 5"));
    assert!(
        error(V4, 3)
            .contains("shape_index 3 is out of range: the file's dictionary lists 3 shapes")
    );
    assert!(
        error(&V4[..60], 0).contains("truncated"),
        "{}",
        error(&V4[..60], 0)
    );
    // huge counts in a small file: refused before allocating
    let huge = error(&file_with(0x1000, 1 << 40, 1, &[]), 0);
    assert!(huge.contains("more than the 268435456 supported"), "{huge}");
    let big = error(&file_with(0x1000, 1_000_000, 1, &[]), 0);
    assert!(
        big.contains("compressed bytes after the header can hold"),
        "{big}"
    );
    // a plausible count whose data is missing
    let short = error(&file_with(0x1000, 3, 1, &[0; 20]), 0);
    assert!(short.contains("ends after 20 of the 48 bytes"), "{short}");
    // an index past the vertices
    let mut tri = Vec::new();
    for c in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        tri.extend(c.to_le_bytes());
    }
    for i in [0u32, 1, 3] {
        tri.extend(i.to_le_bytes());
    }
    let index = error(&file_with(0x1000, 3, 1, &tri), 0);
    assert!(
        index.contains("face 0 uses vertex 3, but the mesh has 3 vertices"),
        "{index}"
    );
    assert!(error(&file_with(0x1000, 3, 0, &tri[..36]), 0).contains("no faces"));
    // a dictionary pointing past the shapes
    let mut off = V4.to_vec();
    let at = off.len() - 4 - 8;
    off[at..at + 8].copy_from_slice(&1_000_000u64.to_le_bytes());
    assert!(error(&off, 2).contains("past the shapes"));
}
