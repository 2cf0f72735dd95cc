//! Element and property values: a plugin element (`<bsdf type="...">`
//! etc.) read into an [`Element`] with its typed properties and nested
//! objects, the typed getters that element files read them with (each
//! marks the property as queried), transforms, and the report of
//! properties nobody queried ([`Element::reject_unused`] as an error,
//! [`Loader::warn_unused`] as warnings), as Mitsuba 3's `Properties` and
//! pbrt-v4's `ReportUnused` do.
//!
//! Uses the document pass ([`Loader`]: `$name` substitution, name upgrades,
//! attribute checks) and [`Source`] for positions in messages; knows nothing
//! of any element kind.

use std::cell::Cell;
use std::fmt;

use roxmltree::Node;

use super::spectrum::{Role, Spectrum};
use super::{Loader, SceneError, Source, describe};
use crate::math::{Transform, Vec3, vec3};
use crate::scene::{Rgb, Texture};

/// Tags of property elements.
pub(super) const PROPERTY_TAGS: &[&str] = &[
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
/// Tags of plugin elements, which nest as objects.
pub(super) const OBJECT_TAGS: &[&str] = &[
    "bsdf",
    "emitter",
    "shape",
    "sensor",
    "film",
    "sampler",
    "rfilter",
    "integrator",
    "medium",
    "phase",
];

/// The value of a property element.
#[derive(Clone, Debug)]
pub(super) enum Value {
    Int(i64),
    Float(f64),
    Bool(bool),
    Str(String),
    Rgb([f64; 3]),
    /// A `<spectrum>`: uniform or wavelength:value pairs (`spectrum.rs`),
    /// turned into RGB by the getter that reads it.
    Spectrum(Spectrum),
    /// `<point>` or `<vector>`.
    Xyz([f64; 3]),
    Transform(Transform),
    /// A nested `<texture>` (or a `<ref>` to one), read.
    Texture(Texture),
}

impl Value {
    fn kind(&self) -> &'static str {
        match self {
            Value::Int(_) => "an integer",
            Value::Float(_) => "a float",
            Value::Bool(_) => "a boolean",
            Value::Str(_) => "a string",
            Value::Rgb(_) => "an rgb colour",
            Value::Spectrum(_) => "a spectrum",
            Value::Xyz(_) => "a point/vector",
            Value::Transform(_) => "a transform",
            Value::Texture(_) => "a texture",
        }
    }
}

/// One property of an element, and whether a getter has queried it.
pub(super) struct Property<'a> {
    pub name: String,
    pub value: Value,
    pub node: Node<'a, 'a>,
    used: Cell<bool>,
}

/// One plugin element (`<bsdf type="...">` etc.) with its properties and
/// nested objects (`ref`s not yet resolved).
pub(super) struct Element<'a> {
    pub node: Node<'a, 'a>,
    properties: Vec<Property<'a>>,
    pub nested: Vec<Node<'a, 'a>>,
    src: Source<'a>,
}

impl<'a> Element<'a> {
    /// Property `name`, marked as queried.
    pub fn query(&self, name: &str) -> Option<&Property<'a>> {
        let p = self.properties.iter().find(|p| p.name == name)?;
        p.used.set(true);
        Some(p)
    }

    /// Whether property `name` is given (without marking it queried).
    pub fn has(&self, name: &str) -> bool {
        self.properties.iter().any(|p| p.name == name)
    }

    /// Marks properties as accepted (and ignored).
    pub fn ignore(&self, names: &[&str]) {
        for n in names {
            self.query(n);
        }
    }

    pub fn err(&self, node: Node, msg: impl fmt::Display) -> SceneError {
        self.src.err(node, msg)
    }

    pub fn fail<T>(&self, node: Node, msg: impl fmt::Display) -> Result<T, SceneError> {
        Err(self.err(node, msg))
    }

    /// An error at property `name`, which must be present.
    pub fn fail_at_property<T>(&self, name: &str, msg: impl fmt::Display) -> Result<T, SceneError> {
        let p = self.query(name).expect("present");
        self.fail(p.node, msg)
    }

    /// Fails on the first property that no getter queried; `takes` lists
    /// the ones the plugin takes.
    pub fn reject_unused(&self, takes: &str) -> Result<(), SceneError> {
        if let Some(p) = self.unused().next() {
            return self.fail(
                p.node,
                format!(
                    "{} has no property '{}' (it takes: {takes})",
                    describe(self.node),
                    p.name
                ),
            );
        }
        Ok(())
    }

    fn unused(&self) -> impl Iterator<Item = &Property<'a>> {
        self.properties.iter().filter(|p| !p.used.get())
    }

    // --- typed getters ---------------------------------------------------

    /// The error for property `p` given as the wrong type.
    pub fn type_mismatch(&self, p: &Property, want: &str) -> SceneError {
        self.err(
            p.node,
            format!("'{}' must be {want}, not {}", p.name, p.value.kind()),
        )
    }

    /// Property `name` as `pick` reads it, `None` if absent; an error
    /// saying it must be `want` if `pick` refuses its type.
    fn get_as<T>(
        &self,
        name: &str,
        want: &str,
        pick: impl Fn(&Property<'a>) -> Option<T>,
    ) -> Result<Option<T>, SceneError> {
        match self.query(name) {
            None => Ok(None),
            Some(p) => pick(p).map(Some).ok_or_else(|| self.type_mismatch(p, want)),
        }
    }

    pub fn get_float(&self, name: &str) -> Result<Option<f64>, SceneError> {
        self.get_as(name, "a float", |p| match p.value {
            Value::Float(v) => Some(v),
            Value::Int(v) => Some(v as f64),
            _ => None,
        })
    }

    pub fn get_int(&self, name: &str) -> Result<Option<i64>, SceneError> {
        self.get_as(name, "an integer", |p| match p.value {
            Value::Int(v) => Some(v),
            _ => None,
        })
    }

    pub fn get_bool(&self, name: &str) -> Result<Option<bool>, SceneError> {
        self.get_as(name, "a boolean", |p| match p.value {
            Value::Bool(v) => Some(v),
            _ => None,
        })
    }

    pub fn get_string(&self, name: &str) -> Result<Option<String>, SceneError> {
        self.get_as(name, "a string", |p| match &p.value {
            Value::Str(v) => Some(v.clone()),
            _ => None,
        })
    }

    pub fn get_xyz(&self, name: &str) -> Result<Option<[f64; 3]>, SceneError> {
        self.get_as(name, "a point or vector", |p| match p.value {
            Value::Xyz(v) => Some(v),
            _ => None,
        })
    }

    /// A `<transform>` property with its element (for messages about it).
    pub fn get_transform(
        &self,
        name: &str,
    ) -> Result<Option<(Transform, Node<'a, 'a>)>, SceneError> {
        self.get_as(name, "a <transform>", |p| match p.value {
            Value::Transform(t) => Some((t, p.node)),
            _ => None,
        })
    }

    /// The `to_world` transform, identity if absent.
    pub fn to_world(&self) -> Result<Transform, SceneError> {
        Ok(self
            .get_transform("to_world")?
            .map_or(Transform::IDENTITY, |(t, _)| t))
    }

    /// A colour: `rgb`, `spectrum`, or a plain number (gray), as
    /// Mitsuba's `props.texture(...)` accepts; a spectrum as a reflectance
    /// ([`Role::Reflectance`]). `non_negative` rejects negative channels
    /// (albedos, emission).
    pub fn get_rgb(&self, name: &str, default: f64, non_negative: bool) -> Result<Rgb, SceneError> {
        self.get_colour(name, default, non_negative, Role::Reflectance)
    }

    /// A colour as [`Element::get_rgb`], a spectrum read as an unbounded
    /// parameter (Mitsuba's `get_unbounded_texture`: a conductor's `eta`
    /// and `k`); negative channels are refused.
    pub fn get_unbounded_rgb(&self, name: &str, default: f64) -> Result<Rgb, SceneError> {
        self.get_colour(name, default, true, Role::Unbounded)
    }

    /// A colour as [`Element::get_rgb`], a spectrum read as emission
    /// (Mitsuba's `get_emissive_texture`); negative channels are refused.
    pub fn get_emission(&self, name: &str, default: f64) -> Result<Rgb, SceneError> {
        self.get_colour(name, default, true, Role::Emission)
    }

    fn get_colour(
        &self,
        name: &str,
        default: f64,
        non_negative: bool,
        role: Role,
    ) -> Result<Rgb, SceneError> {
        let Some(p) = self.query(name) else {
            return Ok(Vec3::splat(default as f32));
        };
        let c = match &p.value {
            Value::Rgb(c) => *c,
            Value::Spectrum(s) => s.to_rgb(role),
            Value::Float(v) => [*v; 3],
            Value::Int(v) => [*v as f64; 3],
            _ => return Err(self.type_mismatch(p, "a colour (<rgb> or <spectrum>)")),
        };
        if non_negative && c.iter().any(|&v| v < 0.0) {
            return self.fail(p.node, format!("'{name}' must not be negative"));
        }
        Ok(vec3(c[0] as f32, c[1] as f32, c[2] as f32))
    }

    /// A reflectance: a nested `<texture>` (or a `<ref>` to one) or a
    /// colour as [`Element::get_rgb`] reads it.
    /// A `<texture>` given for a number-valued parameter (Mitsuba's
    /// `eval_1`: the texture's luminance), or `None` when the property is
    /// absent or not a texture (then read it with [`Element::get_float`]).
    /// Mitsuba's checkerboard read as a float (`eval_1`,
    /// src/textures/checkerboard.cpp) gives `color0` where its colour
    /// `eval` gives `color1` and the other way round (`!=` against `==`):
    /// swapped here, so that the same squares come out as in Mitsuba.
    pub fn get_float_texture(&self, name: &str) -> Option<Texture> {
        let p = self.properties.iter().find(|p| p.name == name)?;
        let Value::Texture(t) = &p.value else {
            return None;
        };
        p.used.set(true);
        let mut t = t.clone();
        if let Texture::Checkerboard { color0, color1, .. } = &mut t {
            std::mem::swap(color0, color1);
        }
        Some(t)
    }

    pub fn get_texture(
        &self,
        name: &str,
        default: f64,
        non_negative: bool,
    ) -> Result<Texture, SceneError> {
        if let Some(p) = self.properties.iter().find(|p| p.name == name)
            && let Value::Texture(t) = &p.value
        {
            p.used.set(true);
            return Ok(t.clone());
        }
        self.get_rgb(name, default, non_negative)
            .map(Texture::Const)
    }
}

/// Splits a list of numbers on commas and whitespace.
fn number_tokens(s: &str) -> Vec<&str> {
    s.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .collect()
}

/// Mitsuba's upgrade of files older than 2.0.0 (`upgrade_from_v1` in
/// `src/core/parser.cpp`): `uoffset`, `voffset`, `uscale` and `vscale`
/// become `to_uv` = scale · translate. Mitsuba 3.9.1 on a 0.6.0
/// checkerboard with uscale 4 and voffset 0.5: to_uv [[4,0,0],[0,1,0.5]].
fn upgrade_uv(el: &mut Element) -> Result<(), SceneError> {
    const KEYS: [&str; 4] = ["uoffset", "voffset", "uscale", "vscale"];
    let mut v = [0.0, 0.0, 1.0, 1.0];
    let mut at = None;
    for (k, slot) in KEYS.iter().zip(&mut v) {
        if let Some(x) = el.get_float(k)? {
            *slot = x;
            at = el.query(k).map(|p| p.node);
        }
    }
    let Some(node) = at else {
        return Ok(());
    };
    el.properties
        .retain(|p| !KEYS.contains(&p.name.as_str()) && p.name != "to_uv");
    let t =
        Transform::scale([v[2], v[3], 1.0]).then_after(&Transform::translate([v[0], v[1], 0.0]));
    el.properties.push(Property {
        name: "to_uv".into(),
        value: Value::Transform(t),
        node,
        used: Cell::new(false),
    });
    Ok(())
}

impl<'a> Loader<'a> {
    /// Parses a plugin element's properties and collects its nested objects.
    pub(super) fn element(&self, node: Node<'a, 'a>) -> Result<Element<'a>, SceneError> {
        self.check_attrs(node, &["type", "id", "name"])?;
        self.required_attr(node, "type")?;
        let mut el = Element {
            node,
            properties: Vec::new(),
            nested: Vec::new(),
            src: self.src,
        };
        for c in self.child_elements(node)? {
            let tag = self.tag(c);
            let texture = self.texture_property(node, c, &tag)?;
            if PROPERTY_TAGS.contains(&tag.as_str()) || texture.is_some() {
                let (name, value) = match texture {
                    Some(named) => named,
                    None => self.property(c, &tag)?,
                };
                if let Some(prev) = el.properties.iter().find(|p| p.name == name) {
                    let (l, col) = self.src.pos(prev.node);
                    return self.fail(
                        c,
                        format!("property '{name}' is already set at line {l}:{col}"),
                    );
                }
                el.properties.push(Property {
                    name,
                    value,
                    node: c,
                    used: Cell::new(false),
                });
            } else if OBJECT_TAGS.contains(&tag.as_str()) || tag == "ref" {
                el.nested.push(c);
            } else if tag == "default" {
                // gathered up front
            } else {
                self.unexpected(c, &tag, Some(node))?;
            }
        }
        if self.is_old(node) {
            upgrade_uv(&mut el)?;
        }
        Ok(el)
    }

    /// Warns about every property not queried (plugins whose type is ignored).
    pub(super) fn warn_unused(&mut self, el: &Element<'a>) {
        for p in el.unused() {
            let msg = format!(
                "property '{}' of {} is ignored by ppm-drive",
                p.name,
                describe(el.node)
            );
            self.warn(p.node, msg);
        }
    }

    fn property(&self, node: Node<'a, 'a>, tag: &str) -> Result<(String, Value), SceneError> {
        if tag == "spectrum" && node.has_attribute("type") {
            let name = self.property_name(node)?;
            return Ok((name, self.spectrum_plugin(node)?));
        }
        let allowed: &[&str] = match tag {
            "point" | "vector" => &["name", "value", "x", "y", "z"],
            "spectrum" => &["name", "value", "filename"],
            "transform" => &["name"],
            _ => &["name", "value"],
        };
        self.check_attrs(node, allowed)?;
        let name = self.property_name(node)?;
        if tag != "transform" && !self.child_elements(node)?.is_empty() {
            return self.fail(node, "a property element cannot have children");
        }
        let value = match tag {
            "point" | "vector" => Value::Xyz(self.xyz(node, 0.0)?),
            "transform" => Value::Transform(self.transform(node)?),
            "spectrum" => self.spectrum_value(node)?,
            _ => self.scalar_value(node, tag, &self.required_attr(node, "value")?)?,
        };
        Ok((name, value))
    }

    /// The value of a property element other than a point, vector or
    /// transform, from its `value` attribute `v`.
    fn scalar_value(&self, node: Node, tag: &str, v: &str) -> Result<Value, SceneError> {
        Ok(match tag {
            "integer" => Value::Int(
                v.trim()
                    .parse()
                    .map_err(|_| self.err(node, format!("'{v}' is not an integer")))?,
            ),
            "float" => Value::Float(self.number(node, v)?),
            "boolean" => match v.trim().to_lowercase().as_str() {
                "true" => Value::Bool(true),
                "false" => Value::Bool(false),
                v => return self.fail(node, format!("'{v}' is not a boolean (true or false)")),
            },
            "string" => Value::Str(v.to_string()),
            "rgb" => match self.numbers(node, v)?.as_slice() {
                [g] => Value::Rgb([*g; 3]),
                [r, g, b] => Value::Rgb([*r, *g, *b]),
                _ => return self.fail(node, format!("rgb needs 1 or 3 numbers, not \"{v}\"")),
            },
            _ => unreachable!("not a property tag: {tag}"),
        })
    }

    // --- numbers ---------------------------------------------------------

    fn number(&self, node: Node, s: &str) -> Result<f64, SceneError> {
        match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v.abs() <= f32::MAX as f64 => Ok(v),
            Ok(v) if v.is_finite() => self.fail(
                node,
                format!(
                    "'{s}' is beyond single precision (about 3.4e38), in which the renderer computes"
                ),
            ),
            _ => self.fail(node, format!("'{s}' is not a finite number")),
        }
    }

    fn numbers(&self, node: Node, s: &str) -> Result<Vec<f64>, SceneError> {
        number_tokens(s)
            .into_iter()
            .map(|t| self.number(node, t))
            .collect()
    }

    /// `x`/`y`/`z` attributes (missing ones take `default`) or `value` with
    /// one number (all three) or three (Mitsuba's `expand_value_to_xyz`).
    fn xyz(&self, node: Node, default: f64) -> Result<[f64; 3], SceneError> {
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

    /// Attribute `key` as exactly three numbers.
    fn triple_attr(&self, node: Node, key: &str) -> Result<[f64; 3], SceneError> {
        let s = self.required_attr(node, key)?;
        match self.numbers(node, &s)?.as_slice() {
            [a, b, c] => Ok([*a, *b, *c]),
            _ => self.fail(node, format!("'{key}' must have 3 numbers, not \"{s}\"")),
        }
    }

    // --- transforms --------------------------------------------------------

    fn transform(&self, node: Node<'a, 'a>) -> Result<Transform, SceneError> {
        let mut t = Transform::IDENTITY;
        for op in self.child_elements(node)? {
            let m = self.transform_op(op)?;
            // Mitsuba composes in file order: each operation is applied
            // after the previous ones (xml.cpp: `transform = op * transform`).
            t = m.then_after(&t);
        }
        Ok(t)
    }

    /// One operation inside a `<transform>`.
    fn transform_op(&self, op: Node) -> Result<Transform, SceneError> {
        Ok(match self.tag(op).as_str() {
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
                let angle = self.required_attr(op, "angle")?;
                let angle = self.number(op, &angle)?;
                if axis == [0.0; 3] {
                    return self.fail(op, "the rotation axis is zero");
                }
                Transform::rotate_as_given(axis, angle)
            }
            "matrix" => {
                self.check_attrs(op, &["value"])?;
                let v = self.numbers(op, &self.required_attr(op, "value")?)?;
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
            "lookat" => self.look_at(op)?,
            _ => {
                return self.fail(
                    op,
                    "a <transform> may only contain translate, rotate, scale, matrix and lookat",
                );
            }
        })
    }

    fn look_at(&self, op: Node) -> Result<Transform, SceneError> {
        self.check_attrs(op, &["origin", "target", "up"])?;
        let origin = self.triple_attr(op, "origin")?;
        let target = self.triple_attr(op, "target")?;
        let mut up = if op.has_attribute("up") {
            self.triple_attr(op, "up")?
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
        Transform::look_at(origin, target, up).map_err(|e| self.err(op, e))
    }
}

#[cfg(test)]
#[path = "props_tests.rs"]
mod tests;
