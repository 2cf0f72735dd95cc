//! `ppm-drive povray-wrap`: the mechanical edits that make a POV-Ray photon
//! scene of the user's own one iteration of memoryless PPM, done on the
//! scene's tokens (comments and layout elsewhere are kept):
//!
//! - `#include "ppm.inc"` after the scene's `#version`, preceded by the
//!   `PPM_*` declarations that carry over what the scene's own global
//!   `photons { }` block set (`jitter`, `max_trace_level`, `adc_bailout`,
//!   `autostop`, `media`); that block is removed, since it would reset
//!   ppm.inc's fixed radius and spacing. Its `spacing`, `count`, `radius`,
//!   `gather` and the like are dropped: the driver sets them (Eq. 16).
//! - `PPM_Shift(...)` in each perspective `camera { }` (also one that names
//!   a `#declare`d camera), with the camera's own values: the seeded
//!   sub-pixel shift, the camera otherwise unchanged.
//! - `photons { reflection on refraction on }` in every light without a
//!   photons block: POV-Ray lets such a light shoot at a target whose flags
//!   allow it, but PPM_Target's union has no flags, so it would shoot none.
//! - Each top-level object whose photons block says `target` is wrapped in
//!   `PPM_Target( )`, and its `target` (with a spacing multiplier) removed.
//! - Strings that name a file next to the original scene (includes, image
//!   maps) become absolute when the wrapped scene is written elsewhere.
//!
//! What it cannot do it lists with the line: a target inside a `#macro`, a
//! loop, a `#declare` or another object; a camera of another type or with a
//! transformation before its look_at; a photons block with directives.

mod camera;
mod globals;
mod target;

use super::scan::{Kind, Token, matching_brace, tokens};
use std::path::Path;

/// The wrapped scene and what was done to it.
#[derive(Debug)]
pub struct Wrapped {
    pub text: String,
    /// What was changed, each with the line in the original.
    pub done: Vec<String>,
    /// What could not be wrapped, each with its line and what to do.
    pub left: Vec<String>,
}

/// Where the original is and where the wrapped scene goes (their
/// directories), for the strings that name files.
pub struct Dirs<'a> {
    pub from: &'a Path,
    pub to: &'a Path,
}

/// Wraps the text of a scene.
pub fn wrap(text: &str, dirs: Option<Dirs>) -> Result<Wrapped, String> {
    let t = tokens(text);
    if t.windows(2).any(|w| {
        w[0].is_word("#include") && w[1].kind == Kind::Str && w[1].text.ends_with("ppm.inc")
    }) {
        return Err("the scene already includes ppm.inc: it is wrapped already".into());
    }
    let mut w = Wrapper::new(text, t);
    w.globals();
    w.cameras();
    w.lights();
    w.targets();
    if let Some(d) = dirs {
        w.relocate(&d);
    }
    Ok(w.finish())
}

/// A replacement of the bytes `start..end` of the original.
struct Edit {
    start: usize,
    end: usize,
    text: String,
}

struct Wrapper<'a> {
    src: &'a str,
    t: Vec<Token>,
    /// For each token, the index of the `{` it is directly inside.
    parent: Vec<Option<usize>>,
    /// For each token, whether it is inside a `#macro`, `#while` or `#for`.
    in_loop: Vec<bool>,
    edits: Vec<Edit>,
    done: Vec<String>,
    left: Vec<String>,
}

impl<'a> Wrapper<'a> {
    fn new(src: &'a str, t: Vec<Token>) -> Self {
        let (mut parent, mut in_loop) = (Vec::with_capacity(t.len()), Vec::with_capacity(t.len()));
        let (mut braces, mut directives): (Vec<usize>, Vec<bool>) = (Vec::new(), Vec::new());
        for (k, tok) in t.iter().enumerate() {
            if tok.is_punct('}') {
                braces.pop();
            }
            parent.push(braces.last().copied());
            in_loop.push(directives.iter().any(|&l| l));
            if tok.is_punct('{') {
                braces.push(k);
            } else if tok.kind == Kind::Word {
                match tok.text.as_str() {
                    "#macro" | "#while" | "#for" => directives.push(true),
                    "#if" | "#ifdef" | "#ifndef" | "#switch" => directives.push(false),
                    "#end" => {
                        directives.pop();
                    }
                    _ => {}
                }
            }
        }
        Wrapper {
            src,
            t,
            parent,
            in_loop,
            edits: Vec::new(),
            done: Vec::new(),
            left: Vec::new(),
        }
    }

    fn line(&self, k: usize) -> usize {
        self.t[k].line
    }

    /// The tokens `from..to` as text, joined by spaces (comments dropped).
    fn text_of(&self, from: usize, to: usize) -> String {
        let parts: Vec<String> = self.t[from..to]
            .iter()
            .map(|t| {
                if t.kind == Kind::Str {
                    format!("\"{}\"", t.text)
                } else {
                    t.text.clone()
                }
            })
            .collect();
        parts.join(" ")
    }

    /// Removes the bytes `start..end`, with their line when nothing else
    /// is left on it.
    fn remove(&mut self, start: usize, end: usize) {
        let ls = self.src[..start].rfind('\n').map_or(0, |n| n + 1);
        let le = self.src[end..]
            .find('\n')
            .map_or(self.src.len(), |n| end + n);
        let blank = |s: &str| s.trim().is_empty();
        if blank(&self.src[ls..start]) && blank(&self.src[end..le]) && le < self.src.len() {
            self.edit(ls, le + 1, "");
        } else {
            self.edit(start, end, "");
        }
    }

    fn edit(&mut self, start: usize, end: usize, text: impl Into<String>) {
        self.edits.push(Edit {
            start,
            end,
            text: text.into(),
        });
    }

    /// Inserts `text` before the token at `k`: on a line of its own when
    /// the token begins its line, else on the token's line.
    fn insert_before(&mut self, k: usize, text: &str) {
        let pos = self.t[k].start;
        let line_start = self.src[..pos].rfind('\n').map_or(0, |n| n + 1);
        let indent = &self.src[line_start..pos];
        if indent.trim().is_empty() {
            let text = format!("{indent}  {text}\n");
            self.edit(line_start, line_start, text);
        } else {
            self.edit(pos, pos, format!(" {text} "));
        }
    }

    /// The block `{` after the keyword at `k`, and its closing brace.
    fn block(&self, k: usize) -> Option<(usize, usize)> {
        let open = k + 1;
        if !self.t.get(open)?.is_punct('{') {
            return None;
        }
        Some((open, matching_brace(&self.t, open)?))
    }

    /// Whether the keyword at `k` is the value of a `#declare X =`.
    fn declared(&self, k: usize) -> bool {
        k > 0 && self.t[k - 1].is_punct('=')
    }

    /// The items directly inside the block `open..close`: each keyword that
    /// `starts` accepts, with the token range of its value.
    fn items(
        &self,
        open: usize,
        close: usize,
        starts: impl Fn(&str) -> bool,
    ) -> Vec<(usize, (usize, usize))> {
        let direct: Vec<usize> = (open + 1..close)
            .filter(|&j| self.parent[j] == Some(open))
            .collect();
        let mut out: Vec<(usize, (usize, usize))> = Vec::new();
        for &j in &direct {
            let t = &self.t[j];
            let begins = t.kind == Kind::Word
                && t.text.starts_with(|c: char| c.is_ascii_alphabetic())
                && starts(&t.text)
                && !(j > 0 && (self.t[j - 1].is_punct('*') || self.t[j - 1].is_punct('+')));
            if begins {
                if let Some(last) = out.last_mut() {
                    last.1.1 = j;
                }
                out.push((j, (j + 1, close)));
            }
        }
        out
    }

    /// Adds photon flags to each light without a photons block. POV-Ray
    /// lets such a light shoot photons at a target whose own flags allow
    /// it, but PPM_Target's union has none: without flags of its own the
    /// light would shoot nothing at it.
    fn lights(&mut self) {
        let bare: Vec<(usize, usize)> = (0..self.t.len())
            .filter(|&k| self.t[k].is_word("light_source"))
            .filter_map(|k| {
                let (open, close) = self.block(k)?;
                let has = (open + 1..close)
                    .any(|j| self.parent[j] == Some(open) && self.t[j].is_word("photons"));
                (!has).then_some((k, close))
            })
            .collect();
        for (k, close) in bare {
            self.done.push(format!(
                "line {}: light_source: photons {{ reflection on refraction on }} added",
                self.line(k)
            ));
            self.insert_before(close, "photons { reflection on refraction on }");
        }
    }

    /// Makes strings that name a file next to the original absolute, when
    /// the wrapped scene goes to another directory.
    fn relocate(&mut self, d: &Dirs) {
        if crate::fsutil::file_key(d.from) == crate::fsutil::file_key(d.to) {
            return;
        }
        let strings: Vec<usize> = (0..self.t.len())
            .filter(|&k| self.t[k].kind == Kind::Str)
            .collect();
        for k in strings {
            let name = &self.t[k].text;
            if name.is_empty() || Path::new(name).is_absolute() || name.contains('"') {
                continue;
            }
            let there = d.from.join(name);
            if there.is_file() && !d.to.join(name).is_file() {
                let abs = std::path::absolute(&there).unwrap_or(there);
                let note = format!(
                    "line {}: \"{name}\" made absolute: {}",
                    self.line(k),
                    abs.display()
                );
                self.done.push(note);
                let (s, e) = (self.t[k].start, self.t[k].end);
                self.edit(s, e, abs.display().to_string());
            }
        }
    }

    fn finish(mut self) -> Wrapped {
        // From the end backwards, so earlier offsets stay valid; at one
        // offset a removal before an insertion; edits of the same range
        // joined in the order they were made (the sort is stable).
        self.edits
            .sort_by_key(|e| (std::cmp::Reverse(e.start), std::cmp::Reverse(e.end)));
        let mut text = self.src.to_string();
        for group in self
            .edits
            .chunk_by(|a, b| (a.start, a.end) == (b.start, b.end))
        {
            let joined: String = group.iter().map(|e| e.text.as_str()).collect();
            text.replace_range(group[0].start..group[0].end, &joined);
        }
        self.done.sort_by_key(|n| line_of(n));
        self.left.sort_by_key(|n| line_of(n));
        Wrapped {
            text,
            done: self.done,
            left: self.left,
        }
    }
}

/// The line number a note starts with ("line N: ...").
fn line_of(note: &str) -> usize {
    note.strip_prefix("line ")
        .and_then(|r| r.split(':').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wrapped(text: &str) -> Wrapped {
        wrap(text, None).unwrap()
    }

    #[test]
    fn the_global_photons_block_becomes_declarations_before_the_include() {
        let w = wrapped(
            "#version 3.6;\nglobal_settings {\n  assumed_gamma 2.2\n  photons {\n    spacing 0.05 // fine\n    \
             jitter 0 autostop 0\n    media 100, 2\n    max_trace_level 9 adc_bailout 1/255\n  }\n}\n",
        );
        let head = "#version 3.6;\n";
        assert!(w.text.starts_with(head), "{}", w.text);
        for d in [
            "#declare PPM_Jitter = 0;",
            "#declare PPM_Autostop = 0;",
            "#declare PPM_Media = 100;",
            "#declare PPM_MediaFactor = 2;",
            "#declare PPM_MaxTraceLevel = 9;",
            "#declare PPM_AdcBailout = 1 / 255;",
            "#declare PPM_AssumedGamma = 2.2;",
        ] {
            let at = w
                .text
                .find(d)
                .unwrap_or_else(|| panic!("{d} in {}", w.text));
            assert!(at < w.text.find("#include \"ppm.inc\"").unwrap());
        }
        assert!(
            !w.text.contains("spacing") && !w.text.contains("photons {"),
            "{}",
            w.text
        );
        assert!(!w.text.contains("assumed_gamma"), "{}", w.text);
        assert!(w.text.contains("global_settings {\n}"), "{}", w.text);
        assert!(
            w.done.iter().any(|n| n.contains("dropped `spacing 0.05`")),
            "{:?}",
            w.done
        );
        assert!(w.left.is_empty());
    }

    #[test]
    fn a_camera_gets_the_shift_with_its_own_values_or_povrays_defaults() {
        let w = wrapped(
            "camera {\n  location <1, 2, -3>\n  right x*image_width/image_height\n  look_at <0, 1, 0>\n  angle 38\n}\n",
        );
        assert!(
            w.text.contains(
                "  angle 38\n  PPM_Shift((< 1 , 2 , - 3 >), (< 0 , 1 , 0 >), y, \
                 (x * image_width / image_height), y, (38))\n}"
            ),
            "{}",
            w.text
        );
        let bare = wrapped("camera { location <0, 0, -5> }");
        assert!(
            bare.text.contains(
                "PPM_Shift((< 0 , 0 , - 5 >), (< 0 , 0 , - 5 >) + z, y, 1.33 * x, y, \
                 degrees(2 * atan(vlength(1.33 * x) / (2 * vlength(z)))))"
            ),
            "{}",
            bare.text
        );
        // A declared camera is read for the values; the shift goes into the
        // block that uses it, before its transformation.
        let named = wrapped(
            "#declare Cam = camera { angle 75 location <0, 1, -3> sky z look_at <0, 1, 0> }\n\
             camera { Cam rotate 10*y }\n",
        );
        assert!(
            named.text.contains(
                "camera { Cam  PPM_Shift((< 0 , 1 , - 3 >), (< 0 , 1 , 0 >), (z), 1.33 * x, y, (75)) rotate 10*y }"
            ),
            "{}",
            named.text
        );
        assert!(
            named.text.contains("#declare Cam = camera { angle 75"),
            "{}",
            named.text
        );
    }

    #[test]
    fn cameras_it_cannot_shift_are_listed() {
        let w = wrapped(
            "camera { orthographic location <0, 0, -5> }\n\
             camera { location <0, 0, -5> rotate 5*x look_at 0 }\n\
             camera { Elsewhere }\n",
        );
        assert!(!w.text.contains("PPM_Shift"), "{}", w.text);
        assert_eq!(w.left.len(), 3, "{:?}", w.left);
        assert!(w.left[0].starts_with("line 1: camera not wrapped (a orthographic camera"));
        assert!(w.left[1].contains("a transformation comes before its look_at"));
        assert!(w.left[2].contains("Elsewhere is not declared in this file"));
    }

    #[test]
    fn bare_lights_get_photon_flags_and_others_are_kept() {
        let w = wrapped(
            "light_source { <0, 5, 0> rgb 1 }\n\
             light_source {\n  <1, 5, 0> rgb 1\n  photons { refraction off reflection off }\n}\n",
        );
        assert!(
            w.text
                .starts_with("\n// Wrapped by `ppm-drive povray-wrap`: render with\n"),
            "{}",
            w.text
        );
        assert!(
            w.text.contains(
                "light_source { <0, 5, 0> rgb 1  photons { reflection on refraction on } }"
            ),
            "{}",
            w.text
        );
        assert!(
            w.text
                .contains("photons { refraction off reflection off }\n}")
        );
        assert_eq!(w.text.matches("reflection on").count(), 1);
    }

    #[test]
    fn top_level_targets_are_wrapped_and_their_target_removed() {
        let w = wrapped(
            "sphere { 0, 1 photons { target 1.0 refraction on } }\n\
             object { Thing\n  photons {\n    target\n    reflection on\n  }\n}\n",
        );
        assert!(
            w.text
                .contains("PPM_Target(sphere { 0, 1 photons {  refraction on } })"),
            "{}",
            w.text
        );
        assert!(
            w.text
                .contains("PPM_Target(object { Thing\n  photons {\n    reflection on\n  }\n})"),
            "{}",
            w.text
        );
        assert!(!w.text.contains("target"), "{}", w.text);
    }

    #[test]
    fn a_target_made_by_a_macro_is_wrapped_where_the_macro_is_used() {
        let w = wrapped(
            "#macro PT(R)\n photons { target reflection R }\n#end\n\
             sphere { 0, 1 PT(on) }\n\
             union { box { 0, 1 PT(off) } }\n",
        );
        assert!(
            w.text.contains("PPM_Target(sphere { 0, 1 PT(on) })"),
            "{}",
            w.text
        );
        assert!(!w.text.contains("target"), "{}", w.text);
        assert_eq!(w.left.len(), 1, "{:?}", w.left);
        assert!(
            w.left[0].starts_with("line 5: PT(...) makes a photon target"),
            "{:?}",
            w.left
        );
    }

    #[test]
    fn targets_it_cannot_wrap_are_listed_and_kept() {
        let w = wrapped(
            "#declare G = sphere { 0, 1 photons { target } }\n\
             union { sphere { 0, 1 photons { target } } }\n\
             #while (I < 3) sphere { I, 1 photons { target } } #end\n",
        );
        assert_eq!(w.text.matches("target").count(), 3, "{}", w.text);
        assert!(!w.text.contains("PPM_Target("));
        let why: Vec<&str> = w.left.iter().map(String::as_str).collect();
        assert!(
            why[0].contains("the sphere is a #declare'd value"),
            "{why:?}"
        );
        assert!(
            why[1].contains("the sphere is part of another object"),
            "{why:?}"
        );
        assert!(
            why[2].contains("inside a #macro, #while or #for"),
            "{why:?}"
        );
    }

    #[test]
    fn a_wrapped_scene_is_refused_and_files_next_to_the_original_become_absolute() {
        let err = wrap("#include \"ppm.inc\"\n", None).unwrap_err();
        assert!(err.contains("wrapped already"), "{err}");
        let from = tempfile::tempdir().unwrap();
        let to = tempfile::tempdir().unwrap();
        std::fs::write(from.path().join("lemon.inc"), "").unwrap();
        let text = "#include \"colors.inc\"\n#include \"lemon.inc\"\n";
        let dirs = Dirs {
            from: from.path(),
            to: to.path(),
        };
        let w = wrap(text, Some(dirs)).unwrap();
        let abs = std::path::absolute(from.path().join("lemon.inc")).unwrap();
        assert!(
            w.text.contains(&format!("#include \"{}\"", abs.display())),
            "{}",
            w.text
        );
        assert!(w.text.contains("#include \"colors.inc\""));
        let same = wrap(
            text,
            Some(Dirs {
                from: from.path(),
                to: from.path(),
            }),
        )
        .unwrap();
        assert!(same.text.contains("#include \"lemon.inc\""));
    }
}
