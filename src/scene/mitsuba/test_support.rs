//! Helpers for the Mitsuba loader's tests, shared by the test modules of
//! every element kind: a scene around a body, loading from text, expecting
//! an error.

pub(super) use std::path::Path;

pub(super) use super::{SceneError, load_scene, load_scene_str};
pub(super) use crate::math::{Transform, Vec3, vec3};
pub(super) use crate::scene::{
    Bsdf, BsdfKind, FovAxis, Geometry, Light, Mesh, PathLimits, Scene, Shape,
};

pub(super) const SENSOR: &str =
    r#"<sensor type="perspective"><float name="fov" value="45"/></sensor>"#;
pub(super) const LIGHT: &str =
    r#"<emitter type="point"><point name="position" value="0, 0, 5"/></emitter>"#;
pub(super) const RECT: &str = r#"<shape type="rectangle"/>"#;

pub(super) fn load_in(
    dir: &Path,
    xml: &str,
    defines: &[(&str, &str)],
) -> Result<Scene, SceneError> {
    let defines: Vec<(String, String)> = defines
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    load_scene_str(xml, "scene.xml", dir, &defines)
}

pub(super) fn load(xml: &str) -> Result<Scene, SceneError> {
    load_in(Path::new("."), xml, &[])
}

/// A scene with a sensor, a point light and `body`.
pub(super) fn with(body: &str) -> String {
    format!("<scene version=\"3.0.0\">\n{SENSOR}\n{LIGHT}\n{body}\n</scene>\n")
}

pub(super) fn ok(body: &str) -> Scene {
    load(&with(body)).unwrap_or_else(|e| panic!("{e}"))
}

/// The error for `xml`, checking it is one line and starts `scene.xml:`.
pub(super) fn fails(xml: &str) -> SceneError {
    let e = load(xml).expect_err("the scene should not load");
    let s = e.to_string();
    assert!(s.starts_with("scene.xml:") && !s.contains('\n'), "{s}");
    e
}

pub(super) fn fails_with(body: &str, needle: &str) -> SceneError {
    let e = fails(&with(body));
    assert!(
        e.to_string().contains(needle),
        "expected '{needle}' in: {e}"
    );
    e
}

/// The 1-based line of the first line of `xml` containing `needle`.
pub(super) fn line_of(xml: &str, needle: &str) -> u32 {
    xml.lines()
        .position(|l| l.contains(needle))
        .expect("needle in xml") as u32
        + 1
}

pub(super) fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < 1e-5
}

pub(super) fn mesh(s: &Shape) -> &Mesh {
    match &s.geometry {
        Geometry::Mesh(m) => m,
        g => panic!("not a mesh: {g:?}"),
    }
}

pub(super) fn winding_normal(m: &Mesh, t: [u32; 3]) -> Vec3 {
    let p = t.map(|i| m.positions[i as usize]);
    (p[1] - p[0]).cross(p[2] - p[0])
}

pub(super) fn write(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::write(dir.join(name), bytes).unwrap();
}
