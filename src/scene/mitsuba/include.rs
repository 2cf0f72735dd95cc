//! The files of a scene: `<path>` search directories, the one file resolver
//! that every file name goes through (`<include>`, mesh and bitmap
//! `filename`s), and `<include>`, which reads other scene files whose
//! top-level elements are spliced into the including `<scene>`.
//!
//! Mitsuba 3.9 (`src/core/parser.cpp`, `src/core/fresolver.cpp`,
//! `mi.load_file` in `src/core/python/parser.cpp`):
//! * The resolver is a list of directories, searched in order; a relative
//!   name is the first `dir/name` that exists. `load_file` puts the scene
//!   file's directory first; each `<path value>` (only a child of the root,
//!   relative to the directory of the file it is in, which must exist) is
//!   put *before* the others, so the latest `<path>` is searched first.
//!   Mitsuba then also tries the working directory; this loader does not (a
//!   scene renders the same wherever it is run from).
//! * `<include filename>` is resolved with the including file's directory
//!   searched first, then the resolver as it is at that point of the file.
//!   A `<path>` inside an included file only applies within it (Mitsuba
//!   restores the resolver after the include), so mesh and bitmap names are
//!   looked up in the main file's `<path>`s and directory, even when they
//!   are written in an included file.
//! * An `<include>` may be anywhere (inside a shape, say): an included
//!   file whose root is `<scene>` contributes its children where the
//!   `<include>` was; any other root element is spliced in itself. `<default>`s in included
//!   files are parameters like any other: the first declaration in reading
//!   order wins.
//! * Mitsuba stops at include depth 15 and has no cycle check (a cycle
//!   ends at that depth). Here a cycle is an error naming the chain of
//!   files, the depth is bounded at 15 and the number of files at
//!   [`MAX_FILES`] (a file including another many times, recursively, would
//!   otherwise read exponentially many files).
//!
//! Checked with Mitsuba 3.9.1 (`mi.load_file`, scalar_rgb) on a scene with
//! `<path value="assets"/>` and `<include filename="parts.xml"/>` (found in
//! `assets/`), the included `<scene>` holding a `<default>` and a shape whose
//! mesh `filename` is resolved through the same `<path>`: it loads, with the
//! included shape and the default applied. An include cycle there fails with
//! "Exceeded maximum include recursion depth of 15".

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use roxmltree::{Document, Node};

use super::{Loader, SceneError, describe, substitute_params};

/// Include depth at which reading stops (Mitsuba's `max_include_depth`).
pub(super) const MAX_INCLUDE_DEPTH: usize = 15;
/// Scene files read for one scene, the main one included.
pub(super) const MAX_FILES: usize = 256;

/// Where relative file names are looked up: directories, in search order.
#[derive(Clone, Debug)]
pub(super) struct FileResolver {
    dirs: Vec<PathBuf>,
}

impl FileResolver {
    pub(super) fn new(scene_dir: &Path) -> Self {
        FileResolver {
            dirs: vec![scene_dir.to_path_buf()],
        }
    }

    /// Puts `dir` before the directories searched so far.
    pub(super) fn prepend(&mut self, dir: PathBuf) {
        self.dirs.insert(0, dir);
    }

    /// The first `dir/name` that exists; an absolute name as it is. When
    /// none exists, `name` in the last directory (the scene's), for the
    /// message.
    pub(super) fn resolve(&self, name: &str) -> PathBuf {
        let path = Path::new(name);
        if path.is_absolute() {
            return path.to_path_buf();
        }
        self.dirs
            .iter()
            .map(|d| d.join(path))
            .find(|p| p.exists())
            .unwrap_or_else(|| self.dirs.last().map_or(path.into(), |d| d.join(path)))
    }

    /// The directories searched, for messages.
    pub(super) fn searched(&self) -> String {
        let mut dirs: Vec<String> = Vec::new();
        for d in &self.dirs {
            let s = match d.display().to_string() {
                s if s.is_empty() => ".".to_string(),
                s => s,
            };
            if !dirs.contains(&s) {
                dirs.push(s);
            }
        }
        dirs.join(", ")
    }
}

/// One scene file's text, read by [`gather`].
pub(super) struct SceneFile {
    /// As messages name it: the main file as the caller named it, an
    /// included file as resolved.
    pub name: String,
    pub text: String,
}

/// The files of a scene: the main one first, then included ones in reading
/// order; which `<include>` (file index, byte offset) reads which file; and
/// the main file's resolver, for mesh and bitmap names.
pub(super) struct SceneFiles {
    pub files: Vec<SceneFile>,
    pub includes: HashMap<(usize, usize), usize>,
    pub resolver: FileResolver,
}

/// Parses scene XML, with Mitsuba's DTD allowance; errors name `file`.
pub(super) fn parse<'t>(text: &'t str, file: &str) -> Result<Document<'t>, SceneError> {
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    Document::parse_with_options(text, opts).map_err(|e| {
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
    })
}

/// An error at `node` of `doc` (before the loader's line index exists).
fn err_at(file: &str, doc: &Document, node: Node, msg: impl std::fmt::Display) -> SceneError {
    let pos = doc.text_pos_at(node.range().start);
    SceneError {
        file: file.to_string(),
        line: pos.row,
        col: pos.col,
        message: format!("{}: {msg}", describe(node)),
    }
}

/// Reads the main file's text and, recursively, every file it includes.
/// `dir` is the main file's directory and `main` its path; `defines` are the caller's, for
/// `$name` in `<path>` and `<include>` attributes (with the `<default>`s
/// read before them).
pub(super) fn gather(
    text: String,
    file: &str,
    dir: &Path,
    main: &Path,
    defines: &[(String, String)],
) -> Result<SceneFiles, SceneError> {
    let mut g = Gatherer {
        files: vec![SceneFile {
            name: file.to_string(),
            text,
        }],
        includes: HashMap::new(),
        params: defines.to_vec(),
        chain: Vec::new(),
    };
    let mut resolver = FileResolver::new(dir);
    g.read(0, dir, &mut resolver, canonical(main))?;
    Ok(SceneFiles {
        files: g.files,
        includes: g.includes,
        resolver,
    })
}

fn canonical(p: &Path) -> PathBuf {
    p.canonicalize().unwrap_or_else(|_| p.to_path_buf())
}

struct Gatherer {
    files: Vec<SceneFile>,
    includes: HashMap<(usize, usize), usize>,
    params: Vec<(String, String)>,
    /// The files being read (canonical path, name), outermost first.
    chain: Vec<(PathBuf, String)>,
}

impl Gatherer {
    /// Reads file `index` (in `dir`): its `<default>`s, `<path>`s and
    /// `<include>`s, in order.
    fn read(
        &mut self,
        index: usize,
        dir: &Path,
        resolver: &mut FileResolver,
        id: PathBuf,
    ) -> Result<(), SceneError> {
        let text = std::mem::take(&mut self.files[index].text);
        let name = self.files[index].name.clone();
        self.chain.push((id, name.clone()));
        let result = self.read_doc(index, &text, &name, dir, resolver);
        self.chain.pop();
        self.files[index].text = text;
        result
    }

    fn read_doc(
        &mut self,
        index: usize,
        text: &str,
        name: &str,
        dir: &Path,
        resolver: &mut FileResolver,
    ) -> Result<(), SceneError> {
        let doc = parse(text, name)?;
        let root = doc.root_element();
        let fail = |node: Node, msg: String| err_at(name, &doc, node, msg);
        // Document order: `<include>`s at any depth (Mitsuba reads them
        // wherever they are), `<default>` and `<path>` as children of the root.
        for c in root.descendants().filter(Node::is_element) {
            let top = c.parent() == Some(root);
            let value = |key: &str| match c.attribute(key) {
                None => Err(fail(c, format!("missing attribute '{key}'"))),
                Some(raw) => substitute_params(&self.params, raw).map_err(|m| fail(c, m)),
            };
            match c.tag_name().name() {
                "default" if top => {
                    if let (Some(k), Some(v)) = (c.attribute("name"), c.attribute("value"))
                        && !self.params.iter().any(|(n, _)| n == k)
                    {
                        self.params.push((k.to_string(), v.to_string()));
                    }
                }
                "path" if top && root.tag_name().name() == "scene" => {
                    let value = value("value")?;
                    let mut p = PathBuf::from(&value);
                    if p.is_relative() {
                        p = dir.join(&value);
                        if !p.exists() {
                            p = resolver.resolve(&value);
                        }
                    }
                    if !p.is_dir() {
                        return Err(fail(c, format!("folder '{}' not found", p.display())));
                    }
                    resolver.prepend(p);
                }
                "include" => {
                    let target = value("filename")?;
                    let found = self
                        .include(c, &target, dir, resolver)
                        .map_err(|m| fail(c, m))?;
                    self.includes.insert((index, c.range().start), found.0);
                    let mut inner = resolver.clone();
                    self.read(found.0, &found.1, &mut inner, found.2)?;
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Resolves and reads an included file: its index, directory and
    /// canonical path; or why not.
    fn include(
        &mut self,
        node: Node,
        target: &str,
        dir: &Path,
        resolver: &FileResolver,
    ) -> Result<(usize, PathBuf, PathBuf), String> {
        for a in node.attributes() {
            if !["filename", "name"].contains(&a.name()) {
                return Err(format!("unexpected attribute '{}'", a.name()));
            }
        }
        let mut search = resolver.clone();
        search.prepend(dir.to_path_buf());
        let path = search.resolve(target);
        if !path.is_file() {
            return Err(format!(
                "included file '{target}' not found (searched {})",
                search.searched()
            ));
        }
        let id = canonical(&path);
        let shown = path.display().to_string();
        if let Some(at) = self.chain.iter().position(|(p, _)| *p == id) {
            let mut names: Vec<&str> = self.chain[at..].iter().map(|(_, n)| n.as_str()).collect();
            names.push(&shown);
            return Err(format!("an <include> cycle: {}", names.join(" -> ")));
        }
        if self.chain.len() >= MAX_INCLUDE_DEPTH {
            return Err(format!(
                "<include>s nested more than {MAX_INCLUDE_DEPTH} deep"
            ));
        }
        if self.files.len() >= MAX_FILES {
            return Err(format!("more than {MAX_FILES} scene files are included"));
        }
        let text = std::fs::read(&path)
            .map_err(|e| format!("cannot read included file '{shown}': {e}"))?;
        let text = String::from_utf8(text)
            .map_err(|_| format!("included file '{shown}' is not valid UTF-8"))?;
        self.files.push(SceneFile { name: shown, text });
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok((self.files.len() - 1, dir, id))
    }
}

impl<'a> Loader<'a> {
    /// Checks each file's root and `version`; notes the files older than
    /// 2.0.0, whose names Mitsuba upgrades (one warning per file).
    pub(super) fn read_versions(&mut self) -> Result<(), SceneError> {
        for d in self.src.docs {
            let root = d.doc.root_element();
            if root.tag_name().name() == "scene" {
                self.check_attrs(root, &["version"])?;
            }
            let major = self.major_version(root)?;
            self.old_files.push(major < 2);
            if major < 2 {
                self.warn(
                    root,
                    "a scene file older than version 2.0.0: its camelCase names are upgraded as Mitsuba 3 does",
                );
            }
        }
        Ok(())
    }

    /// The elements that file `index` contributes where it is included
    /// (the main file: the scene's top level): a `<scene>` root's
    /// children, any other root itself.
    pub(super) fn top_level(&self, index: usize) -> Result<Vec<Node<'a, 'a>>, SceneError> {
        let root = self.src.docs[index].doc.root_element();
        if root.tag_name().name() != "scene" {
            return Ok(vec![root]);
        }
        self.child_elements(root)
    }

    /// What the `<include>` element `node` stands for, read by [`gather`].
    pub(super) fn included(&self, node: Node<'a, 'a>) -> Result<Vec<Node<'a, 'a>>, SceneError> {
        let index = self.src.index(node);
        self.top_level(self.includes[&(index, node.range().start)])
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::{FileResolver, MAX_INCLUDE_DEPTH};

    const TRI: &[u8] = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";

    fn scene_file(dir: &Path, name: &str, body: &str) -> std::path::PathBuf {
        write(dir, name, with(body).as_bytes());
        dir.join(name)
    }

    #[test]
    fn path_and_include_resolve_as_in_mitsuba() {
        // Mitsuba 3.9.1 loads this same layout (see the module comment):
        // parts.xml found through <path>, its mesh through the same <path>,
        // its <default> applied (reflectance 0.25).
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir(d.join("assets")).unwrap();
        write(&d.join("assets"), "tri.obj", TRI);
        let parts = r#"<scene version="3.0.0"><default name="refl" value="0.25"/>
            <shape type="obj"><string name="filename" value="tri.obj"/>
            <bsdf type="diffuse"><rgb name="reflectance" value="$refl"/></bsdf></shape></scene>"#;
        write(&d.join("assets"), "parts.xml", parts.as_bytes());
        let main = scene_file(
            d,
            "main.xml",
            r#"<path value="assets"/><include filename="parts.xml"/>
               <shape type="rectangle"><float name="x" value="$refl"/></shape>"#,
        );
        let e = load_scene(&main, &[]).unwrap_err();
        // the default declared in the included file is a parameter of the main one
        assert!(
            e.message.contains("unexpected property 'x'") || e.message.contains("'x'"),
            "{e}"
        );
        let main = scene_file(
            d,
            "main.xml",
            r#"<path value="assets"/><include filename="parts.xml"/>"#,
        );
        let s = load_scene(&main, &[]).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(mesh(&s.shapes[0]).triangles.len(), 1);
        assert_eq!(
            s.shapes[0].bsdf.kind,
            BsdfKind::Diffuse {
                reflectance: Vec3::splat(0.25).into()
            }
        );
        assert!(
            s.shapes[0].origin.contains("parts.xml:2"),
            "{}",
            s.shapes[0].origin
        );
        // a define overrides the included file's default
        let s = load_scene(&main, &[("refl".into(), "0.5".into())]).unwrap();
        assert_eq!(
            s.shapes[0].bsdf.kind,
            BsdfKind::Diffuse {
                reflectance: Vec3::splat(0.5).into()
            }
        );
    }

    #[test]
    fn names_in_included_files_resolve_from_the_main_file() {
        // Mitsuba 3.9.1: a mesh named in sub/inner.xml is looked up in the
        // main file's directory, not in sub/ ("[OBJMesh] ... file not found").
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir(d.join("sub")).unwrap();
        write(&d.join("sub"), "tri.obj", TRI);
        let inner = "<scene version=\"3.0.0\">\n  <shape type=\"obj\"><string name=\"filename\" value=\"tri.obj\"/></shape></scene>";
        write(&d.join("sub"), "inner.xml", inner.as_bytes());
        let main = scene_file(d, "main.xml", r#"<include filename="sub/inner.xml"/>"#);
        let e = load_scene(&main, &[]).unwrap_err();
        assert!(
            e.file.ends_with("inner.xml") && (e.line, e.col) == (2, 3),
            "{e}"
        );
        assert!(e.message.contains("mesh file 'tri.obj' not found"), "{e}");
        // the latest <path> is searched first, then the scene's directory
        std::fs::create_dir(d.join("other")).unwrap();
        write(
            &d.join("other"),
            "tri.obj",
            b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n",
        );
        let main = scene_file(
            d,
            "main.xml",
            r#"<path value="sub"/><path value="other"/><include filename="sub/inner.xml"/>"#,
        );
        let s = load_scene(&main, &[]).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(mesh(&s.shapes[0]).triangles.len(), 2);
        let mut r = FileResolver::new(d);
        assert_eq!(r.resolve("tri.obj"), d.join("tri.obj"));
        r.prepend(d.join("sub"));
        assert_eq!(r.resolve("tri.obj"), d.join("sub/tri.obj"));
        assert_eq!(r.resolve("/abs/x.obj"), Path::new("/abs/x.obj"));
    }

    #[test]
    fn include_errors() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // a cycle names the chain of files
        write(
            d,
            "a.xml",
            b"<scene version=\"3.0.0\"><include filename=\"b.xml\"/></scene>",
        );
        write(
            d,
            "b.xml",
            b"<scene version=\"3.0.0\">\n <include filename=\"a.xml\"/></scene>",
        );
        let main = scene_file(d, "main.xml", r#"<include filename="a.xml"/>"#);
        let e = load_scene(&main, &[]).unwrap_err();
        assert!(
            e.file.ends_with("b.xml") && (e.line, e.col) == (2, 2),
            "{e}"
        );
        let a = d.join("a.xml").display().to_string();
        let b = d.join("b.xml").display().to_string();
        assert!(
            e.message
                .contains(&format!("an <include> cycle: {a} -> {b} -> {a}")),
            "{e}"
        );
        // a file including itself
        write(
            d,
            "self.xml",
            b"<scene version=\"3.0.0\"><include filename=\"self.xml\"/></scene>",
        );
        let main = scene_file(d, "main.xml", r#"<include filename="self.xml"/>"#);
        let e = load_scene(&main, &[]).unwrap_err();
        assert!(e.message.contains("cycle"), "{e}");
        // depth: f0 includes f1 includes ... (no cycle)
        for i in 0..20 {
            let body = format!(
                "<scene version=\"3.0.0\"><include filename=\"f{}.xml\"/></scene>",
                i + 1
            );
            write(d, &format!("f{i}.xml"), body.as_bytes());
        }
        let main = scene_file(d, "main.xml", r#"<include filename="f0.xml"/>"#);
        let e = load_scene(&main, &[]).unwrap_err();
        assert!(
            e.message
                .contains(&format!("nested more than {MAX_INCLUDE_DEPTH} deep")),
            "{e}"
        );
    }

    #[test]
    fn missing_and_bad_files() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // missing file, malformed included file, errors inside it
        let main = scene_file(d, "main.xml", r#"<include filename="nope.xml"/>"#);
        let e = load_scene(&main, &[]).unwrap_err();
        assert!(
            e.message.contains("included file 'nope.xml' not found"),
            "{e}"
        );
        write(d, "bad.xml", b"<scene version=\"3.0.0\">\n<shape></scene>");
        let main = scene_file(d, "main.xml", r#"<include filename="bad.xml"/>"#);
        let e = load_scene(&main, &[]).unwrap_err();
        assert!(
            e.file.ends_with("bad.xml") && e.line == 2 && e.message.starts_with("malformed XML"),
            "{e}"
        );
        write(
            d,
            "bad.xml",
            b"<scene version=\"3.0.0\">\n  <shape type=\"bsplinecurve\"/></scene>",
        );
        let e = load_scene(&main, &[]).unwrap_err();
        assert!(
            e.to_string()
                .contains("bad.xml:2:3: <shape type=\"bsplinecurve\">"),
            "{e}"
        );
        write(d, "bad.xml", b"<scene>\n</scene>");
        let e = load_scene(&main, &[]).unwrap_err();
        assert!(
            e.file.ends_with("bad.xml") && e.message.contains("version"),
            "{e}"
        );
        // <path>: must exist, only at the top level
        let main = scene_file(d, "main.xml", r#"<path value="nowhere"/>"#);
        let e = load_scene(&main, &[]).unwrap_err();
        assert!(
            e.message.contains("folder") && e.message.contains("nowhere"),
            "{e}"
        );
        fails_with(
            r#"<shape type="cube"><path value="."/></shape>"#,
            "a <path> can only be a child of the root <scene>",
        );
    }

    #[test]
    fn includes_inside_elements_are_spliced_there() {
        // Mitsuba 3.9.1 loads this layout (mi.traverse): shape a's BSDF is
        // red.xml's root <bsdf>; shape b gets parts.xml's <scene> children,
        // a BSDF (0.2, 0.3, 0.4) and an area emitter of radiance 2.
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        write(d, "tri.obj", TRI);
        let red = r#"<bsdf version="3.0.0" type="diffuse"><rgb name="reflectance" value="0.7, 0.1, 0.1"/></bsdf>"#;
        write(d, "red.xml", red.as_bytes());
        let parts = r#"<scene version="3.0.0"><bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.3, 0.4"/></bsdf>
            <emitter type="area"><rgb name="radiance" value="2"/></emitter></scene>"#;
        write(d, "parts.xml", parts.as_bytes());
        let main = scene_file(
            d,
            "main.xml",
            r#"<shape type="obj"><string name="filename" value="tri.obj"/><include filename="red.xml"/></shape>
               <shape type="obj"><string name="filename" value="tri.obj"/><include filename="parts.xml"/></shape>"#,
        );
        let s = load_scene(&main, &[]).unwrap_or_else(|e| panic!("{e}"));
        let diffuse = |r: Vec3| BsdfKind::Diffuse {
            reflectance: r.into(),
        };
        assert_eq!(s.shapes[0].bsdf.kind, diffuse(vec3(0.7, 0.1, 0.1)));
        assert_eq!(s.shapes[0].emission, None);
        assert_eq!(s.shapes[1].bsdf.kind, diffuse(vec3(0.2, 0.3, 0.4)));
        assert_eq!(s.shapes[1].emission, Some(Vec3::splat(2.0)));
        // a missing file nested in an element is named as at the top level
        fails_with(
            r#"<shape type="cube"><include filename="x.xml"/></shape>"#,
            "included file 'x.xml' not found",
        );
    }
}
