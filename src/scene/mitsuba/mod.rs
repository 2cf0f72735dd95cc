//! The Mitsuba 3 XML scene loader: turns a scene file into a world-space
//! [`Scene`] for the built-in renderer, or says (file:line:col, naming the
//! element) why the file is outside the subset this renderer draws.
//!
//! This file is the document pass: the version and old-name upgrade,
//! `<default>` parameters and `$name` substitution, ids, `<alias>` and
//! `<ref>`, attribute checks, and the walk over the scene's top-level
//! elements. `include.rs` reads the scene's files (`<path>`, `<include>`,
//! the one file resolver for every file name). `props.rs` reads an element's properties; one file per element
//! kind (`sensor.rs` with its sampler, `film.rs` with its rfilter,
//! `integrator.rs`, `bsdf.rs`, `emitter.rs`, `shape.rs` with
//! `shape_group.rs`, `medium.rs` with its phase functions) turns them into
//! the scene's types.
//!
//! Conventions follow Mitsuba 3 and are cited where they are not obvious:
//! `src/core/parser.cpp` (parameters, properties, transforms, files), the plugins under
//! `src/{sensors,shapes,bsdfs,emitters,media,phase}` and `include/mitsuba/render/ior.h`.
//!
//! Choices where Mitsuba leaves room or where this renderer differs:
//! * `<default>` elements are gathered from all files before anything
//!   else, so a `$name` may be used before its `<default>` (Mitsuba requires
//!   the default to come first). A define passed by the caller must name a
//!   parameter that the file declares with `<default>` or uses as `$name`.
//!   `$name` takes the whole run of letters, digits and `_` after the `$`
//!   (Mitsuba substitutes declared names longest first, so an undeclared
//!   `$resy` would silently become `"<value of res>y"` there).
//! * A property that a plugin does not take is an error naming it (Mitsuba:
//!   "unreferenced property"), except for samplers (whose type is ignored
//!   here) and integrators: their other properties are accepted with a
//!   warning.
//!   Properties accepted and ignored are listed in each element kind's file.
//! * A second `<sensor>` is ignored with a warning (Mitsuba renders sensor 0).

mod bsdf;
mod bsdf_compose;
mod bsdf_normal;
mod cie_tables;
mod conductor_table;
mod emitter;
mod film;
mod include;
mod integrator;
mod medium;
#[cfg(test)]
mod medium_tests;
mod props;
#[cfg(test)]
mod scene_tests;
mod sensor;
mod shape;
mod shape_group;
mod spectrum;
#[cfg(test)]
mod test_support;
mod texture;

use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use roxmltree::{Document, Node, NodeType};

pub use bsdf::lookup_ior;
use props::PROPERTY_TAGS;

use super::{Light, Scene, Texture};

/// What the elements directly inside `<scene>` declare: the first sensor
/// (and the medium it is in), the integrator's limits, shapes and lights.
#[derive(Default)]
struct TopLevel {
    camera: Option<super::Camera>,
    camera_medium: Option<usize>,
    limits: Option<super::PathLimits>,
    shapes: Vec<super::Shape>,
    lights: Vec<Light>,
}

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
/// its directory, where relative file names are looked up first.
pub fn load_scene_str(
    text: &str,
    file: &str,
    dir: &Path,
    defines: &[(String, String)],
) -> Result<Scene, SceneError> {
    let main = dir.join(Path::new(file).file_name().unwrap_or_default());
    let set = include::gather(text.to_string(), file, dir, &main, defines)?;
    let docs = set
        .files
        .iter()
        .map(|f| include::parse(&f.text, &f.name))
        .collect::<Result<Vec<_>, _>>()?;
    let infos: Vec<DocInfo> = set
        .files
        .iter()
        .zip(&docs)
        .map(|(f, doc)| DocInfo {
            file: &f.name,
            doc,
            line_starts: line_starts(&f.text),
        })
        .collect();
    let mut loader = Loader {
        src: Source { docs: &infos },
        nesting: Vec::new(),
        resolver: set.resolver,
        includes: set.includes,
        params: Vec::new(),
        ids: HashMap::new(),
        old_files: Vec::new(),
        warnings: Vec::new(),
        textures: RefCell::new(HashMap::new()),
        media: medium::Media::default(),
    };
    loader.scene(defines)
}

/// Nested BSDFs or integrators read at most this deep.
const MAX_NESTING: usize = 32;

const TRANSFORM_OPS: &[&str] = &["translate", "rotate", "scale", "matrix", "lookat"];

/// One scene file: its name and parsed text.
struct DocInfo<'a> {
    file: &'a str,
    doc: &'a Document<'a>,
    /// Byte offset of the start of each line, for positions in O(log n)
    /// (roxmltree's `text_pos_at` scans from the start: quadratic over a
    /// file with many elements).
    line_starts: Vec<usize>,
}

/// The scene's files (the main one first, then the included ones):
/// positions of elements, for messages.
#[derive(Clone, Copy)]
struct Source<'a> {
    docs: &'a [DocInfo<'a>],
}

/// Byte offsets at which the lines of `text` start.
fn line_starts(text: &str) -> Vec<usize> {
    std::iter::once(0)
        .chain(text.match_indices('\n').map(|(i, _)| i + 1))
        .collect()
}

impl<'a> Source<'a> {
    /// The index of the file that `node` is in.
    fn index(&self, node: Node) -> usize {
        self.docs
            .iter()
            .position(|d| std::ptr::eq(d.doc, node.document()))
            .expect("a node of the scene's files")
    }

    /// The file that `node` is in.
    fn file(&self, node: Node) -> &'a str {
        self.docs[self.index(node)].file
    }

    /// 1-based line and column (in characters) where `node` starts.
    fn pos(&self, node: Node) -> (u32, u32) {
        let d = &self.docs[self.index(node)];
        let at = node.range().start;
        let line = d.line_starts.partition_point(|&s| s <= at).max(1);
        let start = d.line_starts[line - 1];
        let text = d.doc.input_text();
        let col = text
            .get(start..at)
            .map_or(at - start, |t| t.chars().count())
            + 1;
        (line as u32, col as u32)
    }

    /// An error at `node`, its message starting with the element.
    fn err(&self, node: Node, msg: impl fmt::Display) -> SceneError {
        let (line, col) = self.pos(node);
        SceneError {
            file: self.file(node).to_string(),
            line,
            col,
            message: format!("{}: {msg}", describe(node)),
        }
    }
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

/// The loader of one document: what the document pass gathered, and the
/// warnings so far. Element kinds are read by its methods in the files
/// beside this one.
struct Loader<'a> {
    src: Source<'a>,
    /// Where relative file names are looked up (`<path>`s, then the scene
    /// file's directory).
    resolver: include::FileResolver,
    /// Which file each `<include>` (file index, byte offset) reads.
    includes: HashMap<(usize, usize), usize>,
    /// Parameters (`<default>`s overridden by defines).
    params: Vec<(String, String)>,
    ids: HashMap<String, Node<'a, 'a>>,
    /// The elements being read that contain the one being read now (nested
    /// BSDFs and integrators), to stop `<ref>` cycles and deep nesting.
    nesting: Vec<Node<'a, 'a>>,
    /// Per file: it is older than version 2.0.0, so camelCase names are
    /// upgraded.
    old_files: Vec<bool>,
    warnings: Vec<String>,
    /// `<texture>` elements read so far, so that each file is read once.
    textures: RefCell<HashMap<NodeKey, Texture>>,
    /// The media that shapes and the sensor use, each read once.
    media: medium::Media,
}

/// An element of the scene's files: (file index, node).
type NodeKey = (usize, roxmltree::NodeId);

/// Mitsuba 0.x → 2 name upgrade (`src/core/parser.cpp`, `camel_to_underscore_case`):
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

/// `raw` with each `$name` replaced by its value in `params` (see
/// [`Loader::substitute`]), or why not.
fn substitute_params(params: &[(String, String)], raw: &str) -> Result<String, String> {
    if !raw.contains('$') {
        return Ok(raw.to_string());
    }
    let mut out = String::new();
    let mut rest = raw;
    while let Some(i) = rest.find('$') {
        out += &rest[..i];
        let after = &rest[i + 1..];
        let len = after
            .find(|c: char| !is_param_char(c))
            .unwrap_or(after.len());
        let name = &after[..len];
        if name.is_empty() {
            return Err(format!("'$' not followed by a parameter name in \"{raw}\""));
        }
        match params.iter().find(|(k, _)| k == name) {
            Some((_, v)) => out += v,
            None => {
                return Err(format!(
                    "undefined parameter '${name}' (declare it with <default name=\"{name}\" value=\"...\"/> or define it)"
                ));
            }
        }
        rest = &after[len..];
    }
    out += rest;
    Ok(out)
}

/// Whether `c` can be part of a parameter name.
fn is_param_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

impl<'a> Loader<'a> {
    // --- locations and errors -------------------------------------------

    fn err(&self, node: Node, msg: impl fmt::Display) -> SceneError {
        self.src.err(node, msg)
    }

    fn fail<T>(&self, node: Node, msg: impl fmt::Display) -> Result<T, SceneError> {
        Err(self.err(node, msg))
    }

    /// `node`, told apart from the elements of the other files.
    fn node_key(&self, node: Node) -> NodeKey {
        (self.src.index(node), node.id())
    }

    /// Whether `node`'s file is older than version 2.0.0 (its names are
    /// upgraded, per file as in Mitsuba).
    fn is_old(&self, node: Node) -> bool {
        self.old_files[self.src.index(node)]
    }

    fn warn(&mut self, node: Node, msg: impl fmt::Display) {
        let (line, _) = self.src.pos(node);
        self.warnings.push(format!(
            "{}:{line}: {}: {msg}",
            self.src.file(node),
            describe(node)
        ));
    }

    /// `file:line` of `node`, for [`crate::scene::Shape::origin`].
    fn origin(&self, node: Node) -> String {
        format!("{}:{}", self.src.file(node), self.src.pos(node).0)
    }

    // --- attributes, names, children -------------------------------------

    /// Replaces each `$name` (the longest run of letters, digits and `_`
    /// after the `$`) with the parameter's value. Mitsuba (xml.cpp) instead
    /// replaces declared names longest first, so there `$resy` with only
    /// `res` declared silently becomes `"<res>y"`; here it is an error naming
    /// `$resy`.
    fn substitute(&self, node: Node, raw: &str) -> Result<String, SceneError> {
        substitute_params(&self.params, raw).map_err(|m| self.err(node, m))
    }

    /// Attribute `key` with parameters substituted.
    fn attr(&self, node: Node, key: &str) -> Result<Option<String>, SceneError> {
        node.attribute(key)
            .map(|raw| self.substitute(node, raw))
            .transpose()
    }

    fn required_attr(&self, node: Node, key: &str) -> Result<String, SceneError> {
        self.attr(node, key)?
            .ok_or_else(|| self.err(node, format!("missing attribute '{key}'")))
    }

    /// The element's `type`, which must be one of `supported`; `kind`
    /// names the element in the message.
    fn type_among(&self, node: Node, kind: &str, supported: &[&str]) -> Result<String, SceneError> {
        let ty = self.required_attr(node, "type")?;
        if !supported.contains(&ty.as_str()) {
            return self.fail(
                node,
                format!(
                    "unsupported {kind} type '{ty}' (supported: {})",
                    supported.join(", ")
                ),
            );
        }
        Ok(ty)
    }

    fn check_attrs(&self, node: Node, allowed: &[&str]) -> Result<(), SceneError> {
        // A file's root element (an included <bsdf>, say) may carry the
        // file's `version` (read when the file was gathered).
        let root = node.parent().is_some_and(|p| p.is_root());
        for a in node.attributes() {
            let file_version = root && a.name() == "version";
            if !allowed.contains(&a.name()) && !file_version {
                return self.fail(node, format!("unexpected attribute '{}'", a.name()));
            }
        }
        Ok(())
    }

    /// The tag name, upgraded for old files.
    fn tag(&self, node: Node) -> String {
        let t = node.tag_name().name();
        if self.is_old(node) && t == "lookAt" {
            "lookat".into()
        } else {
            t.to_string()
        }
    }

    /// A property's `name` attribute, upgraded for old files.
    fn property_name(&self, node: Node) -> Result<String, SceneError> {
        let n = self.required_attr(node, "name")?;
        if !self.is_old(node) {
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

    /// The element children, each `<include>` replaced by what its file
    /// contributes (as Mitsuba 3.9 splices it, at any depth); text other
    /// than whitespace is an error.
    fn child_elements(&self, node: Node<'a, 'a>) -> Result<Vec<Node<'a, 'a>>, SceneError> {
        let mut out = Vec::new();
        for c in node.children() {
            match c.node_type() {
                NodeType::Element if c.tag_name().name() == "include" => {
                    out.extend(self.included(c)?)
                }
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

    /// Runs `read` on `node`, nested inside the elements being read: refuses
    /// a `<ref>` cycle (an element that contains itself) and nesting deeper
    /// than [`MAX_NESTING`] instead of recursing without bound.
    fn nested<T>(
        &mut self,
        node: Node<'a, 'a>,
        read: impl FnOnce(&mut Self, Node<'a, 'a>) -> Result<T, SceneError>,
    ) -> Result<T, SceneError> {
        if let Some(outer) = self.nesting.iter().find(|n| **n == node) {
            let (line, _) = self.src.pos(*outer);
            return self.fail(
                node,
                format!("a <ref> cycle: this element contains itself (through line {line})"),
            );
        }
        if self.nesting.len() >= MAX_NESTING {
            return self.fail(
                node,
                format!("elements nested more than {MAX_NESTING} deep; flatten the scene"),
            );
        }
        self.nesting.push(node);
        let result = read(self, node);
        self.nesting.pop();
        result
    }

    /// The element a `<ref>` names (any other element is itself).
    fn resolve(&self, node: Node<'a, 'a>) -> Result<Node<'a, 'a>, SceneError> {
        if node.tag_name().name() != "ref" {
            return Ok(node);
        }
        self.check_attrs(node, &["id", "name"])?;
        let id = self.required_attr(node, "id")?;
        self.ids
            .get(&id)
            .copied()
            .ok_or_else(|| self.err(node, format!("unknown id '{id}'")))
    }

    /// The error for `node`, which resolved to `target`, where it does not
    /// belong: `msg`, and for a `<ref>`, what it points to.
    fn misplaced(&self, node: Node, target: Node, msg: &str) -> SceneError {
        if node == target {
            return self.err(node, msg);
        }
        let (line, _) = self.src.pos(target);
        let file = self.src.file(target);
        let id = node.attribute("id").unwrap_or("");
        self.err(
            node,
            format!(
                "{msg}; <ref id=\"{id}\"> points to {} ({file}:{line})",
                describe(target)
            ),
        )
    }

    /// The error for a tag that cannot appear where it is.
    fn unexpected<T>(&self, node: Node, tag: &str, parent: Option<Node>) -> Result<T, SceneError> {
        if tag == "texture" {
            return self.fail(
                node,
                "a <texture> can only set a BSDF's reflectance-like parameter (or be declared with an id at the top level)",
            );
        }
        if tag == "volume" {
            return self.fail(node, medium::VOLUME);
        }
        if TRANSFORM_OPS.contains(&tag) {
            return self.fail(
                node,
                "transform operations can only occur inside a <transform>",
            );
        }
        if tag == "path" {
            return self.fail(node, "a <path> can only be a child of the root <scene>");
        }
        match parent {
            Some(p) => self.fail(node, format!("unexpected element inside {}", describe(p))),
            None => self.fail(node, "unexpected element"),
        }
    }

    // --- the scene -------------------------------------------------------

    fn scene(&mut self, defines: &[(String, String)]) -> Result<Scene, SceneError> {
        let root = self.src.docs[0].doc.root_element();
        if root.tag_name().name() != "scene" {
            return self.fail(root, "the root element must be <scene>");
        }
        self.read_versions()?;
        let top = self.top_level(0)?;
        self.parameters(&top, defines)?;
        self.collect_ids(&top)?;

        let mut t = TopLevel::default();
        for c in top {
            self.top_element(c, &mut t)?;
        }
        let TopLevel {
            camera,
            camera_medium,
            limits,
            shapes,
            lights,
        } = t;
        let camera = camera.ok_or_else(|| self.err(root, "the scene has no <sensor>"))?;
        if shapes.is_empty() {
            return self.fail(root, "the scene has no <shape>");
        }
        if lights.is_empty() && shapes.iter().all(|s| s.emission.is_none()) {
            return self.fail(
                root,
                "the scene has no light (an area emitter in a shape, or a point, spot, directional, constant or envmap emitter)",
            );
        }
        Ok(Scene {
            camera,
            shapes,
            lights,
            limits: limits.unwrap_or_default(),
            media: std::mem::take(&mut self.media.list),
            camera_medium,
            warnings: std::mem::take(&mut self.warnings),
        })
    }

    /// One element directly inside `<scene>`, added to what `t` holds.
    fn top_element(&mut self, c: Node<'a, 'a>, t: &mut TopLevel) -> Result<(), SceneError> {
        let tag = self.tag(c);
        match tag.as_str() {
            "default" | "alias" | "path" => {}
            "sensor" => {
                let (cam, medium) = self.sensor(c)?;
                if t.camera.is_none() {
                    t.camera = Some(cam);
                    t.camera_medium = medium.map(|m| self.medium_index(m)).transpose()?;
                } else {
                    self.warn(
                        c,
                        "only the first <sensor> is rendered; this one is ignored",
                    );
                }
            }
            "integrator" => {
                if t.limits.is_some() {
                    return self.fail(c, "the scene has more than one <integrator>");
                }
                t.limits = Some(self.nested(c, Self::integrator)?);
            }
            "emitter" if c.attribute("id").is_some() && self.attr(c, "type")?.as_deref() == Some("area") => {}
            "shape" => self.top_shape(c, &mut t.shapes)?,
            "emitter" => {
                let light = self.emitter(c)?;
                if light.is_environment() && t.lights.iter().any(Light::is_environment) {
                    // As Mitsuba's src/render/scene.cpp.
                    return self.fail(
                        c,
                        "only one environment emitter (constant or envmap) can be specified per scene; remove the others",
                    );
                }
                t.lights.push(light);
            }
            "bsdf" => {
                // declared for <ref>; parsed now so that errors show even if unused
                self.nested(c, Self::bsdf)?;
            }
            "texture" => {
                self.texture(c)?;
            }
            "medium" | "phase" => self.declared_medium(c)?,
            // declared for <ref> (read where referenced)
            "film" | "sampler" | "rfilter" if c.attribute("id").is_some() => {}
            "film" | "sampler" | "rfilter" => self.warn(
                c,
                format!("a <{tag}> outside the <sensor> without an id is ignored (as in Mitsuba); nest it in the <sensor> or <ref> it from there"),
            ),
            other if PROPERTY_TAGS.contains(&other) => {
                return self.fail(c, "properties cannot appear directly inside <scene>");
            }
            other => return self.unexpected(c, other, None),
        }
        Ok(())
    }

    /// The major number of the root's `version="major.minor.patch"`.
    fn major_version(&self, root: Node) -> Result<u32, SceneError> {
        let Some(version) = root.attribute("version") else {
            return self.fail(root, "missing attribute 'version'");
        };
        let parts: Vec<Option<u32>> = version.trim().split('.').map(|p| p.parse().ok()).collect();
        match parts.as_slice() {
            [Some(major), Some(_), Some(_)] => Ok(*major),
            _ => self.fail(
                root,
                format!("cannot read version \"{version}\" (expected major.minor.patch)"),
            ),
        }
    }

    /// Gathers `<default>`s (first one wins, as in Mitsuba, in reading
    /// order across included files) and applies the caller's defines.
    fn parameters(
        &mut self,
        top: &[Node<'a, 'a>],
        defines: &[(String, String)],
    ) -> Result<(), SceneError> {
        let root = self.src.docs[0].doc.root_element();
        let all = || top.iter().flat_map(|t| t.descendants());
        let mut params: Vec<(String, String)> = Vec::new();
        for d in all().filter(|n| n.is_element() && n.tag_name().name() == "default") {
            self.check_attrs(d, &["name", "value"])?;
            let (Some(name), Some(value)) = (d.attribute("name"), d.attribute("value")) else {
                return self.fail(d, "needs 'name' and 'value'");
            };
            if name.is_empty() || !name.chars().all(is_param_char) {
                return self.fail(d, format!("invalid parameter name '{name}'"));
            }
            if !params.iter().any(|(k, _)| k == name) {
                params.push((name.to_string(), value.to_string()));
            }
        }
        for (k, v) in defines {
            let used = || {
                let attrs = self.src.docs.iter().flat_map(|d| d.doc.descendants());
                attrs.flat_map(|n| n.attributes()).any(|a| {
                    a.value().match_indices('$').any(|(i, _)| {
                        let rest = &a.value()[i + 1..];
                        rest.starts_with(k.as_str()) && !rest[k.len()..].starts_with(is_param_char)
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

    /// Gathers the `id`s of all elements, then the top-level `<alias>`es.
    fn collect_ids(&mut self, top: &[Node<'a, 'a>]) -> Result<(), SceneError> {
        for n in top.iter().flat_map(|t| t.descendants()) {
            let tag = n.tag_name().name();
            if !n.is_element() || tag == "ref" || tag == "alias" || tag == "default" {
                continue;
            }
            if let Some(id) = self.attr(n, "id")? {
                if let Some(prev) = self.ids.get(&id) {
                    let (l, c) = self.src.pos(*prev);
                    let file = self.src.file(*prev);
                    return self.fail(
                        n,
                        format!("duplicate id '{id}' (first used at {file}:{l}:{c})"),
                    );
                }
                self.ids.insert(id, n);
            }
        }
        for &n in top.iter().filter(|n| n.tag_name().name() == "alias") {
            self.check_attrs(n, &["id", "as"])?;
            let src = self.required_attr(n, "id")?;
            let dst = self.required_attr(n, "as")?;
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
}

#[cfg(test)]
#[path = "document_tests.rs"]
mod tests;
