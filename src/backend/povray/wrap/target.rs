//! The target edit of `povray-wrap`: each top-level object whose photons
//! block says `target` (or that uses a `#macro` whose block does) wrapped
//! in `PPM_Target( )` with its `target` removed, and the targets it cannot
//! wrap listed.

use super::Wrapper;
use crate::backend::povray::scan::Kind;

/// POV-Ray's object keywords: what `PPM_Target` can take.
const OBJECTS: &[&str] = &[
    "bicubic_patch",
    "blob",
    "box",
    "cone",
    "cubic",
    "cylinder",
    "difference",
    "disc",
    "height_field",
    "intersection",
    "isosurface",
    "julia_fractal",
    "lathe",
    "lemon",
    "merge",
    "mesh",
    "mesh2",
    "object",
    "ovus",
    "parametric",
    "plane",
    "poly",
    "polygon",
    "polynomial",
    "prism",
    "quadric",
    "quartic",
    "smooth_triangle",
    "sor",
    "sphere",
    "sphere_sweep",
    "superellipsoid",
    "text",
    "torus",
    "triangle",
    "union",
];

impl Wrapper<'_> {
    /// Wraps each top-level target object in `PPM_Target( )`: the object
    /// whose photons block says `target`, or that uses a `#macro` whose
    /// photons block does.
    pub(super) fn targets(&mut self) {
        let ks: Vec<usize> = (0..self.t.len())
            .filter(|&k| self.t[k].is_word("target"))
            .collect();
        let mut wrapped = Vec::new();
        for k in ks {
            let line = self.line(k);
            let objects = match (self.target_object(k), self.macro_uses(k)) {
                (Ok(obj), _) => vec![Ok(obj)],
                (Err(_), Some(uses)) if !uses.is_empty() => uses,
                (Err(why), _) => {
                    self.left.push(format!(
                        "line {line}: photon target not wrapped ({why}): wrap the top-level \
                         object that uses it in PPM_Target(...) and remove its `target` by hand"
                    ));
                    continue;
                }
            };
            self.remove_target(k);
            for obj in objects {
                match obj {
                    Ok((kw, close)) if !wrapped.contains(&kw) => {
                        wrapped.push(kw);
                        self.wrap_target(kw, close);
                    }
                    Ok(_) => {}
                    Err(note) => self.left.push(note),
                }
            }
        }
    }

    /// Removes the `target` at `k` and its spacing multiplier, if any.
    fn remove_target(&mut self, k: usize) {
        let end = match self.t.get(k + 1) {
            Some(n)
                if n.kind == Kind::Word
                    && n.text.starts_with(|c: char| c.is_ascii_digit() || c == '.') =>
            {
                k + 1
            }
            _ => k,
        };
        let (s, e) = (self.t[k].start, self.t[end].end);
        self.remove(s, e);
    }

    fn wrap_target(&mut self, kw: usize, close: usize) {
        let (a, b) = (self.t[kw].start, self.t[close].end);
        self.edit(a, a, "PPM_Target(");
        self.edit(b, b, ")");
        self.done.push(format!(
            "line {}: {}: wrapped in PPM_Target (its `target` removed)",
            self.line(kw),
            self.t[kw].text
        ));
    }

    /// When the `target` at `k` is in the photons block of a `#macro`'s
    /// body (outside any braces there), the objects that use the macro: each
    /// top-level one, or a note for one that is not.
    fn macro_uses(&self, k: usize) -> Option<Vec<Result<(usize, usize), String>>> {
        let photons_open = self.parent[k]?;
        if self.parent[photons_open].is_some() {
            return None;
        }
        let m = (0..photons_open)
            .rev()
            .find(|&j| self.t[j].is_word("#macro"))?;
        let name = self.t.get(m + 1)?.text.clone();
        let uses = (0..self.t.len())
            .filter(|&j| {
                j != m + 1
                    && self.t[j].text == name
                    && self.t.get(j + 1).is_some_and(|n| n.is_punct('('))
            })
            .map(|j| {
                let open = self.parent[j].ok_or(format!(
                    "line {}: {name}(...) outside an object",
                    self.line(j)
                ))?;
                self.top_level_object(open - 1).map_err(|why| {
                    format!(
                        "line {}: {name}(...) makes a photon target that is not wrapped ({why}): \
                         it has no target now; wrap the top-level object in PPM_Target(...)",
                        self.line(j)
                    )
                })
            })
            .collect();
        Some(uses)
    }

    /// The object keyword and closing brace of the top-level object whose
    /// photons block holds the `target` at `k`.
    fn target_object(&self, k: usize) -> Result<(usize, usize), String> {
        let photons_open = self.parent[k].ok_or("not inside a photons block")?;
        if photons_open == 0 || !self.t[photons_open - 1].is_word("photons") {
            return Err("not inside a photons block".into());
        }
        let open = self.parent[photons_open - 1].ok_or("a photons block outside an object")?;
        self.top_level_object(open.checked_sub(1).ok_or("no object")?)
    }

    /// The closing brace of the object whose keyword is at `kw`, if it is a
    /// top-level object of the scene.
    fn top_level_object(&self, kw: usize) -> Result<(usize, usize), String> {
        let kind = &self.t[kw].text;
        if !OBJECTS.contains(&kind.as_str()) {
            return Err(format!("inside `{kind}`, not an object"));
        }
        if self.parent[kw].is_some() {
            return Err(format!("the {kind} is part of another object or block"));
        }
        if self.declared(kw) {
            return Err(format!("the {kind} is a #declare'd value"));
        }
        if self.in_loop[kw] {
            return Err(format!("the {kind} is inside a #macro, #while or #for"));
        }
        let (_, close) = self.block(kw).ok_or("no block")?;
        Ok((kw, close))
    }
}
