//! The Mitsuba 3 XML scene loader: turns a scene file into a world-space
//! [`Scene`] for the built-in renderer, or says (file:line:col, naming the
//! element) why the file is outside the subset this renderer draws.
//!
//! Conventions follow Mitsuba 3 and are cited where they are not obvious:
//! `src/core/xml.cpp` (parameters, properties, transforms), the plugins under
//! `src/{sensors,shapes,bsdfs,emitters}` and `include/mitsuba/render/ior.h`.
//!
//! Choices where Mitsuba leaves room or where this renderer differs:
//! * `<default>` elements are gathered from the whole file before anything
//!   else, so a `$name` may be used before its `<default>` (Mitsuba requires
//!   the default to come first). A define passed by the caller must name a
//!   parameter that the file declares with `<default>` or uses as `$name`.
//!   `$name` takes the whole run of letters, digits and `_` after the `$`
//!   (Mitsuba substitutes declared names longest first, so an undeclared
//!   `$resy` would silently become "<value of res>y" there).
//! * A property that a plugin does not take is an error naming it (Mitsuba:
//!   "unreferenced property"), except for samplers and integrators, whose
//!   type is ignored here: their other properties are accepted with a warning.
//! * Accepted and ignored: `far_clip`, `focus_distance`, `shutter_open`,
//!   `shutter_close` (sensor); `pixel_format`, `component_format`,
//!   `file_format`, `sample_border`, `banner`, `high_quality_edges` (film);
//!   `seed`, `samples_per_pass`, `timeout`; `flip_tex_coords` (meshes).
//!   `hide_emitters="true"`, a crop window, or a principal point offset are
//!   errors (not supported).
//! * Meshes without normals in the file get Mitsuba's angle-weighted vertex
//!   normals (`Mesh::recompute_vertex_normals`, src/render/mesh.cpp), unless
//!   `face_normals` is true; the built-in `rectangle`, `cube` and `disk` are
//!   flat (`normals: None`), as Mitsuba's are.
//! * A mesh `to_world` with a negative determinant (a mirror) reverses every
//!   triangle so that the winding normal stays the transformed outward
//!   normal (what Mitsuba's analytic rectangle and disk do). A mirrored
//!   `sphere` instead gets its normals flipped, as Mitsuba's sphere does
//!   (src/shapes/sphere.cpp: a negative polar-decomposition scale toggles
//!   `flip_normals`).
//! * A second `<sensor>` is ignored with a warning (Mitsuba renders sensor 0).

use std::cell::Cell;
use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use roxmltree::{Document, Node, NodeType};

use super::mesh;
use super::{
    Bsdf, BsdfKind, Camera, FovAxis, Geometry, Light, Mesh, PathLimits, Rgb, Scene, Shape,
};
use crate::math::{Transform, Vec3, vec3};

/// Why a scene could not be loaded: where (`file:line:col`, 1-based, of the
/// element at fault) and what. Displayed as one line.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct SceneError {
    /// The scene file as the caller named it.
    pub file: String,
    /// 0 when the error is about the file as a whole (it cannot be read).
    pub line: u32,
    pub col: u32,
    /// Starts with the element, e.g. `<bsdf type="roughplastic">: ...`.
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(
                f,
                "{}:{}:{}: {}",
                self.file, self.line, self.col, self.message
            )
        }
    }
}

/// Loads the Mitsuba 3 scene at `path`. `defines` are the caller's
/// `name=value` parameters (Mitsuba's `-D`), overriding `<default>`s.
pub fn load_scene(path: &Path, defines: &[(String, String)]) -> Result<Scene, SceneError> {
    let file = path.display().to_string();
    let whole = |message: String| SceneError {
        file: file.clone(),
        line: 0,
        col: 0,
        message,
    };
    let bytes =
        std::fs::read(path).map_err(|e| whole(format!("cannot read the scene file: {e}")))?;
    let text =
        String::from_utf8(bytes).map_err(|_| whole("the scene file is not valid UTF-8".into()))?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    load_scene_str(&text, &file, &dir, defines)
}

/// Loads a scene from XML text; `file` names it in messages and `dir` is
/// where relative mesh file names are looked up.
pub fn load_scene_str(
    text: &str,
    file: &str,
    dir: &Path,
    defines: &[(String, String)],
) -> Result<Scene, SceneError> {
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    let doc = Document::parse_with_options(text, opts).map_err(|e| {
        let pos = e.pos();
        let msg = e.to_string();
        let msg = msg
            .strip_suffix(&format!(" at {pos}"))
            .unwrap_or(&msg)
            .to_string();
        SceneError {
            file: file.to_string(),
            line: pos.row,
            col: pos.col,
            message: format!("malformed XML: {msg}"),
        }
    })?;
    let mut loader = Loader {
        file: file.to_string(),
        dir: dir.to_path_buf(),
        doc: &doc,
        params: Vec::new(),
        ids: HashMap::new(),
        upgrade: false,
        warnings: Vec::new(),
    };
    loader.scene(defines)
}

// ---------------------------------------------------------------------------
// Tables
// ---------------------------------------------------------------------------

const PROPERTY_TAGS: &[&str] = &[
    "integer",
    "float",
    "boolean",
    "string",
    "rgb",
    "spectrum",
    "point",
    "vector",
    "transform",
];
const OBJECT_TAGS: &[&str] = &[
    "bsdf",
    "emitter",
    "shape",
    "sensor",
    "film",
    "sampler",
    "rfilter",
    "integrator",
];
const TRANSFORM_OPS: &[&str] = &["translate", "rotate", "scale", "matrix", "lookat"];
const MEDIA_TAGS: &[&str] = &["medium", "volume", "phase"];

const SUPPORTED_BSDFS: &str = "diffuse, conductor, dielectric, thindielectric, twosided";
/// Mitsuba 3 BSDFs this renderer does not draw yet.
const UNSUPPORTED_BSDFS: &[&str] = &[
    "roughconductor",
    "roughdielectric",
    "plastic",
    "roughplastic",
    "principled",
    "principledthin",
    "blendbsdf",
    "mask",
    "bumpmap",
    "normalmap",
    "hair",
    "measured",
    "pplastic",
    "polarizer",
    "retarder",
    "circular",
    "null",
];
const SUPPORTED_SHAPES: &str = "rectangle, cube, disk, sphere, obj, ply";
const ENV_EMITTERS: &[&str] = &["constant", "envmap", "sunsky", "skysun", "sky", "sun"];

/// Named indices of refraction, from Mitsuba 3's include/mitsuba/render/ior.h
/// (Hecht, Optics; 0–20 °C at ~589 nm).
const IOR_TABLE: &[(&str, f64)] = &[
    ("vacuum", 1.0),
    ("helium", 1.000036),
    ("hydrogen", 1.000132),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.3330),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.470),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.5750),
    ("diamond", 2.419),
];

/// Looks up a named IOR (case-insensitive), as Mitsuba's `lookup_ior`.
pub fn lookup_ior(name: &str) -> Option<f64> {
    let lower = name.trim().to_lowercase();
    IOR_TABLE.iter().find(|(n, _)| *n == lower).map(|&(_, v)| v)
}

/// The disk is tessellated into this many triangles. The fan's area is
/// `n/2 · sin(2π/n)` = π·(1 − 1.0e-4): 1e-4 below Mitsuba's analytic disk.
pub const DISK_SEGMENTS: usize = 256;

// ---------------------------------------------------------------------------
// Properties
// ---------------------------------------------------------------------------

#[derive(Clone, Debug)]
enum Val {
    Int(i64),
    Float(f64),
    Bool(bool),
    Str(String),
    Rgb([f64; 3]),
    /// A constant `<spectrum value="v"/>`: gray.
    Spectrum(f64),
    /// `<point>` or `<vector>`.
    Xyz([f64; 3]),
    Transform(Transform),
}

impl Val {
    fn kind(&self) -> &'static str {
        match self {
            Val::Int(_) => "an integer",
            Val::Float(_) => "a float",
            Val::Bool(_) => "a boolean",
            Val::Str(_) => "a string",
            Val::Rgb(_) => "an rgb colour",
            Val::Spectrum(_) => "a spectrum",
            Val::Xyz(_) => "a point/vector",
            Val::Transform(_) => "a transform",
        }
    }
}

struct Prop<'a> {
    name: String,
    val: Val,
    node: Node<'a, 'a>,
    used: Cell<bool>,
}

/// One plugin element (`<bsdf type="...">` etc.) with its properties and
/// nested objects (`ref`s not yet resolved).
struct Obj<'a> {
    node: Node<'a, 'a>,
    props: Vec<Prop<'a>>,
    nested: Vec<Node<'a, 'a>>,
}

impl<'a> Obj<'a> {
    fn find(&self, name: &str) -> Option<&Prop<'a>> {
        let p = self.props.iter().find(|p| p.name == name)?;
        p.used.set(true);
        Some(p)
    }
    /// Marks properties as accepted (and ignored).
    fn accept(&self, names: &[&str]) {
        for n in names {
            self.find(n);
        }
    }
}

// ---------------------------------------------------------------------------
// The loader
// ---------------------------------------------------------------------------

type R<T> = Result<T, SceneError>;

struct Loader<'a> {
    file: String,
    dir: PathBuf,
    doc: &'a Document<'a>,
    /// Parameters (`<default>`s overridden by defines).
    params: Vec<(String, String)>,
    ids: HashMap<String, Node<'a, 'a>>,
    /// The file is older than version 2.0.0: camelCase names are upgraded.
    upgrade: bool,
    warnings: Vec<String>,
}

/// `<tag type="..." name="...">` for messages (raw attribute values).
fn describe(node: Node) -> String {
    let mut s = format!("<{}", node.tag_name().name());
    for key in ["type", "name"] {
        if let Some(v) = node.attribute(key) {
            s += &format!(" {key}=\"{v}\"");
        }
    }
    s + ">"
}

/// Splits a list of numbers on commas and whitespace.
fn tokens(s: &str) -> Vec<&str> {
    s.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .collect()
}

/// Mitsuba 0.x → 2 name upgrade (src/core/xml.cpp `upgrade_tree`):
/// `maxDepth` → `max_depth`, `intIOR` → `int_ior`.
fn camel_to_snake(name: &str) -> String {
    let c: Vec<char> = name.chars().collect();
    let mut out = String::new();
    let mut i = 0;
    while i < c.len() {
        out.push(c[i]);
        if i + 1 < c.len() && c[i].is_lowercase() && c[i + 1].is_uppercase() {
            out.push('_');
            i += 1;
            while i < c.len() && c[i].is_uppercase() {
                out.extend(c[i].to_lowercase());
                i += 1;
            }
            continue;
        }
        i += 1;
    }
    out
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

impl<'a> Loader<'a> {
    // --- locations and errors -------------------------------------------

    fn pos(&self, node: Node) -> (u32, u32) {
        let p = self.doc.text_pos_at(node.range().start);
        (p.row, p.col)
    }

    fn err(&self, node: Node, msg: impl fmt::Display) -> SceneError {
        let (line, col) = self.pos(node);
        SceneError {
            file: self.file.clone(),
            line,
            col,
            message: format!("{}: {msg}", describe(node)),
        }
    }

    fn fail<T>(&self, node: Node, msg: impl fmt::Display) -> R<T> {
        Err(self.err(node, msg))
    }

    fn warn(&mut self, node: Node, msg: impl fmt::Display) {
        let (line, _) = self.pos(node);
        self.warnings
            .push(format!("{}:{line}: {}: {msg}", self.file, describe(node)));
    }

    fn origin(&self, node: Node) -> String {
        format!("{}:{}", self.file, self.pos(node).0)
    }

    // --- attributes, names, children -------------------------------------

    /// Replaces each `$name` (the longest run of letters, digits and `_`
    /// after the `$`) with the parameter's value. Mitsuba (xml.cpp) instead
    /// replaces declared names longest first, so there `$resy` with only
    /// `res` declared silently becomes "<res>y"; here it is an error naming
    /// `$resy`.
    fn substitute(&self, node: Node, raw: &str) -> R<String> {
        if !raw.contains('$') {
            return Ok(raw.to_string());
        }
        let mut out = String::new();
        let mut rest = raw;
        while let Some(i) = rest.find('$') {
            out += &rest[..i];
            let after = &rest[i + 1..];
            let len = after.find(|c: char| !is_ident(c)).unwrap_or(after.len());
            let name = &after[..len];
            if name.is_empty() {
                return self.fail(
                    node,
                    format!("'$' not followed by a parameter name in \"{raw}\""),
                );
            }
            match self.params.iter().find(|(k, _)| k == name) {
                Some((_, v)) => out += v,
                None => {
                    return self.fail(
                        node,
                        format!("undefined parameter '${name}' (declare it with <default name=\"{name}\" value=\"...\"/> or define it)"),
                    );
                }
            }
            rest = &after[len..];
        }
        out += rest;
        Ok(out)
    }

    fn attr(&self, node: Node, key: &str) -> R<Option<String>> {
        node.attribute(key)
            .map(|raw| self.substitute(node, raw))
            .transpose()
    }

    fn req_attr(&self, node: Node, key: &str) -> R<String> {
        self.attr(node, key)?
            .ok_or_else(|| self.err(node, format!("missing attribute '{key}'")))
    }

    fn check_attrs(&self, node: Node, allowed: &[&str]) -> R<()> {
        for a in node.attributes() {
            if !allowed.contains(&a.name()) {
                return self.fail(node, format!("unexpected attribute '{}'", a.name()));
            }
        }
        Ok(())
    }

    fn tag(&self, node: Node) -> String {
        let t = node.tag_name().name();
        if self.upgrade && t == "lookAt" {
            "lookat".into()
        } else {
            t.to_string()
        }
    }

    /// The `name` attribute, upgraded for old files.
    fn name(&self, node: Node) -> R<String> {
        let n = self.req_attr(node, "name")?;
        if !self.upgrade {
            return Ok(n);
        }
        let n = camel_to_snake(&n);
        let in_diffuse = node.parent_element().is_some_and(|p| {
            p.tag_name().name() == "bsdf" && p.attribute("type") == Some("diffuse")
        });
        Ok(if in_diffuse && n == "diffuse_reflectance" {
            "reflectance".into()
        } else {
            n
        })
    }

    /// The element children; text other than whitespace is an error.
    fn elements(&self, node: Node<'a, 'a>) -> R<Vec<Node<'a, 'a>>> {
        let mut out = Vec::new();
        for c in node.children() {
            match c.node_type() {
                NodeType::Element => out.push(c),
                NodeType::Text if !c.text().unwrap_or("").trim().is_empty() => {
                    return self.fail(
                        node,
                        format!("unexpected text \"{}\"", c.text().unwrap_or("").trim()),
                    );
                }
                _ => {}
            }
        }
        Ok(out)
    }

    // --- numbers ---------------------------------------------------------

    fn number(&self, node: Node, s: &str) -> R<f64> {
        match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => self.fail(node, format!("'{s}' is not a finite number")),
        }
    }

    fn numbers(&self, node: Node, s: &str) -> R<Vec<f64>> {
        tokens(s)
            .into_iter()
            .map(|t| self.number(node, t))
            .collect()
    }

    /// `x`/`y`/`z` attributes (missing ones take `default`) or `value` with
    /// one number (all three) or three (Mitsuba's `expand_value_to_xyz`).
    fn xyz(&self, node: Node, default: f64) -> R<[f64; 3]> {
        if let Some(v) = self.attr(node, "value")? {
            if ["x", "y", "z"].iter().any(|k| node.has_attribute(*k)) {
                return self.fail(node, "can't mix 'value' with 'x'/'y'/'z'");
            }
            return match self.numbers(node, &v)?.as_slice() {
                [a] => Ok([*a; 3]),
                [a, b, c] => Ok([*a, *b, *c]),
                _ => self.fail(
                    node,
                    format!("'value' must have 1 or 3 numbers, not \"{v}\""),
                ),
            };
        }
        let mut out = [default; 3];
        for (k, key) in ["x", "y", "z"].iter().enumerate() {
            if let Some(s) = self.attr(node, key)? {
                out[k] = self.number(node, &s)?;
            }
        }
        Ok(out)
    }

    fn triple(&self, node: Node, key: &str) -> R<[f64; 3]> {
        let s = self.req_attr(node, key)?;
        match self.numbers(node, &s)?.as_slice() {
            [a, b, c] => Ok([*a, *b, *c]),
            _ => self.fail(node, format!("'{key}' must have 3 numbers, not \"{s}\"")),
        }
    }

    // --- properties and objects -------------------------------------------

    fn transform(&self, node: Node<'a, 'a>) -> R<Transform> {
        let mut t = Transform::IDENTITY;
        for op in self.elements(node)? {
            let tag = self.tag(op);
            let m = match tag.as_str() {
                "translate" => {
                    self.check_attrs(op, &["x", "y", "z", "value"])?;
                    Transform::translate(self.xyz(op, 0.0)?)
                }
                "scale" => {
                    self.check_attrs(op, &["x", "y", "z", "value"])?;
                    Transform::scale(self.xyz(op, 1.0)?)
                }
                "rotate" => {
                    self.check_attrs(op, &["x", "y", "z", "value", "angle"])?;
                    let axis = self.xyz(op, 0.0)?;
                    let angle = self.req_attr(op, "angle")?;
                    let angle = self.number(op, &angle)?;
                    if axis == [0.0; 3] {
                        return self.fail(op, "the rotation axis is zero");
                    }
                    Transform::rotate(axis, angle)
                }
                "matrix" => {
                    self.check_attrs(op, &["value"])?;
                    let v = self.numbers(op, &self.req_attr(op, "value")?)?;
                    match v.len() {
                        16 => Transform::from_rows(v.try_into().unwrap()),
                        9 => {
                            let mut m = Transform::IDENTITY;
                            (0..9).for_each(|k| m.m[k / 3][k % 3] = v[k]);
                            m
                        }
                        n => return self.fail(op, format!("expected 16 or 9 numbers, found {n}")),
                    }
                }
                "lookat" => {
                    self.check_attrs(op, &["origin", "target", "up"])?;
                    let origin = self.triple(op, "origin")?;
                    let target = self.triple(op, "target")?;
                    let mut up = if op.has_attribute("up") {
                        self.triple(op, "up")?
                    } else {
                        [0.0; 3]
                    };
                    if up == [0.0; 3] {
                        // Mitsuba (xml.cpp): a missing or zero `up` becomes the
                        // first vector of coordinate_system(dir).
                        let d = [
                            target[0] - origin[0],
                            target[1] - origin[1],
                            target[2] - origin[2],
                        ];
                        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                        if l > 0.0 {
                            let [x, y, z] = d.map(|c| c / l);
                            let sign = 1f64.copysign(z);
                            let a = -1.0 / (sign + z);
                            let b = x * y * a;
                            up = [1.0 + sign * x * x * a, sign * b, -sign * x];
                        }
                    }
                    Transform::look_at(origin, target, up).map_err(|e| self.err(op, e))?
                }
                _ => {
                    return self.fail(op, "a <transform> may only contain translate, rotate, scale, matrix and lookat");
                }
            };
            // Mitsuba composes in file order: each operation is applied
            // after the previous ones (xml.cpp: `transform = op * transform`).
            t = m.then_after(&t);
        }
        Ok(t)
    }

    fn property(&self, node: Node<'a, 'a>, tag: &str) -> R<(String, Val)> {
        if tag == "spectrum" && node.has_attribute("type") {
            return self.fail(node, "spectrum plugins are not supported; use a constant <spectrum value=\"v\"/> or <rgb>");
        }
        let allowed: &[&str] = match tag {
            "point" | "vector" => &["name", "value", "x", "y", "z"],
            "spectrum" => &["name", "value", "filename"],
            "transform" => &["name"],
            _ => &["name", "value"],
        };
        self.check_attrs(node, allowed)?;
        let name = self.name(node)?;
        if tag != "transform" && !self.elements(node)?.is_empty() {
            return self.fail(node, "a property element cannot have children");
        }
        let value = || self.req_attr(node, "value");
        let val = match tag {
            "integer" => {
                let v = value()?;
                Val::Int(
                    v.trim()
                        .parse()
                        .map_err(|_| self.err(node, format!("'{v}' is not an integer")))?,
                )
            }
            "float" => Val::Float(self.number(node, &value()?)?),
            "boolean" => match value()?.trim().to_lowercase().as_str() {
                "true" => Val::Bool(true),
                "false" => Val::Bool(false),
                v => return self.fail(node, format!("'{v}' is not a boolean (true or false)")),
            },
            "string" => Val::Str(value()?),
            "rgb" => {
                let v = value()?;
                match self.numbers(node, &v)?.as_slice() {
                    [g] => Val::Rgb([*g; 3]),
                    [r, g, b] => Val::Rgb([*r, *g, *b]),
                    _ => return self.fail(node, format!("rgb needs 1 or 3 numbers, not \"{v}\"")),
                }
            }
            "spectrum" => {
                if node.has_attribute("filename") {
                    return self.fail(node, "spectra from files are not supported; use <rgb>");
                }
                let v = value()?;
                let t = tokens(&v);
                if t.len() != 1 || t[0].contains(':') {
                    return self.fail(
                        node,
                        "only a constant spectrum (one value) is supported; use <rgb> for colours",
                    );
                }
                Val::Spectrum(self.number(node, t[0])?)
            }
            "point" | "vector" => Val::Xyz(self.xyz(node, 0.0)?),
            "transform" => Val::Transform(self.transform(node)?),
            _ => unreachable!("not a property tag: {tag}"),
        };
        Ok((name, val))
    }

    /// Parses a plugin element's properties and collects its nested objects.
    fn object(&self, node: Node<'a, 'a>) -> R<Obj<'a>> {
        self.check_attrs(node, &["type", "id", "name"])?;
        self.req_attr(node, "type")?;
        let mut obj = Obj {
            node,
            props: Vec::new(),
            nested: Vec::new(),
        };
        for c in self.elements(node)? {
            let tag = self.tag(c);
            if PROPERTY_TAGS.contains(&tag.as_str()) {
                let (name, val) = self.property(c, &tag)?;
                if let Some(prev) = obj.props.iter().find(|p| p.name == name) {
                    let (l, col) = self.pos(prev.node);
                    return self.fail(
                        c,
                        format!("property '{name}' is already set at line {l}:{col}"),
                    );
                }
                obj.props.push(Prop {
                    name,
                    val,
                    node: c,
                    used: Cell::new(false),
                });
            } else if OBJECT_TAGS.contains(&tag.as_str()) || tag == "ref" {
                obj.nested.push(c);
            } else if tag == "default" {
                // gathered up front
            } else {
                self.unexpected(c, &tag, Some(node))?;
            }
        }
        Ok(obj)
    }

    /// The error for a tag that cannot appear where it is.
    fn unexpected<T>(&self, node: Node, tag: &str, parent: Option<Node>) -> R<T> {
        if tag == "texture" {
            return self.fail(node, "textures are not supported; use an rgb value");
        }
        if MEDIA_TAGS.contains(&tag) {
            return self.fail(node, "participating media are not supported yet");
        }
        if TRANSFORM_OPS.contains(&tag) {
            return self.fail(
                node,
                "transform operations can only occur inside a <transform>",
            );
        }
        if tag == "include" || tag == "path" {
            return self.fail(
                node,
                format!("<{tag}> is not supported; put everything in one scene file"),
            );
        }
        match parent {
            Some(p) => self.fail(node, format!("unexpected element inside {}", describe(p))),
            None => self.fail(node, "unexpected element"),
        }
    }

    /// Fails on the first property the plugin did not take.
    fn finish(&self, obj: &Obj<'a>, takes: &str) -> R<()> {
        if let Some(p) = obj.props.iter().find(|p| !p.used.get()) {
            return self.fail(
                p.node,
                format!(
                    "{} has no property '{}' (it takes: {takes})",
                    describe(obj.node),
                    p.name
                ),
            );
        }
        Ok(())
    }

    /// Warns about every property not looked at (plugins whose type is ignored).
    fn warn_unused(&mut self, obj: &Obj<'a>) {
        for p in obj.props.iter().filter(|p| !p.used.get()) {
            let msg = format!(
                "property '{}' of {} is ignored by ppm-drive",
                p.name,
                describe(obj.node)
            );
            self.warn(p.node, msg);
        }
    }

    fn resolve(&self, node: Node<'a, 'a>) -> R<Node<'a, 'a>> {
        if node.tag_name().name() != "ref" {
            return Ok(node);
        }
        self.check_attrs(node, &["id", "name"])?;
        let id = self.req_attr(node, "id")?;
        self.ids
            .get(&id)
            .copied()
            .ok_or_else(|| self.err(node, format!("unknown id '{id}'")))
    }

    // --- typed getters ---------------------------------------------------

    fn wrong(&self, p: &Prop, want: &str) -> SceneError {
        self.err(
            p.node,
            format!("'{}' must be {want}, not {}", p.name, p.val.kind()),
        )
    }

    /// Property `name` of `obj` as `pick` reads it, `None` if absent; an
    /// error saying it must be `want` if `pick` refuses its type.
    fn get_as<T>(
        &self,
        obj: &Obj<'a>,
        name: &str,
        want: &str,
        pick: impl Fn(&Prop<'a>) -> Option<T>,
    ) -> R<Option<T>> {
        match obj.find(name) {
            None => Ok(None),
            Some(p) => pick(p).map(Some).ok_or_else(|| self.wrong(p, want)),
        }
    }

    fn get_float(&self, obj: &Obj<'a>, name: &str) -> R<Option<f64>> {
        self.get_as(obj, name, "a float", |p| match p.val {
            Val::Float(v) => Some(v),
            Val::Int(v) => Some(v as f64),
            _ => None,
        })
    }

    fn get_int(&self, obj: &Obj<'a>, name: &str) -> R<Option<i64>> {
        self.get_as(obj, name, "an integer", |p| match p.val {
            Val::Int(v) => Some(v),
            _ => None,
        })
    }

    fn get_bool(&self, obj: &Obj<'a>, name: &str) -> R<Option<bool>> {
        self.get_as(obj, name, "a boolean", |p| match p.val {
            Val::Bool(v) => Some(v),
            _ => None,
        })
    }

    fn get_string(&self, obj: &Obj<'a>, name: &str) -> R<Option<String>> {
        self.get_as(obj, name, "a string", |p| match &p.val {
            Val::Str(v) => Some(v.clone()),
            _ => None,
        })
    }

    fn get_xyz(&self, obj: &Obj<'a>, name: &str) -> R<Option<[f64; 3]>> {
        self.get_as(obj, name, "a point or vector", |p| match p.val {
            Val::Xyz(v) => Some(v),
            _ => None,
        })
    }

    fn get_transform(&self, obj: &Obj<'a>, name: &str) -> R<Option<(Transform, Node<'a, 'a>)>> {
        self.get_as(obj, name, "a <transform>", |p| match p.val {
            Val::Transform(t) => Some((t, p.node)),
            _ => None,
        })
    }

    fn to_world(&self, obj: &Obj<'a>) -> R<Transform> {
        Ok(self
            .get_transform(obj, "to_world")?
            .map_or(Transform::IDENTITY, |(t, _)| t))
    }

    /// A colour: `rgb`, constant `spectrum`, or a plain number (gray), as
    /// Mitsuba's `props.texture(...)` accepts. `non_negative` rejects
    /// negative channels (albedos, emission).
    fn get_rgb(&self, obj: &Obj<'a>, name: &str, default: f64, non_negative: bool) -> R<Rgb> {
        let Some(p) = obj.find(name) else {
            return Ok(Vec3::splat(default as f32));
        };
        let c = match p.val {
            Val::Rgb(c) => c,
            Val::Spectrum(v) | Val::Float(v) => [v; 3],
            Val::Int(v) => [v as f64; 3],
            _ => return Err(self.wrong(p, "a colour (<rgb> or a constant <spectrum>)")),
        };
        if non_negative && c.iter().any(|&v| v < 0.0) {
            return self.fail(p.node, format!("'{name}' must not be negative"));
        }
        Ok(vec3(c[0] as f32, c[1] as f32, c[2] as f32))
    }

    /// An index of refraction: a number or a name from Mitsuba's table.
    fn get_ior(&self, obj: &Obj<'a>, name: &str, default: &str) -> R<f64> {
        let (v, node) = match obj.find(name) {
            None => (
                lookup_ior(default).expect("default IOR is in the table"),
                obj.node,
            ),
            Some(p) => {
                let v = match &p.val {
                    Val::Float(v) => *v,
                    Val::Int(v) => *v as f64,
                    Val::Str(s) => match lookup_ior(s).or_else(|| s.trim().parse::<f64>().ok()) {
                        Some(v) => v,
                        None => {
                            let names: Vec<&str> = IOR_TABLE.iter().map(|(n, _)| *n).collect();
                            return self.fail(
                                p.node,
                                format!("unknown IOR '{s}' (named ones: {})", names.join(", ")),
                            );
                        }
                    },
                    _ => return Err(self.wrong(p, "a number or an IOR name")),
                };
                (v, p.node)
            }
        };
        if !(v > 0.0 && v.is_finite()) {
            return self.fail(node, format!("'{name}' must be positive, not {v}"));
        }
        Ok(v)
    }

    // --- the scene -------------------------------------------------------

    fn scene(&mut self, defines: &[(String, String)]) -> R<Scene> {
        let root = self.doc.root_element();
        if root.tag_name().name() != "scene" {
            return self.fail(root, "the root element must be <scene>");
        }
        let Some(version) = root.attribute("version") else {
            return self.fail(root, "missing attribute 'version'");
        };
        let parts: Vec<Option<u32>> = version.trim().split('.').map(|p| p.parse().ok()).collect();
        let major = match parts.as_slice() {
            [Some(major), Some(_), Some(_)] => *major,
            _ => {
                return self.fail(
                    root,
                    format!("cannot read version \"{version}\" (expected major.minor.patch)"),
                );
            }
        };
        self.upgrade = major < 2;
        self.check_attrs(root, &["version"])?;
        self.parameters(root, defines)?;
        self.collect_ids(root)?;

        let mut camera = None;
        let mut limits = None;
        let mut shapes = Vec::new();
        let mut lights = Vec::new();
        for c in self.elements(root)? {
            let tag = self.tag(c);
            match tag.as_str() {
                "default" | "alias" => {}
                "sensor" => {
                    let cam = self.sensor(c)?;
                    if camera.is_none() {
                        camera = Some(cam);
                    } else {
                        self.warn(
                            c,
                            "only the first <sensor> is rendered; this one is ignored",
                        );
                    }
                }
                "integrator" => {
                    if limits.is_some() {
                        return self.fail(c, "the scene has more than one <integrator>");
                    }
                    limits = Some(self.integrator(c)?);
                }
                "shape" => shapes.push(self.shape(c)?),
                "emitter" => lights.push(self.emitter(c)?),
                "bsdf" => {
                    // declared for <ref>; parsed now so that errors show even if unused
                    self.bsdf(c)?;
                }
                "film" | "sampler" | "rfilter" => {
                    return self.fail(c, format!("<{tag}> must be nested inside the <sensor>"));
                }
                t if PROPERTY_TAGS.contains(&t) => {
                    return self.fail(c, "properties cannot appear directly inside <scene>");
                }
                t => return self.unexpected(c, t, None),
            }
        }
        let camera = camera.ok_or_else(|| self.err(root, "the scene has no <sensor>"))?;
        if shapes.is_empty() {
            return self.fail(root, "the scene has no <shape>");
        }
        if lights.is_empty() && shapes.iter().all(|s| s.emission.is_none()) {
            return self.fail(
                root,
                "the scene has no light (an area emitter in a shape, or a point, spot or directional emitter)",
            );
        }
        Ok(Scene {
            camera,
            shapes,
            lights,
            limits: limits.unwrap_or_default(),
            warnings: std::mem::take(&mut self.warnings),
        })
    }

    /// Gathers `<default>`s (first one wins, as in Mitsuba) and applies the
    /// caller's defines.
    fn parameters(&mut self, root: Node<'a, 'a>, defines: &[(String, String)]) -> R<()> {
        let mut params: Vec<(String, String)> = Vec::new();
        for d in root
            .descendants()
            .filter(|n| n.is_element() && n.tag_name().name() == "default")
        {
            self.check_attrs(d, &["name", "value"])?;
            let (Some(name), Some(value)) = (d.attribute("name"), d.attribute("value")) else {
                return self.fail(d, "needs 'name' and 'value'");
            };
            if name.is_empty() || !name.chars().all(is_ident) {
                return self.fail(d, format!("invalid parameter name '{name}'"));
            }
            if !params.iter().any(|(k, _)| k == name) {
                params.push((name.to_string(), value.to_string()));
            }
        }
        for (k, v) in defines {
            let used = || {
                root.descendants().flat_map(|n| n.attributes()).any(|a| {
                    a.value().match_indices('$').any(|(i, _)| {
                        let rest = &a.value()[i + 1..];
                        rest.starts_with(k.as_str()) && !rest[k.len()..].starts_with(is_ident)
                    })
                })
            };
            if let Some(slot) = params.iter_mut().find(|(name, _)| name == k) {
                slot.1 = v.clone();
            } else if used() {
                params.push((k.clone(), v.clone()));
            } else {
                return self.fail(
                    root,
                    format!("unused parameter '{k}': the scene neither declares nor uses ${k}"),
                );
            }
        }
        self.params = params;
        Ok(())
    }

    fn collect_ids(&mut self, root: Node<'a, 'a>) -> R<()> {
        for n in root.descendants().filter(|n| n.is_element()) {
            let tag = n.tag_name().name();
            if tag == "ref" || tag == "alias" || tag == "default" || n == root {
                continue;
            }
            if let Some(id) = self.attr(n, "id")? {
                if let Some(prev) = self.ids.get(&id) {
                    let (l, c) = self.pos(*prev);
                    return self.fail(
                        n,
                        format!("duplicate id '{id}' (first used at line {l}:{c})"),
                    );
                }
                self.ids.insert(id, n);
            }
        }
        for n in root
            .children()
            .filter(|n| n.is_element() && n.tag_name().name() == "alias")
        {
            self.check_attrs(n, &["id", "as"])?;
            let src = self.req_attr(n, "id")?;
            let dst = self.req_attr(n, "as")?;
            let target = *self
                .ids
                .get(&src)
                .ok_or_else(|| self.err(n, format!("unknown id '{src}'")))?;
            if self.ids.contains_key(&dst) {
                return self.fail(n, format!("duplicate id '{dst}'"));
            }
            self.ids.insert(dst, target);
        }
        Ok(())
    }

    // --- sensor ----------------------------------------------------------

    fn sensor(&mut self, node: Node<'a, 'a>) -> R<Camera> {
        let ty = self.req_attr(node, "type")?;
        if ty != "perspective" {
            return self.fail(
                node,
                format!("unsupported sensor type '{ty}' (supported: perspective)"),
            );
        }
        let obj = self.object(node)?;
        let to_world = match self.get_transform(&obj, "to_world")? {
            None => Transform::IDENTITY,
            Some((t, tnode)) => {
                // Mitsuba's perspective sensor: "Scale factors in the
                // camera-to-world transformation are not allowed!"
                let scaled = (0..3).any(|j| {
                    let n2: f64 = (0..3).map(|i| t.m[i][j] * t.m[i][j]).sum();
                    (n2 - 1.0).abs() > 1e-3
                });
                if scaled {
                    return self.fail(
                        tnode,
                        "the camera's to_world must not scale (Mitsuba rejects it too)",
                    );
                }
                t
            }
        };
        let fov_given = self.get_float(&obj, "fov")?;
        let focal = self.get_string(&obj, "focal_length")?;
        let axis_given = self.get_string(&obj, "fov_axis")?;
        let (fov, fov_axis) = match (fov_given, focal) {
            (Some(_), Some(_)) => {
                return self.fail(node, "give either 'fov' or 'focal_length', not both");
            }
            (Some(fov), None) => {
                let axis = match axis_given
                    .as_deref()
                    .map(|s| s.trim().to_lowercase())
                    .as_deref()
                {
                    None | Some("x") => FovAxis::X,
                    Some("y") => FovAxis::Y,
                    Some("smaller") => FovAxis::Smaller,
                    Some("larger") => FovAxis::Larger,
                    Some("diagonal") => FovAxis::Diagonal,
                    Some(other) => {
                        let p = obj.find("fov_axis").expect("present");
                        return self.fail(
                            p.node,
                            format!(
                                "fov_axis '{other}' is not one of x, y, smaller, larger, diagonal"
                            ),
                        );
                    }
                };
                (fov, axis)
            }
            (None, focal) => {
                if let Some(p) = axis_given.and_then(|_| obj.find("fov_axis")) {
                    return self.fail(
                        p.node,
                        "fov_axis needs 'fov' (with focal_length the axis is the diagonal)",
                    );
                }
                // Mitsuba (src/render/sensor.cpp parse_fov): a 35 mm film
                // equivalent focal length, default 50mm, over the diagonal.
                let f = focal.unwrap_or_else(|| "50mm".into());
                let mm = f.trim().strip_suffix("mm").unwrap_or(f.trim());
                let value: f64 = match mm.trim().parse::<f64>() {
                    Ok(v) if v > 0.0 && v.is_finite() => v,
                    _ => {
                        return self.fail(
                            node,
                            format!("cannot read focal_length '{f}' (expected e.g. 50mm)"),
                        );
                    }
                };
                let fov = 2.0
                    * ((36.0f64 * 36.0 + 24.0 * 24.0).sqrt() / (2.0 * value))
                        .atan()
                        .to_degrees();
                (fov, FovAxis::Diagonal)
            }
        };
        if !(fov > 0.0 && fov < 180.0) {
            return self.fail(
                node,
                format!("the field of view must be between 0 and 180 degrees, not {fov}"),
            );
        }
        let near_clip = self.get_float(&obj, "near_clip")?.unwrap_or(1e-2);
        let far_clip = self.get_float(&obj, "far_clip")?.unwrap_or(1e4);
        if near_clip <= 0.0 {
            return self.fail(node, "near_clip must be greater than zero");
        }
        if near_clip >= far_clip {
            return self.fail(node, "near_clip must be smaller than far_clip");
        }
        for key in ["principal_point_offset_x", "principal_point_offset_y"] {
            if let Some(v) = self.get_float(&obj, key)?
                && v != 0.0
            {
                let p = obj.find(key).expect("present");
                return self.fail(p.node, "a principal point offset is not supported");
            }
        }
        obj.accept(&["focus_distance", "shutter_open", "shutter_close"]);
        self.finish(
            &obj,
            "to_world, fov, fov_axis, focal_length, near_clip, far_clip, focus_distance, shutter_open, shutter_close",
        )?;

        let (mut width, mut height, mut spp) = (768usize, 576usize, 4u32);
        let (mut film_seen, mut sampler_seen) = (false, false);
        for c in obj.nested.iter().copied() {
            let c = self.resolve(c)?;
            match c.tag_name().name() {
                "film" if !film_seen => {
                    film_seen = true;
                    (width, height) = self.film(c)?;
                }
                "sampler" if !sampler_seen => {
                    sampler_seen = true;
                    spp = self.sampler(c)?;
                }
                "film" | "sampler" => return self.fail(c, "the sensor already has one"),
                _ => return self.fail(c, "a <sensor> may only contain a <film> and a <sampler>"),
            }
        }
        Ok(Camera {
            to_world,
            fov,
            fov_axis,
            near_clip: near_clip as f32,
            width,
            height,
            samples_per_pixel: spp,
        })
    }

    fn film(&mut self, node: Node<'a, 'a>) -> R<(usize, usize)> {
        let ty = self.req_attr(node, "type")?;
        if ty != "hdrfilm" {
            return self.fail(
                node,
                format!("unsupported film type '{ty}' (supported: hdrfilm)"),
            );
        }
        let obj = self.object(node)?;
        let mut size = [768usize, 576];
        for (k, key) in ["width", "height"].iter().enumerate() {
            if let Some(v) = self.get_int(&obj, key)? {
                if v <= 0 || v > 1 << 20 {
                    let p = obj.find(key).expect("present");
                    return self.fail(p.node, format!("the film {key} must be positive, not {v}"));
                }
                size[k] = v as usize;
            }
        }
        // A crop window equal to the whole film is harmless; any other is not supported.
        let crop = [
            ("crop_offset_x", 0),
            ("crop_offset_y", 0),
            ("crop_width", size[0] as i64),
            ("crop_height", size[1] as i64),
        ];
        for (key, whole) in crop {
            if let Some(v) = self.get_int(&obj, key)?
                && v != whole
            {
                let p = obj.find(key).expect("present");
                return self.fail(p.node, "cropping is not supported; render the whole film");
            }
        }
        obj.accept(&[
            "pixel_format",
            "component_format",
            "file_format",
            "sample_border",
            "banner",
            "high_quality_edges",
        ]);
        self.finish(
            &obj,
            "width, height, pixel_format, component_format, file_format, sample_border",
        )?;
        let mut filter_seen = false;
        for c in obj.nested.iter().copied() {
            let c = self.resolve(c)?;
            if c.tag_name().name() != "rfilter" || filter_seen {
                return self.fail(c, "a <film> may only contain one <rfilter>");
            }
            filter_seen = true;
            self.rfilter(c)?;
        }
        Ok((size[0], size[1]))
    }

    fn rfilter(&mut self, node: Node<'a, 'a>) -> R<()> {
        let ty = self.req_attr(node, "type")?;
        let obj = self.object(node)?;
        if let Some(c) = obj.nested.first() {
            return self.fail(*c, "an <rfilter> has no nested objects");
        }
        match ty.as_str() {
            "box" => {
                let radius = self.get_float(&obj, "radius")?;
                self.finish(&obj, "radius")?;
                if let Some(r) = radius
                    && r != 0.5
                {
                    self.warn(
                        node,
                        format!(
                            "ppm-drive jitters over the pixel (a box of radius 0.5), not radius {r}"
                        ),
                    );
                }
            }
            "gaussian" | "tent" | "mitchell" | "catmullrom" | "lanczos" => {
                obj.accept(&["stddev", "radius", "B", "C", "lobes"]);
                self.finish(&obj, "stddev, radius, B, C, lobes")?;
                self.warn(
                    node,
                    format!("ppm-drive uses box jitter over each pixel, not the '{ty}' filter"),
                );
            }
            _ => {
                return self.fail(
                    node,
                    format!("unknown rfilter type '{ty}' (known: box, tent, gaussian, mitchell, catmullrom, lanczos)"),
                );
            }
        }
        Ok(())
    }

    fn sampler(&mut self, node: Node<'a, 'a>) -> R<u32> {
        let obj = self.object(node)?;
        if let Some(c) = obj.nested.first() {
            return self.fail(*c, "a <sampler> has no nested objects");
        }
        let spp = self.get_int(&obj, "sample_count")?.unwrap_or(4);
        if spp <= 0 || spp > u32::MAX as i64 {
            let p = obj.find("sample_count").expect("present");
            return self.fail(p.node, format!("sample_count must be positive, not {spp}"));
        }
        obj.accept(&["seed"]);
        self.warn_unused(&obj);
        Ok(spp as u32)
    }

    // --- integrator ------------------------------------------------------

    fn integrator(&mut self, node: Node<'a, 'a>) -> R<PathLimits> {
        let obj = self.object(node)?;
        let mut inner = Vec::new();
        for c in obj.nested.iter().copied() {
            let c = self.resolve(c)?;
            if c.tag_name().name() != "integrator" {
                return self.fail(c, "an <integrator> may only contain other integrators");
            }
            inner.push(c);
        }
        let max_depth = self.get_int(&obj, "max_depth")?.unwrap_or(-1);
        let rr_depth = self.get_int(&obj, "rr_depth")?.unwrap_or(5);
        // Mitsuba (src/render/integrator.cpp): max_depth is -1 or >= 0, rr_depth > 0.
        if max_depth < -1 || max_depth > u32::MAX as i64 {
            let p = obj.find("max_depth").expect("present");
            return self.fail(
                p.node,
                format!("max_depth must be -1 (unbounded) or >= 0, not {max_depth}"),
            );
        }
        if rr_depth <= 0 || rr_depth > u32::MAX as i64 {
            let p = obj.find("rr_depth").expect("present");
            return self.fail(
                p.node,
                format!("rr_depth must be greater than zero, not {rr_depth}"),
            );
        }
        if self.get_bool(&obj, "hide_emitters")? == Some(true) {
            let p = obj.find("hide_emitters").expect("present");
            return self.fail(p.node, "hide_emitters is not supported");
        }
        obj.accept(&["samples_per_pass", "timeout"]);
        self.warn_unused(&obj);
        match inner.as_slice() {
            [] => Ok(PathLimits {
                max_depth: if max_depth < 0 {
                    None
                } else {
                    Some(max_depth as u32)
                },
                rr_depth: rr_depth as u32,
            }),
            // aov, moment, ...: the innermost integrator traces the paths
            [one] => self.integrator(*one),
            [_, second, ..] => self.fail(
                *second,
                "more than one nested integrator; ppm-drive cannot tell whose max_depth to use",
            ),
        }
    }

    // --- BSDFs -----------------------------------------------------------

    fn bsdf(&mut self, node: Node<'a, 'a>) -> R<Bsdf> {
        let ty = self.req_attr(node, "type")?;
        if UNSUPPORTED_BSDFS.contains(&ty.as_str()) {
            return self.fail(
                node,
                format!("unsupported BSDF type '{ty}' (supported: {SUPPORTED_BSDFS}); rough, glossy and layered BSDFs are not supported yet"),
            );
        }
        if ![
            "diffuse",
            "conductor",
            "dielectric",
            "thindielectric",
            "twosided",
        ]
        .contains(&ty.as_str())
        {
            return self.fail(
                node,
                format!("unknown BSDF type '{ty}' (supported: {SUPPORTED_BSDFS})"),
            );
        }
        let obj = self.object(node)?;
        if ty != "twosided"
            && let Some(c) = obj.nested.first()
        {
            return self.fail(*c, format!("a '{ty}' BSDF has no nested objects"));
        }
        let kind = match ty.as_str() {
            "diffuse" => {
                let reflectance = self.get_rgb(&obj, "reflectance", 0.5, true)?;
                self.finish(&obj, "reflectance")?;
                BsdfKind::Diffuse { reflectance }
            }
            "conductor" => {
                let specular_reflectance = self.get_rgb(&obj, "specular_reflectance", 1.0, true)?;
                let material = self.get_string(&obj, "material")?;
                let has_eta_k = obj.props.iter().any(|p| p.name == "eta" || p.name == "k");
                // Mitsuba (src/bsdfs/conductor.cpp): material defaults to
                // "none"; then eta defaults to 0 and k to 1, a perfect mirror.
                match material.as_deref() {
                    None | Some("none") => {}
                    Some(m) if has_eta_k => {
                        let p = obj.find("material").expect("present");
                        return self.fail(
                            p.node,
                            format!("give either material '{m}' or eta/k, not both"),
                        );
                    }
                    Some(m) => {
                        let p = obj.find("material").expect("present");
                        return self.fail(
                            p.node,
                            format!("named conductor materials ('{m}') are not supported; give eta and k as <rgb>"),
                        );
                    }
                }
                let eta_k = if has_eta_k {
                    Some((
                        self.get_rgb(&obj, "eta", 0.0, true)?,
                        self.get_rgb(&obj, "k", 1.0, true)?,
                    ))
                } else {
                    None
                };
                self.finish(&obj, "material, eta, k, specular_reflectance")?;
                BsdfKind::Conductor {
                    specular_reflectance,
                    eta_k,
                }
            }
            "dielectric" | "thindielectric" => {
                // Mitsuba (src/bsdfs/dielectric.cpp): int_ior "bk7", ext_ior "air".
                let int_ior = self.get_ior(&obj, "int_ior", "bk7")?;
                let ext_ior = self.get_ior(&obj, "ext_ior", "air")?;
                let specular_reflectance = self.get_rgb(&obj, "specular_reflectance", 1.0, true)?;
                let specular_transmittance =
                    self.get_rgb(&obj, "specular_transmittance", 1.0, true)?;
                self.finish(
                    &obj,
                    "int_ior, ext_ior, specular_reflectance, specular_transmittance",
                )?;
                let eta = (int_ior / ext_ior) as f32;
                if ty == "dielectric" {
                    BsdfKind::Dielectric {
                        eta,
                        specular_reflectance,
                        specular_transmittance,
                    }
                } else {
                    BsdfKind::ThinDielectric {
                        eta,
                        specular_reflectance,
                        specular_transmittance,
                    }
                }
            }
            _ => {
                self.finish(&obj, "one nested BSDF")?;
                let inner = match obj.nested.as_slice() {
                    [] => return self.fail(node, "a twosided BSDF needs one nested BSDF"),
                    [one] => *one,
                    [_, second, ..] => {
                        return self
                            .fail(*second, "different front and back BSDFs are not supported");
                    }
                };
                let inner = self.resolve(inner)?;
                if inner.tag_name().name() != "bsdf" {
                    return self.fail(inner, "a twosided BSDF can only contain a BSDF");
                }
                let b = self.bsdf(inner)?;
                if matches!(
                    b.kind,
                    BsdfKind::Dielectric { .. } | BsdfKind::ThinDielectric { .. }
                ) {
                    // Mitsuba (src/bsdfs/twosided.cpp): "Only materials without
                    // a transmission component can be nested!"
                    return self.fail(
                        node,
                        "twosided cannot wrap a dielectric (it transmits; Mitsuba rejects it too)",
                    );
                }
                return Ok(Bsdf {
                    kind: b.kind,
                    two_sided: true,
                });
            }
        };
        Ok(Bsdf {
            kind,
            two_sided: false,
        })
    }

    // --- emitters --------------------------------------------------------

    fn emitter(&mut self, node: Node<'a, 'a>) -> R<Light> {
        let ty = self.req_attr(node, "type")?;
        if ENV_EMITTERS.contains(&ty.as_str()) {
            return self.fail(node, "environment emitters are not supported");
        }
        if ty == "area" {
            return self.fail(node, "an area emitter must be nested inside a <shape>");
        }
        if !["point", "spot", "directional"].contains(&ty.as_str()) {
            return self.fail(
                node,
                format!(
                    "unsupported emitter type '{ty}' (supported: area, point, spot, directional)"
                ),
            );
        }
        let obj = self.object(node)?;
        if let Some(c) = obj.nested.first() {
            return self.fail(*c, "an emitter has no nested objects here");
        }
        let to_world = self.get_transform(&obj, "to_world")?;
        let light = match ty.as_str() {
            "point" => {
                let intensity = self.get_rgb(&obj, "intensity", 1.0, true)?;
                let position = match (self.get_xyz(&obj, "position")?, to_world) {
                    (Some(_), Some(_)) => {
                        return self.fail(node, "give either 'position' or 'to_world', not both");
                    }
                    (Some(p), None) => vec3(p[0] as f32, p[1] as f32, p[2] as f32),
                    (None, t) => t.map_or(Transform::IDENTITY, |t| t.0).point(Vec3::ZERO),
                };
                self.finish(&obj, "position, to_world, intensity")?;
                Light::Point {
                    position,
                    intensity,
                }
            }
            "spot" => {
                let intensity = self.get_rgb(&obj, "intensity", 1.0, true)?;
                // Mitsuba (src/emitters/spot.cpp): cutoff 20°, beam = cutoff·3/4.
                let cutoff = self.get_float(&obj, "cutoff_angle")?.unwrap_or(20.0);
                let beam = self
                    .get_float(&obj, "beam_width")?
                    .unwrap_or(cutoff * 3.0 / 4.0);
                self.finish(&obj, "to_world, intensity, cutoff_angle, beam_width")?;
                if !(cutoff > 0.0 && cutoff <= 180.0) {
                    return self.fail(
                        node,
                        format!("cutoff_angle must be in (0, 180] degrees, not {cutoff}"),
                    );
                }
                if !(beam >= 0.0 && beam <= cutoff) {
                    return self.fail(
                        node,
                        format!(
                            "beam_width ({beam}) must be between 0 and cutoff_angle ({cutoff})"
                        ),
                    );
                }
                Light::Spot {
                    to_world: to_world.map_or(Transform::IDENTITY, |t| t.0),
                    intensity,
                    cutoff_angle: cutoff.to_radians() as f32,
                    beam_width: beam.to_radians() as f32,
                }
            }
            _ => {
                let irradiance = self.get_rgb(&obj, "irradiance", 1.0, true)?;
                let d = match (self.get_xyz(&obj, "direction")?, to_world) {
                    (Some(_), Some(_)) => {
                        return self.fail(node, "give either 'direction' or 'to_world', not both");
                    }
                    (Some(d), None) => vec3(d[0] as f32, d[1] as f32, d[2] as f32),
                    // Mitsuba (src/emitters/directional.cpp): local +z
                    (None, t) => t
                        .map_or(Transform::IDENTITY, |t| t.0)
                        .vector(vec3(0.0, 0.0, 1.0)),
                };
                self.finish(&obj, "direction, to_world, irradiance")?;
                if d.length() <= 0.0 || !d.is_finite() {
                    return self.fail(node, "the direction is zero");
                }
                Light::Directional {
                    direction: d.normalize(),
                    irradiance,
                }
            }
        };
        Ok(light)
    }

    // --- shapes ----------------------------------------------------------

    fn shape(&mut self, node: Node<'a, 'a>) -> R<Shape> {
        let ty = self.req_attr(node, "type")?;
        if !["rectangle", "cube", "disk", "sphere", "obj", "ply"].contains(&ty.as_str()) {
            return self.fail(
                node,
                format!("unsupported shape type '{ty}' (supported: {SUPPORTED_SHAPES})"),
            );
        }
        let obj = self.object(node)?;
        let to_world = self.to_world(&obj)?;
        let mut flip_normals = self.get_bool(&obj, "flip_normals")?.unwrap_or(false);

        let mut bsdf = None;
        let mut emission = None;
        for c in obj.nested.iter().copied() {
            let target = self.resolve(c)?;
            match target.tag_name().name() {
                "bsdf" => {
                    if bsdf.is_some() {
                        return self.fail(c, "the shape already has a BSDF");
                    }
                    bsdf = Some(self.bsdf(target)?);
                }
                "emitter" if c == target => {
                    if emission.is_some() {
                        return self.fail(c, "the shape already has an emitter");
                    }
                    emission = Some(self.area_emitter(c)?);
                }
                _ => return self.fail(
                    c,
                    "a <shape> may only contain a <bsdf> (or a <ref> to one) and an area <emitter>",
                ),
            }
        }

        let geometry = match ty.as_str() {
            "sphere" => {
                let center = self.get_xyz(&obj, "center")?.unwrap_or([0.0; 3]);
                let radius = self.get_float(&obj, "radius")?.unwrap_or(1.0);
                self.finish(&obj, "center, radius, to_world, flip_normals")?;
                // Mitsuba (src/shapes/sphere.cpp): to_world · translate(center) · scale(radius)
                let t = to_world
                    .then_after(&Transform::translate(center))
                    .then_after(&Transform::scale([radius; 3]));
                let col = |j: usize| [t.m[0][j], t.m[1][j], t.m[2][j]];
                let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
                let (c0, c1, c2) = (col(0), col(1), col(2));
                let l = [dot(c0, c0).sqrt(), dot(c1, c1).sqrt(), dot(c2, c2).sqrt()];
                let tol = 1e-4 * l[0];
                let similar = l.iter().all(|&x| (x - l[0]).abs() <= tol)
                    && [dot(c0, c1), dot(c0, c2), dot(c1, c2)]
                        .iter()
                        .all(|d| d.abs() <= tol * l[0]);
                if l[0] <= 0.0 || !l[0].is_finite() {
                    return self.fail(node, "the sphere has zero radius");
                }
                if !similar {
                    return self.fail(
                        node,
                        "to_world scales the sphere non-uniformly (or shears it); only uniform scale, rotation and translation are supported",
                    );
                }
                if t.det3() < 0.0 {
                    // mirror or negative radius: Mitsuba flips the normals
                    flip_normals = !flip_normals;
                }
                Geometry::Sphere {
                    center: t.point(Vec3::ZERO),
                    radius: l[0] as f32,
                }
            }
            "obj" | "ply" => {
                let Some(filename) = self.get_string(&obj, "filename")? else {
                    return self.fail(node, "missing property 'filename'");
                };
                let face_normals = self.get_bool(&obj, "face_normals")?.unwrap_or(false);
                obj.accept(&["flip_tex_coords"]);
                self.finish(
                    &obj,
                    "filename, face_normals, flip_tex_coords, to_world, flip_normals",
                )?;
                let path = if Path::new(&filename).is_absolute() {
                    PathBuf::from(&filename)
                } else {
                    self.dir.join(&filename)
                };
                if !path.is_file() {
                    return self.fail(
                        node,
                        format!(
                            "mesh file '{filename}' not found (looked for {})",
                            path.display()
                        ),
                    );
                }
                let raw = if ty == "obj" {
                    mesh::load_obj(&path)
                } else {
                    mesh::load_ply(&path)
                }
                .map_err(|e| self.err(node, format!("{}: {e}", path.display())))?;
                Geometry::Mesh(self.world_mesh(node, raw, &to_world, face_normals, true)?)
            }
            builtin => {
                self.finish(&obj, "to_world, flip_normals")?;
                let local = match builtin {
                    "rectangle" => rectangle(),
                    "cube" => cube(),
                    _ => disk(),
                };
                Geometry::Mesh(self.world_mesh(node, local, &to_world, true, false)?)
            }
        };
        Ok(Shape {
            geometry,
            bsdf: bsdf.unwrap_or(Bsdf {
                kind: BsdfKind::Diffuse {
                    reflectance: Vec3::splat(0.5),
                },
                two_sided: false,
            }),
            emission,
            flip_normals,
            origin: self.origin(node),
        })
    }

    fn area_emitter(&mut self, node: Node<'a, 'a>) -> R<Rgb> {
        let ty = self.req_attr(node, "type")?;
        if ty != "area" {
            return self.fail(
                node,
                format!("only 'area' emitters can be nested in a shape, not '{ty}'"),
            );
        }
        let obj = self.object(node)?;
        if let Some(c) = obj.nested.first() {
            return self.fail(*c, "an area emitter has no nested objects");
        }
        if let Some(p) = obj.find("to_world") {
            // Mitsuba (src/emitters/area.cpp) rejects it the same way.
            return self.fail(
                p.node,
                "an area emitter takes the shape's transform; it has no to_world",
            );
        }
        // Mitsuba (src/emitters/area.cpp): radiance defaults to 1.
        let radiance = self.get_rgb(&obj, "radiance", 1.0, true)?;
        self.finish(&obj, "radiance")?;
        Ok(radiance)
    }

    /// Object space to world space: positions by `point`, file normals by
    /// `normal` (renormalised), winding reversed for mirrors, degenerate
    /// triangles dropped, and — for files without normals unless
    /// `face_normals` — Mitsuba's angle-weighted vertex normals.
    fn world_mesh(
        &mut self,
        node: Node,
        mut m: Mesh,
        t: &Transform,
        face_normals: bool,
        file: bool,
    ) -> R<Mesh> {
        if m.triangles.is_empty() {
            return self.fail(node, "the mesh has no faces");
        }
        for (i, p) in m.positions.iter_mut().enumerate() {
            *p = t.point(*p);
            if !p.is_finite() {
                return self.fail(node, format!("vertex {i} is not finite after to_world"));
            }
        }
        m.normals = match m.normals.take() {
            Some(_) if face_normals => None,
            Some(ns) => {
                let Some(inv) = t.inverse() else {
                    return self.fail(
                        node,
                        "to_world is singular, so the mesh normals cannot be transformed",
                    );
                };
                // normals go by the inverse transpose (as Transform::normal,
                // with the inverse computed once)
                let m = inv.m;
                let mut out = Vec::with_capacity(ns.len());
                for (i, n) in ns.into_iter().enumerate() {
                    let v = [n.x as f64, n.y as f64, n.z as f64];
                    let r: [f64; 3] = std::array::from_fn(|j| (0..3).map(|k| m[k][j] * v[k]).sum());
                    let w = vec3(r[0] as f32, r[1] as f32, r[2] as f32).normalize();
                    if !w.is_finite() {
                        return self.fail(
                            node,
                            format!("the normal of vertex {i} is zero or not finite"),
                        );
                    }
                    out.push(w);
                }
                Some(out)
            }
            None => None,
        };
        if t.det3() < 0.0 {
            for tri in &mut m.triangles {
                tri.swap(1, 2);
            }
        }
        let before = m.triangles.len();
        let pos = &m.positions;
        m.triangles.retain(|&[a, b, c]| {
            let (p0, p1, p2) = (pos[a as usize], pos[b as usize], pos[c as usize]);
            let n = (p1 - p0).cross(p2 - p0);
            n.length_squared() > 0.0 && n.is_finite()
        });
        let dropped = before - m.triangles.len();
        if m.triangles.is_empty() {
            return self.fail(
                node,
                format!("all {before} triangles of the mesh are degenerate (zero area)"),
            );
        }
        if dropped > 0 {
            self.warn(
                node,
                format!("dropped {dropped} degenerate (zero-area) triangles of {before}"),
            );
        }
        if file && !face_normals && m.normals.is_none() {
            m.normals = Some(vertex_normals(&m));
        }
        Ok(m)
    }
}

// ---------------------------------------------------------------------------
// Built-in shapes (object space)
// ---------------------------------------------------------------------------

/// Mitsuba's rectangle: [-1, 1]² in the z = 0 plane, normal +z.
fn rectangle() -> Mesh {
    Mesh {
        positions: vec![
            vec3(-1.0, -1.0, 0.0),
            vec3(1.0, -1.0, 0.0),
            vec3(1.0, 1.0, 0.0),
            vec3(-1.0, 1.0, 0.0),
        ],
        normals: None,
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    }
}

/// Mitsuba's cube: [-1, 1]³, outward-facing, 12 triangles, flat.
fn cube() -> Mesh {
    // corner k has x = +1 if k & 1, y = +1 if k & 2, z = +1 if k & 4
    let positions = (0..8)
        .map(|k| {
            let s = |bit: u32| if k & bit != 0 { 1.0 } else { -1.0 };
            vec3(s(1), s(2), s(4))
        })
        .collect();
    // each face counter-clockwise seen from outside
    let faces = [
        [1, 3, 7, 5],
        [0, 4, 6, 2],
        [2, 6, 7, 3],
        [0, 1, 5, 4],
        [4, 5, 7, 6],
        [0, 2, 3, 1],
    ];
    let triangles = faces
        .iter()
        .flat_map(|f| [[f[0], f[1], f[2]], [f[0], f[2], f[3]]])
        .collect();
    Mesh {
        positions,
        normals: None,
        triangles,
    }
}

/// Mitsuba's disk: unit radius in the z = 0 plane, normal +z, as a fan of
/// [`DISK_SEGMENTS`] triangles (Mitsuba's is analytic; the fan's area is
/// π·(1 − 1.0e-4)).
fn disk() -> Mesh {
    let n = DISK_SEGMENTS;
    let mut positions = vec![Vec3::ZERO];
    positions.extend((0..n).map(|i| {
        let (s, c) = (std::f64::consts::TAU * i as f64 / n as f64).sin_cos();
        vec3(c as f32, s as f32, 0.0)
    }));
    let triangles = (0..n as u32)
        .map(|i| [0, i + 1, (i + 1) % n as u32 + 1])
        .collect();
    Mesh {
        positions,
        normals: None,
        triangles,
    }
}

/// Angle-weighted vertex normals (Thürmer & Wüthrich 1998), as Mitsuba's
/// `Mesh::recompute_vertex_normals`. A vertex whose weighted sum vanishes
/// takes the normal of one of its triangles; an unused vertex gets +z.
fn vertex_normals(m: &Mesh) -> Vec<Vec3> {
    let mut sum = vec![Vec3::ZERO; m.positions.len()];
    let mut any = vec![None; m.positions.len()];
    for tri in &m.triangles {
        let p = tri.map(|i| m.positions[i as usize]);
        let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
        for k in 0..3 {
            let a = (p[(k + 1) % 3] - p[k]).normalize();
            let b = (p[(k + 2) % 3] - p[k]).normalize();
            let angle = a.dot(b).clamp(-1.0, 1.0).acos();
            let v = tri[k] as usize;
            if angle.is_finite() {
                sum[v] += n * angle;
            }
            any[v].get_or_insert(n);
        }
    }
    sum.iter()
        .zip(any)
        .map(|(&s, fallback)| {
            let n = s.normalize();
            if n.is_finite() {
                n
            } else {
                fallback.unwrap_or(vec3(0.0, 0.0, 1.0))
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SENSOR: &str = r#"<sensor type="perspective"><float name="fov" value="45"/></sensor>"#;
    const LIGHT: &str =
        r#"<emitter type="point"><point name="position" value="0, 0, 5"/></emitter>"#;
    const RECT: &str = r#"<shape type="rectangle"/>"#;

    fn load_in(dir: &Path, xml: &str, defines: &[(&str, &str)]) -> Result<Scene, SceneError> {
        let defines: Vec<(String, String)> = defines
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        load_scene_str(xml, "scene.xml", dir, &defines)
    }

    fn load(xml: &str) -> Result<Scene, SceneError> {
        load_in(Path::new("."), xml, &[])
    }

    /// A scene with a sensor, a point light and `body`.
    fn with(body: &str) -> String {
        format!("<scene version=\"3.0.0\">\n{SENSOR}\n{LIGHT}\n{body}\n</scene>\n")
    }

    fn ok(body: &str) -> Scene {
        load(&with(body)).unwrap_or_else(|e| panic!("{e}"))
    }

    /// The error for `xml`, checking it is one line and starts `scene.xml:`.
    fn fails(xml: &str) -> SceneError {
        let e = load(xml).expect_err("the scene should not load");
        let s = e.to_string();
        assert!(s.starts_with("scene.xml:") && !s.contains('\n'), "{s}");
        e
    }

    fn fails_with(body: &str, needle: &str) -> SceneError {
        let e = fails(&with(body));
        assert!(
            e.to_string().contains(needle),
            "expected '{needle}' in: {e}"
        );
        e
    }

    /// The 1-based line of the first line of `xml` containing `needle`.
    fn line_of(xml: &str, needle: &str) -> u32 {
        xml.lines()
            .position(|l| l.contains(needle))
            .expect("needle in xml") as u32
            + 1
    }

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).length() < 1e-5
    }

    fn mesh(s: &Shape) -> &Mesh {
        match &s.geometry {
            Geometry::Mesh(m) => m,
            g => panic!("not a mesh: {g:?}"),
        }
    }

    fn winding_normal(m: &Mesh, t: [u32; 3]) -> Vec3 {
        let p = t.map(|i| m.positions[i as usize]);
        (p[1] - p[0]).cross(p[2] - p[0])
    }

    #[test]
    fn minimal_scene_takes_mitsuba_defaults() {
        let xml = with(RECT);
        let s = load(&xml).unwrap();
        let c = &s.camera;
        assert_eq!(
            (c.fov, c.fov_axis, c.width, c.height, c.samples_per_pixel),
            (45.0, FovAxis::X, 768, 576, 4)
        );
        assert_eq!(c.near_clip, 1e-2);
        assert_eq!(c.to_world, Transform::IDENTITY);
        assert_eq!(
            s.limits,
            PathLimits {
                max_depth: None,
                rr_depth: 5
            }
        );
        assert_eq!(s.shapes.len(), 1);
        let sh = &s.shapes[0];
        assert_eq!(
            sh.bsdf,
            Bsdf {
                kind: BsdfKind::Diffuse {
                    reflectance: Vec3::splat(0.5)
                },
                two_sided: false
            }
        );
        assert_eq!((sh.emission, sh.flip_normals), (None, false));
        assert_eq!(
            sh.origin,
            format!("scene.xml:{}", line_of(&xml, "rectangle"))
        );
        assert_eq!(
            s.lights,
            vec![Light::Point {
                position: vec3(0.0, 0.0, 5.0),
                intensity: Vec3::ONE
            }]
        );
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    }

    #[test]
    fn sensor_film_sampler_and_filter() {
        let xml = r#"<scene version="3.0.0">
            <sensor type="perspective">
                <float name="fov" value="30"/>
                <string name="fov_axis" value="smaller"/>
                <float name="near_clip" value="0.5"/>
                <float name="far_clip" value="100"/>
                <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
                <film type="hdrfilm">
                    <integer name="width" value="64"/><integer name="height" value="32"/>
                    <string name="pixel_format" value="rgb"/>
                    <rfilter type="gaussian"><float name="stddev" value="0.3"/></rfilter>
                </film>
                <sampler type="independent"><integer name="sample_count" value="16"/><integer name="seed" value="3"/></sampler>
            </sensor>
            <shape type="rectangle"><emitter type="area"/></shape>
        </scene>"#;
        let s = load(xml).unwrap();
        let c = &s.camera;
        assert_eq!(
            (c.fov, c.fov_axis, c.width, c.height, c.samples_per_pixel),
            (30.0, FovAxis::Smaller, 64, 32, 16)
        );
        assert_eq!(c.near_clip, 0.5);
        assert!(close(c.to_world.point(Vec3::ZERO), vec3(0.0, 0.0, 5.0)));
        assert!(close(
            c.to_world.vector(vec3(0.0, 0.0, 1.0)),
            vec3(0.0, 0.0, -1.0)
        ));
        assert_eq!(s.warnings.len(), 1);
        assert!(
            s.warnings[0].contains("box jitter") && s.warnings[0].contains("gaussian"),
            "{:?}",
            s.warnings
        );
        // the area emitter counts as the light; radiance defaults to 1
        assert_eq!(s.shapes[0].emission, Some(Vec3::ONE));
        assert!(s.lights.is_empty());
    }

    #[test]
    fn focal_length_and_fov_axes() {
        let scene =
            |sensor: &str| format!("<scene version=\"3.0.0\">{sensor}{LIGHT}{RECT}</scene>");
        // no fov: focal_length 50mm over the 36x24 mm diagonal
        let s = load(&scene(r#"<sensor type="perspective"/>"#)).unwrap();
        let want = 2.0 * (1872f64.sqrt() / 100.0).atan().to_degrees();
        assert!((s.camera.fov - want).abs() < 1e-9 && s.camera.fov_axis == FovAxis::Diagonal);
        assert!((s.camera.fov - 46.79).abs() < 0.01, "{}", s.camera.fov);
        let s = load(&scene(
            r#"<sensor type="perspective"><string name="focal_length" value="35mm"/></sensor>"#,
        ))
        .unwrap();
        assert!((s.camera.fov - 2.0 * (1872f64.sqrt() / 70.0).atan().to_degrees()).abs() < 1e-9);
        for (name, axis) in [
            ("x", FovAxis::X),
            ("y", FovAxis::Y),
            ("larger", FovAxis::Larger),
            ("diagonal", FovAxis::Diagonal),
        ] {
            let s = load(&scene(&format!(
                r#"<sensor type="perspective"><float name="fov" value="40"/><string name="fov_axis" value="{name}"/></sensor>"#
            )))
            .unwrap();
            assert_eq!(s.camera.fov_axis, axis);
        }
        let e = fails(&scene(
            r#"<sensor type="perspective"><float name="fov" value="40"/><string name="fov_axis" value="z"/></sensor>"#,
        ));
        assert!(e.message.contains("fov_axis 'z'"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><float name="fov" value="40"/><string name="focal_length" value="20mm"/></sensor>"#,
        ));
        assert!(e.message.contains("not both"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><float name="fov" value="180"/></sensor>"#,
        ));
        assert!(e.message.contains("between 0 and 180"), "{e}");
    }

    #[test]
    fn sensor_errors() {
        let scene =
            |sensor: &str| format!("<scene version=\"3.0.0\">\n{LIGHT}{RECT}\n{sensor}\n</scene>");
        let xml = scene(
            r#"<sensor type="perspective"><film type="hdrfilm"><integer name="width" value="0"/></film></sensor>"#,
        );
        let e = fails(&xml);
        assert!(
            e.message.starts_with("<integer name=\"width\">") && e.message.contains("positive"),
            "{e}"
        );
        assert_eq!(e.line, 3);
        let e = fails(&scene(
            r#"<sensor type="perspective"><film type="hdrfilm"><integer name="height" value="-3"/></film></sensor>"#,
        ));
        assert!(e.message.contains("height must be positive"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><transform name="to_world"><scale value="2"/></transform></sensor>"#,
        ));
        assert!(e.message.contains("must not scale"), "{e}");
        let e = fails(&scene(r#"<sensor type="thinlens"/>"#));
        assert!(
            e.message.contains("unsupported sensor type 'thinlens'"),
            "{e}"
        );
        let e = fails(&scene(
            r#"<sensor type="perspective"><film type="hdrfilm"><integer name="crop_width" value="10"/></film></sensor>"#,
        ));
        assert!(e.message.contains("cropping"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><sampler type="stratified"><integer name="sample_count" value="0"/></sampler></sensor>"#,
        ));
        assert!(e.message.contains("sample_count must be positive"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><float name="near_clip" value="0"/></sensor>"#,
        ));
        assert!(e.message.contains("near_clip"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><float name="fvo" value="30"/></sensor>"#,
        ));
        assert!(e.message.contains("has no property 'fvo'"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><film type="ldrfilm"/></sensor>"#,
        ));
        assert!(e.message.contains("unsupported film type 'ldrfilm'"), "{e}");
        let e = fails(&format!("<scene version=\"3.0.0\">{LIGHT}{RECT}</scene>"));
        assert!(e.message.contains("no <sensor>"), "{e}");
        // a box filter of another radius and unknown sampler properties are warnings
        let s = load(&scene(
            r#"<sensor type="perspective"><film type="hdrfilm"><rfilter type="box"><float name="radius" value="1"/></rfilter></film><sampler type="multijitter"><boolean name="jitter" value="true"/></sampler></sensor>"#,
        ))
        .unwrap();
        assert_eq!(s.warnings.len(), 2, "{:?}", s.warnings);
        assert!(s.warnings.iter().any(|w| w.contains("'jitter'")));
    }

    #[test]
    fn transforms_compose_in_file_order() {
        // scale x2, then rotate 90° about z, then translate z+3
        let s = ok(r#"<shape type="rectangle"><transform name="to_world">
            <scale x="2"/><rotate z="1" angle="90"/><translate value="0, 0, 3"/>
        </transform></shape>"#);
        let m = mesh(&s.shapes[0]);
        // (1,1,0) -> (2,1,0) -> (-1,2,0) -> (-1,2,3); (-1,-1,0) -> (-2,-1,0) -> (1,-2,0) -> (1,-2,3)
        assert!(
            m.positions.iter().any(|&p| close(p, vec3(-1.0, 2.0, 3.0))),
            "{:?}",
            m.positions
        );
        assert!(
            m.positions.iter().any(|&p| close(p, vec3(1.0, -2.0, 3.0))),
            "{:?}",
            m.positions
        );
        assert!(m.positions.iter().all(|p| (p.z - 3.0).abs() < 1e-6));
        for &t in &m.triangles {
            assert!(winding_normal(m, t).normalize().dot(vec3(0.0, 0.0, 1.0)) > 0.999);
        }
        // translate first, then rotate: the rotation moves the translation too
        let s = ok(&format!(
            r#"{RECT}<emitter type="point"><transform name="to_world"><translate x="1"/><rotate value="0 0 1" angle="90"/></transform></emitter>"#
        ));
        let Light::Point { position, .. } = s.lights[1] else {
            panic!()
        };
        assert!(close(position, vec3(0.0, 1.0, 0.0)), "{position:?}");
        // matrix: 16 numbers row-major, or 9 for the linear part
        let s = ok(&format!(
            r#"{RECT}<emitter type="point"><transform name="to_world"><matrix value="1 0 0 4  0 1 0 5  0 0 1 6  0 0 0 1"/></transform></emitter>
                      <emitter type="point"><transform name="to_world"><matrix value="0 -1 0 1 0 0 0 0 1"/><translate x="1"/></transform></emitter>"#
        ));
        let Light::Point { position: p1, .. } = s.lights[1] else {
            panic!()
        };
        let Light::Point { position: p2, .. } = s.lights[2] else {
            panic!()
        };
        assert!(close(p1, vec3(4.0, 5.0, 6.0)) && close(p2, vec3(1.0, 0.0, 0.0)));
        // lookat without up: a perpendicular up is chosen
        let s = ok(&format!(
            r#"{RECT}<emitter type="spot"><transform name="to_world"><lookat origin="1, 2, 3" target="1, 2, 10"/></transform></emitter>"#
        ));
        let Light::Spot { to_world, .. } = s.lights[1] else {
            panic!()
        };
        assert!(close(
            to_world.vector(vec3(0.0, 0.0, 1.0)),
            vec3(0.0, 0.0, 1.0)
        ));
        assert!(close(to_world.point(Vec3::ZERO), vec3(1.0, 2.0, 3.0)));
        for (body, needle) in [
            (
                r#"<shape type="cube"><transform name="to_world"><matrix value="1 2 3"/></transform></shape>"#,
                "16 or 9",
            ),
            (
                r#"<shape type="cube"><transform name="to_world"><rotate angle="30"/></transform></shape>"#,
                "axis is zero",
            ),
            (
                r#"<shape type="cube"><transform name="to_world"><rotate x="1"/></transform></shape>"#,
                "missing attribute 'angle'",
            ),
            (
                r#"<shape type="cube"><transform name="to_world"><translate value="1 2"/></transform></shape>"#,
                "1 or 3 numbers",
            ),
            (
                r#"<shape type="cube"><transform name="to_world"><translate value="1" x="2"/></transform></shape>"#,
                "can't mix",
            ),
            (
                r#"<shape type="cube"><transform name="to_world"><lookat origin="0,0,0" target="0,0,0"/></transform></shape>"#,
                "coincide",
            ),
            (
                r#"<shape type="cube"><transform name="to_world"><float name="x" value="1"/></transform></shape>"#,
                "may only contain",
            ),
            (
                r#"<shape type="cube"><translate x="1"/></shape>"#,
                "only occur inside a <transform>",
            ),
            (
                r#"<shape type="cube"><transform name="to_world"><translate x="abc"/></transform></shape>"#,
                "'abc' is not a finite number",
            ),
        ] {
            fails_with(body, needle);
        }
    }

    #[test]
    fn parameters_defaults_and_defines() {
        let xml = r#"<scene version="3.0.0">
            <default name="spp" value="8"/>
            <default name="r" value="0.25"/>
            <default name="res" value="100"/>
            <sensor type="perspective"><float name="fov" value="1$spp"/>
                <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$resy"/></film>
                <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler></sensor>
            <emitter type="point"><rgb name="intensity" value="$r, $r, 1"/></emitter>
            <shape type="rectangle"/>
        </scene>"#;
        // $resy has no default: an error naming it, unless defined
        let e = load_in(Path::new("."), xml, &[]).unwrap_err();
        assert!(
            e.message.contains("undefined parameter '$resy'")
                && e.message.starts_with("<integer name=\"height\">"),
            "{e}"
        );
        assert_eq!(e.line, line_of(xml, "$resy"));
        let s = load_in(Path::new("."), xml, &[("resy", "50"), ("spp", "2")]).unwrap();
        assert_eq!(
            (s.camera.width, s.camera.height, s.camera.samples_per_pixel),
            (100, 50, 2)
        );
        // "$spp" embedded in a longer value: "1" + "2"
        assert_eq!(s.camera.fov, 12.0);
        assert_eq!(
            s.lights[0],
            Light::Point {
                position: Vec3::ZERO,
                intensity: vec3(0.25, 0.25, 1.0)
            }
        );
        let s = load_in(Path::new("."), xml, &[("resy", "5"), ("r", "0.5")]).unwrap();
        assert_eq!(s.camera.fov, 18.0);
        assert_eq!(
            s.lights[0],
            Light::Point {
                position: Vec3::ZERO,
                intensity: vec3(0.5, 0.5, 1.0)
            }
        );
        // a define the scene never declares nor uses
        let e = load_in(Path::new("."), xml, &[("resy", "5"), ("spq", "3")]).unwrap_err();
        assert!(e.message.contains("unused parameter 'spq'"), "{e}");
        // a '$' with no name
        let e = fails(&with(
            r#"<shape type="rectangle"><string name="x" value="a$ b"/></shape>"#,
        ));
        assert!(e.message.contains("'$' not followed"), "{e}");
    }

    #[test]
    fn fov_out_of_range_from_a_parameter_is_an_error() {
        let xml = r#"<scene version="3.0.0"><default name="f" value="400"/>
            <sensor type="perspective"><float name="fov" value="$f"/></sensor>"#
            .to_string()
            + LIGHT
            + RECT
            + "</scene>";
        assert!(fails(&xml).message.contains("between 0 and 180"));
    }

    #[test]
    fn ids_refs_and_aliases() {
        let xml = with(
            r#"<bsdf type="conductor" id="mirror"/>
               <bsdf type="twosided" id="paper"><ref id="white"/></bsdf>
               <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.8"/></bsdf>
               <alias id="mirror" as="chrome"/>
               <shape type="cube"><ref id="chrome"/></shape>
               <shape type="cube"><ref name="bsdf" id="paper"/></shape>"#,
        );
        let s = load(&xml).unwrap();
        assert_eq!(
            s.shapes[0].bsdf.kind,
            BsdfKind::Conductor {
                specular_reflectance: Vec3::ONE,
                eta_k: None
            }
        );
        assert_eq!(
            s.shapes[1].bsdf,
            Bsdf {
                kind: BsdfKind::Diffuse {
                    reflectance: Vec3::splat(0.8)
                },
                two_sided: true
            }
        );
        let e = fails_with(
            r#"<shape type="cube"><ref id="nope"/></shape>"#,
            "unknown id 'nope'",
        );
        assert!(e.message.starts_with("<ref>"), "{e}");
        fails_with(
            r#"<bsdf type="diffuse" id="a"/><bsdf type="diffuse" id="a"/>"#,
            "duplicate id 'a'",
        );
        fails_with(
            r#"<emitter type="point" id="l"/><shape type="cube"><ref id="l"/></shape>"#,
            "may only contain a <bsdf>",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="diffuse"/><bsdf type="diffuse"/></shape>"#,
            "already has a BSDF",
        );
    }

    #[test]
    fn property_forms_and_mistakes() {
        let s = ok(
            r#"<shape type="cube"><bsdf type="diffuse"><rgb name="reflectance" value="0.1, 0.2, 0.3"/></bsdf></shape>
                      <shape type="cube"><bsdf type="diffuse"><rgb name="reflectance" value="0.1 0.2 0.3"/></bsdf></shape>
                      <shape type="cube"><bsdf type="diffuse"><rgb name="reflectance" value="0.4"/></bsdf></shape>
                      <shape type="cube"><bsdf type="diffuse"><spectrum name="reflectance" value="0.6"/></bsdf></shape>
                      <shape type="cube"><bsdf type="diffuse"><float name="reflectance" value="0.7"/></bsdf></shape>
                      <shape type="sphere"><point name="center" y="2"/></shape>"#,
        );
        let refl: Vec<Vec3> = s.shapes[..5]
            .iter()
            .map(|sh| match sh.bsdf.kind {
                BsdfKind::Diffuse { reflectance } => reflectance,
                _ => panic!(),
            })
            .collect();
        assert_eq!(refl[0], vec3(0.1, 0.2, 0.3));
        assert_eq!(refl[1], vec3(0.1, 0.2, 0.3));
        assert_eq!(refl[2], Vec3::splat(0.4));
        assert_eq!(refl[3], Vec3::splat(0.6));
        assert_eq!(refl[4], Vec3::splat(0.7));
        assert_eq!(
            s.shapes[5].geometry,
            Geometry::Sphere {
                center: vec3(0.0, 2.0, 0.0),
                radius: 1.0
            }
        );

        let e = fails_with(
            r#"<shape type="sphere"><float name="radus" value="2"/></shape>"#,
            "has no property 'radus'",
        );
        assert!(
            e.message
                .starts_with("<float name=\"radus\">: <shape type=\"sphere\">"),
            "{e}"
        );
        fails_with(
            r#"<shape type="sphere"><string name="radius" value="2"/></shape>"#,
            "'radius' must be a float, not a string",
        );
        fails_with(
            r#"<shape type="sphere"><boolean name="flip_normals" value="yes"/></shape>"#,
            "not a boolean",
        );
        fails_with(
            r#"<shape type="sphere"><integer name="x" value="1.5"/></shape>"#,
            "not an integer",
        );
        fails_with(
            r#"<shape type="sphere"><float name="radius" value="1"/><float name="radius" value="2"/></shape>"#,
            "already set",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="diffuse"><spectrum name="reflectance" value="400:0.5, 500:0.6"/></bsdf></shape>"#,
            "only a constant spectrum",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="diffuse"><rgb name="reflectance" value="1 2"/></bsdf></shape>"#,
            "1 or 3 numbers",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="diffuse"><rgb name="reflectance" value="-1"/></bsdf></shape>"#,
            "negative",
        );
        fails_with(
            r#"<shape type="cube"><float name="radius" value="1" unit="m"/></shape>"#,
            "unexpected attribute 'unit'",
        );
        fails_with(
            r#"<shape type="cube"><float value="1"/></shape>"#,
            "missing attribute 'name'",
        );
        fails_with(
            r#"<shape><float name="radius" value="1"/></shape>"#,
            "missing attribute 'type'",
        );
    }

    #[test]
    fn bsdfs() {
        let kind = |bsdf: &str| -> Bsdf {
            let s = ok(&format!("<shape type=\"cube\">{bsdf}</shape>"));
            s.shapes[0].bsdf.clone()
        };
        let b = kind(
            r#"<bsdf type="conductor"><rgb name="eta" value="0.2, 0.9, 1.1"/><rgb name="k" value="3.9, 2.4, 2.2"/><rgb name="specular_reflectance" value="0.9"/></bsdf>"#,
        );
        assert_eq!(
            b.kind,
            BsdfKind::Conductor {
                specular_reflectance: Vec3::splat(0.9),
                eta_k: Some((vec3(0.2, 0.9, 1.1), vec3(3.9, 2.4, 2.2)))
            }
        );
        // only eta given: k takes Mitsuba's default 1
        let b = kind(
            r#"<bsdf type="conductor"><string name="material" value="none"/><float name="eta" value="2"/></bsdf>"#,
        );
        assert_eq!(
            b.kind,
            BsdfKind::Conductor {
                specular_reflectance: Vec3::ONE,
                eta_k: Some((Vec3::splat(2.0), Vec3::ONE))
            }
        );
        let b = kind(r#"<bsdf type="dielectric"/>"#);
        let BsdfKind::Dielectric {
            eta,
            specular_reflectance,
            specular_transmittance,
        } = b.kind
        else {
            panic!()
        };
        assert!(
            (eta - (1.5046 / 1.000277) as f32).abs() < 1e-7
                && specular_reflectance == Vec3::ONE
                && specular_transmittance == Vec3::ONE
        );
        let b = kind(
            r#"<bsdf type="dielectric"><string name="int_ior" value="Water"/><string name="ext_ior" value="vacuum"/></bsdf>"#,
        );
        assert_eq!(
            b.kind,
            BsdfKind::Dielectric {
                eta: 1.333,
                specular_reflectance: Vec3::ONE,
                specular_transmittance: Vec3::ONE
            }
        );
        let b = kind(
            r#"<bsdf type="thindielectric"><float name="int_ior" value="1.5"/><float name="ext_ior" value="1.25"/><rgb name="specular_transmittance" value="0.5"/></bsdf>"#,
        );
        assert_eq!(
            b.kind,
            BsdfKind::ThinDielectric {
                eta: 1.2,
                specular_reflectance: Vec3::ONE,
                specular_transmittance: Vec3::splat(0.5)
            }
        );
        assert_eq!(lookup_ior("diamond"), Some(2.419));
        assert_eq!(lookup_ior("BK7"), Some(1.5046));
        assert_eq!(IOR_TABLE.len(), 23);
        let b = kind(r#"<bsdf type="twosided"><bsdf type="diffuse"/></bsdf>"#);
        assert!(b.two_sided && matches!(b.kind, BsdfKind::Diffuse { .. }));
        let b = kind(r#"<bsdf type="twosided"><bsdf type="conductor"/></bsdf>"#);
        assert!(b.two_sided && matches!(b.kind, BsdfKind::Conductor { eta_k: None, .. }));

        let xml = with(
            r#"<shape type="cube">
<bsdf type="roughplastic"/></shape>"#,
        );
        let e = fails(&xml);
        let line = line_of(&xml, "roughplastic");
        assert!(
            e.to_string().starts_with(&format!(
                "scene.xml:{line}:1: <bsdf type=\"roughplastic\">: unsupported BSDF type 'roughplastic' (supported: diffuse, conductor, dielectric, thindielectric, twosided)"
            )),
            "{e}"
        );
        assert!(e.message.contains("not supported yet"));
        for ty in [
            "roughconductor",
            "roughdielectric",
            "plastic",
            "principled",
            "blendbsdf",
            "mask",
            "bumpmap",
            "normalmap",
        ] {
            let e = fails_with(
                &format!("<shape type=\"cube\"><bsdf type=\"{ty}\"/></shape>"),
                "not supported yet",
            );
            assert!(e.message.contains(&format!("'{ty}'")));
        }
        fails_with(
            r#"<shape type="cube"><bsdf type="lambert"/></shape>"#,
            "unknown BSDF type 'lambert'",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="twosided"><bsdf type="dielectric"/></bsdf></shape>"#,
            "cannot wrap a dielectric",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="twosided"/></shape>"#,
            "needs one nested BSDF",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="twosided"><bsdf type="diffuse"/><bsdf type="conductor"/></bsdf></shape>"#,
            "different front and back",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="conductor"><string name="material" value="Au"/></bsdf></shape>"#,
            "give eta and k as <rgb>",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="conductor"><string name="material" value="Au"/><rgb name="eta" value="1"/></bsdf></shape>"#,
            "not both",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="dielectric"><string name="int_ior" value="unobtainium"/></bsdf></shape>"#,
            "unknown IOR 'unobtainium'",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="dielectric"><float name="int_ior" value="-1"/></bsdf></shape>"#,
            "must be positive",
        );
        fails_with(
            r#"<shape type="cube"><bsdf type="diffuse"><texture name="reflectance" type="bitmap"/></bsdf></shape>"#,
            "textures are not supported; use an rgb value",
        );
        fails_with(
            r#"<texture type="checkerboard" id="t"/>"#,
            "textures are not supported",
        );
        // an unused top-level BSDF is still checked
        fails_with(r#"<bsdf type="plastic" id="unused"/>"#, "'plastic'");
    }

    #[test]
    fn emitters() {
        let s = ok(&format!(
            r#"{RECT}<emitter type="spot"><rgb name="intensity" value="2"/></emitter>
                      <emitter type="spot"><float name="cutoff_angle" value="40"/><float name="beam_width" value="10"/></emitter>
                      <emitter type="directional"><vector name="direction" value="0, -3, 4"/><rgb name="irradiance" value="3"/></emitter>
                      <emitter type="directional"><transform name="to_world"><rotate x="1" angle="90"/></transform></emitter>
                      <emitter type="point"><spectrum name="intensity" value="7"/><transform name="to_world"><translate y="2"/></transform></emitter>"#
        ));
        let Light::Spot {
            to_world,
            intensity,
            cutoff_angle,
            beam_width,
        } = s.lights[1]
        else {
            panic!()
        };
        assert_eq!(
            (to_world, intensity),
            (Transform::IDENTITY, Vec3::splat(2.0))
        );
        assert!(
            (cutoff_angle - 20f32.to_radians()).abs() < 1e-7
                && (beam_width - 15f32.to_radians()).abs() < 1e-7
        );
        let Light::Spot {
            cutoff_angle,
            beam_width,
            ..
        } = s.lights[2]
        else {
            panic!()
        };
        assert!(
            (cutoff_angle - 40f32.to_radians()).abs() < 1e-7
                && (beam_width - 10f32.to_radians()).abs() < 1e-7
        );
        assert_eq!(
            s.lights[3],
            Light::Directional {
                direction: vec3(0.0, -0.6, 0.8),
                irradiance: Vec3::splat(3.0)
            }
        );
        let Light::Directional {
            direction,
            irradiance,
        } = s.lights[4]
        else {
            panic!()
        };
        assert!(close(direction, vec3(0.0, -1.0, 0.0)) && irradiance == Vec3::ONE);
        assert_eq!(
            s.lights[5],
            Light::Point {
                position: vec3(0.0, 2.0, 0.0),
                intensity: Vec3::splat(7.0)
            }
        );

        let s = ok(
            r#"<shape type="disk"><emitter type="area"><rgb name="radiance" value="1, 2, 3"/></emitter></shape>"#,
        );
        assert_eq!(s.shapes[0].emission, Some(vec3(1.0, 2.0, 3.0)));

        fails_with(
            r#"<emitter type="constant"/>"#,
            "environment emitters are not supported",
        );
        fails_with(
            r#"<emitter type="envmap"><string name="filename" value="a.exr"/></emitter>"#,
            "environment emitters are not supported",
        );
        fails_with(
            r#"<emitter type="area"/>"#,
            "must be nested inside a <shape>",
        );
        fails_with(
            r#"<emitter type="projector"/>"#,
            "unsupported emitter type 'projector'",
        );
        fails_with(
            r#"<shape type="cube"><emitter type="point"/></shape>"#,
            "only 'area' emitters",
        );
        fails_with(
            r#"<shape type="cube"><emitter type="area"><transform name="to_world"/></emitter></shape>"#,
            "no to_world",
        );
        fails_with(
            r#"<emitter type="spot"><float name="cutoff_angle" value="10"/><float name="beam_width" value="20"/></emitter>"#,
            "beam_width",
        );
        fails_with(
            r#"<emitter type="point"><point name="position" value="1"/><transform name="to_world"/></emitter>"#,
            "either 'position' or 'to_world'",
        );
        fails_with(
            r#"<emitter type="directional"><vector name="direction" value="0"/></emitter>"#,
            "direction is zero",
        );
        fails_with(
            r#"<emitter type="point"><rgb name="radiance" value="1"/></emitter>"#,
            "has no property 'radiance'",
        );
        let e = fails(&format!("<scene version=\"3.0.0\">{SENSOR}{RECT}</scene>"));
        assert!(e.message.contains("the scene has no light"), "{e}");
    }

    #[test]
    fn integrators() {
        let limits = |integrator: &str| ok(&format!("{integrator}{RECT}")).limits;
        assert_eq!(
            limits(r#"<integrator type="path"/>"#),
            PathLimits {
                max_depth: None,
                rr_depth: 5
            }
        );
        assert_eq!(
            limits(r#"<integrator type="path"><integer name="max_depth" value="-1"/><integer name="rr_depth" value="3"/></integer>"#.replace("</integer>", "</integrator>").as_str()),
            PathLimits { max_depth: None, rr_depth: 3 }
        );
        assert_eq!(
            limits(
                r#"<integrator type="volpath"><integer name="max_depth" value="0"/></integrator>"#
            )
            .max_depth,
            Some(0)
        );
        assert_eq!(
            limits(r#"<integrator type="path"><integer name="max_depth" value="8"/></integrator>"#)
                .max_depth,
            Some(8)
        );
        // aov wrapping path: the innermost integrator's settings
        let s = ok(&format!(
            r#"<integrator type="aov"><string name="aovs" value="dd.y:depth"/><integer name="max_depth" value="2"/>
                 <integrator type="path" name="my_image"><integer name="max_depth" value="6"/></integrator></integrator>{RECT}"#
        ));
        assert_eq!(s.limits.max_depth, Some(6));
        assert!(
            s.warnings.iter().any(|w| w.contains("'aovs'")),
            "{:?}",
            s.warnings
        );
        fails_with(
            r#"<integrator type="path"><integer name="max_depth" value="-2"/></integrator>"#,
            "max_depth must be -1",
        );
        fails_with(
            r#"<integrator type="path"><integer name="rr_depth" value="0"/></integrator>"#,
            "rr_depth must be greater than zero",
        );
        fails_with(
            r#"<integrator type="path"><boolean name="hide_emitters" value="true"/></integrator>"#,
            "hide_emitters",
        );
        fails_with(
            r#"<integrator type="path"><float name="max_depth" value="3"/></integrator>"#,
            "must be an integer",
        );
        fails_with(
            r#"<integrator type="path"/><integrator type="path"/>"#,
            "more than one <integrator>",
        );
        fails_with(
            r#"<integrator type="aov"><integrator type="path"/><integrator type="direct"/></integrator>"#,
            "more than one nested integrator",
        );
    }

    #[test]
    fn media_and_unknown_elements() {
        fails_with(
            r#"<medium type="homogeneous" id="fog"/>"#,
            "participating media are not supported yet",
        );
        fails_with(
            r#"<shape type="cube"><medium type="homogeneous" name="interior"/></shape>"#,
            "participating media",
        );
        fails_with(r#"<phase type="isotropic"/>"#, "participating media");
        fails_with(
            r#"<shape type="cylinder"/>"#,
            "unsupported shape type 'cylinder' (supported: rectangle, cube, disk, sphere, obj, ply)",
        );
        fails_with(
            r#"<shapegroup id="g"/>"#,
            "<shapegroup>: unexpected element",
        );
        fails_with(
            r#"<include filename="other.xml"/>"#,
            "<include> is not supported",
        );
        fails_with(
            r#"<film type="hdrfilm"/>"#,
            "must be nested inside the <sensor>",
        );
        fails_with(
            r#"<float name="x" value="1"/>"#,
            "cannot appear directly inside <scene>",
        );
        fails_with(r#"<shape type="cube">text</shape>"#, "unexpected text");
        let e = fails(&format!("<scene version=\"3.0.0\">{SENSOR}{LIGHT}</scene>"));
        assert!(e.message.contains("no <shape>"), "{e}");
        let e = fails(&format!("<scene>{SENSOR}{LIGHT}{RECT}</scene>"));
        assert!(
            e.message.contains("missing attribute 'version'") && (e.line, e.col) == (1, 1),
            "{e}"
        );
        let e = fails(&format!(
            "<scene version=\"3\">{SENSOR}{LIGHT}{RECT}</scene>"
        ));
        assert!(e.message.contains("major.minor.patch"), "{e}");
        let e = fails("<shape type=\"cube\"/>");
        assert!(e.message.contains("root element must be <scene>"), "{e}");
    }

    #[test]
    fn malformed_xml_reports_the_parser_position() {
        let xml = "<scene version=\"3.0.0\">\n  <shape type=\"cube\">\n  </shap>\n</scene>\n";
        let e = fails(xml);
        assert_eq!(e.line, 3, "{e}");
        assert!(
            e.message.starts_with("malformed XML:")
                && !e.message.ends_with(&format!("{}:{}", e.line, e.col)),
            "{e}"
        );
        let e = fails("<scene version=\"3.0.0\"><shape type=\"cube\" type=\"x\"/></scene>");
        assert_eq!(e.line, 1);
    }

    #[test]
    fn cube_is_closed_and_outward_even_when_mirrored() {
        for tf in [
            "",
            r#"<transform name="to_world"><scale x="-1" y="2"/><translate x="5"/></transform>"#,
        ] {
            let s = ok(&format!("<shape type=\"cube\">{tf}</shape>"));
            let m = mesh(&s.shapes[0]);
            assert_eq!((m.positions.len(), m.triangles.len()), (8, 12));
            assert!(m.normals.is_none());
            let center = m.positions.iter().fold(Vec3::ZERO, |a, &p| a + p) / 8.0;
            let mut area_normal = Vec3::ZERO;
            for &t in &m.triangles {
                let p = t.map(|i| m.positions[i as usize]);
                let centroid = (p[0] + p[1] + p[2]) / 3.0;
                let n = winding_normal(m, t);
                assert!(
                    n.dot(centroid - center) > 0.0,
                    "inward triangle {t:?} with {tf}"
                );
                // a face normal is axis-aligned
                assert_eq!(n.abs().max_elem(), n.length());
                area_normal += n;
            }
            assert!(area_normal.length() < 1e-4, "not closed: {area_normal:?}");
        }
    }

    #[test]
    fn rectangle_and_disk() {
        let s = ok(
            r#"<shape type="disk"/><shape type="rectangle"><boolean name="flip_normals" value="true"/></shape>
                      <shape type="rectangle"><transform name="to_world"><scale z="-1"/></transform></shape>"#,
        );
        let d = mesh(&s.shapes[0]);
        assert_eq!(d.triangles.len(), DISK_SEGMENTS);
        let area: f32 = d
            .triangles
            .iter()
            .map(|&t| winding_normal(d, t).z * 0.5)
            .sum();
        assert!(
            (area as f64 - std::f64::consts::PI).abs() < 2e-4 * std::f64::consts::PI,
            "{area}"
        );
        assert!(
            d.positions
                .iter()
                .all(|p| p.z == 0.0 && p.length() <= 1.0 + 1e-6)
        );
        let r = mesh(&s.shapes[1]);
        assert!(s.shapes[1].flip_normals);
        let area: f32 = r
            .triangles
            .iter()
            .map(|&t| winding_normal(r, t).z * 0.5)
            .sum();
        assert!((area - 4.0).abs() < 1e-6);
        // mirrored in z: the normal follows the mirror, as Mitsuba's rectangle does
        let m = mesh(&s.shapes[2]);
        assert!(m.triangles.iter().all(|&t| winding_normal(m, t).z < 0.0));
    }

    #[test]
    fn spheres() {
        let s = ok(
            r#"<shape type="sphere"><point name="center" value="1, 0, 0"/><float name="radius" value="2"/></shape>
                      <shape type="sphere"><transform name="to_world"><scale value="3"/><rotate y="1" angle="30"/><translate value="0, 1, 2"/></transform><float name="radius" value="0.5"/></shape>
                      <shape type="sphere"><transform name="to_world"><scale value="2"/><translate x="1"/></transform><point name="center" x="1"/></shape>
                      <shape type="sphere"><transform name="to_world"><scale x="-1"/></transform></shape>"#,
        );
        assert_eq!(
            s.shapes[0].geometry,
            Geometry::Sphere {
                center: vec3(1.0, 0.0, 0.0),
                radius: 2.0
            }
        );
        let Geometry::Sphere { center, radius } = s.shapes[1].geometry else {
            panic!()
        };
        assert!(close(center, vec3(0.0, 1.0, 2.0)) && (radius - 1.5).abs() < 1e-6);
        // the center is transformed too: (1,0,0) -> scale 2 -> (2,0,0) -> +x -> (3,0,0)
        let Geometry::Sphere { center, radius } = s.shapes[2].geometry else {
            panic!()
        };
        assert!(close(center, vec3(3.0, 0.0, 0.0)) && radius == 2.0);
        // mirrored: Mitsuba flips the sphere's normals
        assert!(!s.shapes[0].flip_normals && s.shapes[3].flip_normals);
        fails_with(
            r#"<shape type="sphere"><transform name="to_world"><scale x="2"/></transform></shape>"#,
            "non-uniformly",
        );
        fails_with(
            r#"<shape type="sphere"><float name="radius" value="0"/></shape>"#,
            "zero radius",
        );
    }

    fn write(dir: &Path, name: &str, bytes: &[u8]) {
        std::fs::write(dir.join(name), bytes).unwrap();
    }

    #[test]
    fn obj_meshes_through_the_scene() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("meshes")).unwrap();
        // a quad with normals (+z), written with negative indices
        write(
            dir.path(),
            "meshes/quad.obj",
            b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf -4//1 -3//1 -2//1 -1//1\n",
        );
        // a tetrahedron without normals, plus a degenerate triangle
        write(
            dir.path(),
            "tet.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\nf 1 1 2\n",
        );
        let xml = with(
            r#"<shape type="obj"><string name="filename" value="meshes/quad.obj"/>
                 <transform name="to_world"><scale x="2"/><rotate x="1" angle="90"/></transform></shape>
               <shape type="obj"><string name="filename" value="meshes/quad.obj"/><boolean name="face_normals" value="true"/></shape>
               <shape type="obj"><string name="filename" value="tet.obj"/></shape>
               <shape type="obj"><string name="filename" value="tet.obj"/><transform name="to_world"><scale z="-1"/></transform></shape>"#,
        );
        let s = load_in(dir.path(), &xml, &[]).unwrap_or_else(|e| panic!("{e}"));
        let q = mesh(&s.shapes[0]);
        assert_eq!(q.triangles.len(), 2);
        // rotating +z by 90° about x gives -y; the normals are unit
        assert!(
            q.normals
                .as_ref()
                .unwrap()
                .iter()
                .all(|&n| close(n, vec3(0.0, -1.0, 0.0)))
        );
        assert!(
            q.positions.iter().any(|&p| close(p, vec3(2.0, 0.0, 1.0))),
            "{:?}",
            q.positions
        );
        assert!(
            q.triangles
                .iter()
                .all(|&t| winding_normal(q, t).normalize().dot(vec3(0.0, -1.0, 0.0)) > 0.999)
        );
        assert!(mesh(&s.shapes[1]).normals.is_none());
        // computed (angle-weighted) normals point away from the tetrahedron
        for sh in &s.shapes[2..] {
            let t = mesh(sh);
            assert_eq!(t.triangles.len(), 4);
            let center = t.positions.iter().fold(Vec3::ZERO, |a, &p| a + p) / 4.0;
            for (p, n) in t.positions.iter().zip(t.normals.as_ref().unwrap()) {
                assert!(
                    (n.length() - 1.0).abs() < 1e-5 && n.dot(*p - center) > 0.0,
                    "{p:?} {n:?}"
                );
            }
            for &tri in &t.triangles {
                let p = tri.map(|i| t.positions[i as usize]);
                assert!(winding_normal(t, tri).dot((p[0] + p[1] + p[2]) / 3.0 - center) > 0.0);
            }
        }
        let degenerate: Vec<&String> = s
            .warnings
            .iter()
            .filter(|w| w.contains("degenerate"))
            .collect();
        assert_eq!(degenerate.len(), 2, "{:?}", s.warnings);
        assert!(
            degenerate[0].contains("dropped 1 degenerate")
                && degenerate[0].starts_with("scene.xml:")
        );
        // the vertex normal of the origin corner is the angle-weighted mean of the three
        // axis-aligned faces meeting there (each with a 90° angle): -(1,1,1)/√3
        let t = mesh(&s.shapes[2]);
        let i = t.positions.iter().position(|p| *p == Vec3::ZERO).unwrap();
        assert!(close(
            t.normals.as_ref().unwrap()[i],
            vec3(-1.0, -1.0, -1.0).normalize()
        ));
    }

    #[test]
    fn mesh_file_errors_name_the_file_and_the_element() {
        let dir = tempfile::tempdir().unwrap();
        write(
            dir.path(),
            "nan.obj",
            b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n",
        );
        write(dir.path(), "empty.obj", b"# nothing\nv 0 0 0\n");
        write(
            dir.path(),
            "flat.obj",
            b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
        );
        write(dir.path(), "points.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n");
        let case = |shape: &str, needles: &[&str]| {
            let xml = with(&format!("\n\n{shape}"));
            let e = load_in(dir.path(), &xml, &[]).expect_err(shape);
            assert_eq!(e.line, line_of(&xml, "<shape"), "{e}");
            for n in needles {
                assert!(e.to_string().contains(n), "expected '{n}' in: {e}");
            }
        };
        case(
            r#"<shape type="obj"><string name="filename" value="nan.obj"/></shape>"#,
            &["nan.obj", "line 2", "not finite"],
        );
        case(
            r#"<shape type="obj"><string name="filename" value="missing.obj"/></shape>"#,
            &["'missing.obj' not found", "missing.obj)"],
        );
        case(
            r#"<shape type="obj"><string name="filename" value="empty.obj"/></shape>"#,
            &["no faces"],
        );
        case(
            r#"<shape type="obj"><string name="filename" value="flat.obj"/></shape>"#,
            &["all 1 triangles", "degenerate"],
        );
        case(
            r#"<shape type="ply"><string name="filename" value="points.ply"/></shape>"#,
            &["no faces"],
        );
        case(
            r#"<shape type="ply"><string name="filename" value="nan.obj"/></shape>"#,
            &["not a PLY"],
        );
        case(r#"<shape type="obj"/>"#, &["missing property 'filename'"]);
    }

    #[test]
    fn ply_meshes_through_the_scene() {
        let dir = tempfile::tempdir().unwrap();
        let mut b = b"ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\nproperty float nx\nproperty float ny\nproperty float nz\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
        for p in [
            [0.0f64, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ] {
            p.iter().for_each(|c| b.extend(c.to_be_bytes()));
            [0.0f32, 0.0, 3.0]
                .iter()
                .for_each(|c| b.extend(c.to_be_bytes()));
        }
        b.push(4);
        [0u32, 1, 2, 3]
            .iter()
            .for_each(|i| b.extend(i.to_be_bytes()));
        write(dir.path(), "quad.ply", &b);
        let xml = with(
            r#"<shape type="ply"><string name="filename" value="quad.ply"/><transform name="to_world"><translate z="1"/></transform></shape>"#,
        );
        let s = load_in(dir.path(), &xml, &[]).unwrap_or_else(|e| panic!("{e}"));
        let m = mesh(&s.shapes[0]);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        assert_eq!(m.positions[2], vec3(1.0, 1.0, 1.0));
        assert_eq!(m.normals.as_ref().unwrap()[0], vec3(0.0, 0.0, 1.0));
    }

    #[test]
    fn load_scene_reads_a_file_and_resolves_meshes_next_to_it() {
        let dir = tempfile::tempdir().unwrap();
        write(
            dir.path(),
            "tri.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
        );
        let path = dir.path().join("scene.xml");
        write(
            dir.path(),
            "scene.xml",
            with(r#"<shape type="obj"><string name="filename" value="tri.obj"/></shape>"#)
                .as_bytes(),
        );
        let s = load_scene(&path, &[]).unwrap();
        assert_eq!(mesh(&s.shapes[0]).triangles.len(), 1);
        let e = load_scene(&dir.path().join("nope.xml"), &[]).unwrap_err();
        assert_eq!(e.line, 0);
        assert!(
            e.to_string().starts_with(&format!(
                "{}: cannot read",
                dir.path().join("nope.xml").display()
            )),
            "{e}"
        );
    }

    #[test]
    fn old_scenes_get_mitsuba_name_upgrade() {
        let xml = r#"<scene version="0.6.0">
            <integrator type="path"><integer name="maxDepth" value="4"/></integrator>
            <sensor type="perspective"><float name="fov" value="35"/><string name="fovAxis" value="y"/>
                <transform name="toWorld"><lookAt origin="0,0,1" target="0,0,0" up="0,1,0"/></transform>
                <sampler type="ldsampler"><integer name="sampleCount" value="9"/></sampler></sensor>
            <shape type="cube"><bsdf type="diffuse"><rgb name="diffuseReflectance" value="0.3"/></bsdf></shape>
            <shape type="rectangle"><emitter type="area"><rgb name="radiance" value="5"/></emitter></shape>
            <shape type="cube"><bsdf type="dielectric"><string name="intIOR" value="water"/></bsdf></shape>
        </scene>"#;
        let s = load(xml).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.limits.max_depth, Some(4));
        assert_eq!(
            (s.camera.fov_axis, s.camera.samples_per_pixel),
            (FovAxis::Y, 9)
        );
        assert!(close(
            s.camera.to_world.point(Vec3::ZERO),
            vec3(0.0, 0.0, 1.0)
        ));
        assert_eq!(
            s.shapes[0].bsdf.kind,
            BsdfKind::Diffuse {
                reflectance: Vec3::splat(0.3)
            }
        );
        assert!(matches!(s.shapes[2].bsdf.kind, BsdfKind::Dielectric { .. }));
        assert_eq!(camel_to_snake("intIOR"), "int_ior");
        assert_eq!(camel_to_snake("toWorld"), "to_world");
        assert_eq!(camel_to_snake("max_depth"), "max_depth");
    }

    #[test]
    fn a_typical_mitsuba_3_scene_loads() {
        let xml = r#"<?xml version="1.0" encoding="utf-8"?>
<!-- a Cornell-box-like scene in the style Mitsuba 3 exports -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="256"/>
    <default name="max_depth" value="6"/>
    <integrator type="path" id="integrator">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>
    <sensor type="perspective" id="sensor">
        <string name="fov_axis" value="smaller"/>
        <float name="near_clip" value="0.001"/>
        <float name="far_clip" value="100.0"/>
        <float name="focus_distance" value="1000"/>
        <float name="fov" value="39.3077"/>
        <transform name="to_world">
            <lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm" id="film">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <string name="file_format" value="openexr"/>
            <string name="pixel_format" value="rgb"/>
            <rfilter type="tent"/>
        </film>
    </sensor>
    <bsdf type="twosided" id="white">
        <bsdf type="diffuse"><rgb name="reflectance" value="0.885809, 0.698859, 0.666422"/></bsdf>
    </bsdf>
    <bsdf type="twosided" id="red">
        <bsdf type="diffuse"><rgb name="reflectance" value="0.570068 0.0430135 0.0443706"/></bsdf>
    </bsdf>
    <bsdf type="dielectric" id="glass"/>
    <shape type="rectangle" id="light">
        <transform name="to_world">
            <scale x="0.25" y="0.25"/>
            <rotate x="1" angle="90"/>
            <translate y="0.99"/>
        </transform>
        <ref id="white"/>
        <emitter type="area"><rgb name="radiance" value="18.387, 13.9873, 6.75357"/></emitter>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><rotate x="1" angle="-90"/><translate y="-1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="left_wall">
        <transform name="to_world"><rotate y="1" angle="90"/><translate x="-1"/></transform>
        <ref id="red"/>
    </shape>
    <shape type="cube" id="box">
        <transform name="to_world"><scale value="0.3"/><rotate y="1" angle="20"/><translate value="0.3, -0.7, 0.2"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="-0.4" y="-0.6" z="-0.2"/>
        <float name="radius" value="0.4"/>
        <ref id="glass"/>
    </shape>
</scene>
"#;
        let s = load_in(Path::new("."), xml, &[("spp", "8")]).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            (s.camera.width, s.camera.height, s.camera.samples_per_pixel),
            (256, 256, 8)
        );
        assert_eq!(s.camera.fov_axis, FovAxis::Smaller);
        assert_eq!(s.limits.max_depth, Some(6));
        assert_eq!(s.shapes.len(), 5);
        assert!(s.lights.is_empty());
        assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
        // the light faces down (+z rotated 90° about x is -y)
        let light = &s.shapes[0];
        assert_eq!(light.emission, Some(vec3(18.387, 13.9873, 6.75357)));
        let m = mesh(light);
        assert!(
            m.triangles
                .iter()
                .all(|&t| winding_normal(m, t).normalize().dot(vec3(0.0, -1.0, 0.0)) > 0.999)
        );
        assert!(
            m.positions
                .iter()
                .all(|p| (p.y - 0.99).abs() < 1e-6 && p.x.abs() <= 0.25 + 1e-6)
        );
        // the floor faces up, the left wall faces +x
        let f = mesh(&s.shapes[1]);
        assert!(
            f.triangles
                .iter()
                .all(|&t| winding_normal(f, t).normalize().dot(vec3(0.0, 1.0, 0.0)) > 0.999)
        );
        let w = mesh(&s.shapes[2]);
        assert!(
            w.triangles
                .iter()
                .all(|&t| winding_normal(w, t).normalize().dot(vec3(1.0, 0.0, 0.0)) > 0.999)
        );
        assert!(s.shapes[2].bsdf.two_sided);
        assert_eq!(
            s.shapes[4].geometry,
            Geometry::Sphere {
                center: vec3(-0.4, -0.6, -0.2),
                radius: 0.4
            }
        );
        assert!(matches!(s.shapes[4].bsdf.kind, BsdfKind::Dielectric { .. }));
    }

    #[test]
    fn errors_carry_the_position_of_the_element() {
        let xml = "<scene version=\"3.0.0\">\n  <sensor type=\"perspective\"/>\n  <shape type=\"cube\">\n      <bsdf type=\"diffuse\">\n        <float name=\"roughness\" value=\"1\"/>\n      </bsdf>\n  </shape>\n</scene>\n";
        let e = fails(xml);
        assert_eq!((e.line, e.col), (5, 9), "{e}");
        assert_eq!(
            e.to_string(),
            "scene.xml:5:9: <float name=\"roughness\">: <bsdf type=\"diffuse\"> has no property 'roughness' (it takes: reflectance)"
        );
    }
}
