//! The camera edit of `povray-wrap`: `PPM_Shift(...)` in each perspective
//! camera that is not a declaration, with the camera's own vectors (or
//! POV-Ray's defaults), and the cameras it cannot shift listed.

use super::Wrapper;
use crate::backend::povray::scan::Kind;

/// A camera's keywords (an item of the block starts at each).
const CAMERA_ITEMS: &[&str] = &[
    "perspective",
    "orthographic",
    "fisheye",
    "ultra_wide_angle",
    "omnimax",
    "panoramic",
    "cylinder",
    "spherical",
    "mesh_camera",
    "user_defined",
    "location",
    "look_at",
    "angle",
    "right",
    "up",
    "direction",
    "sky",
    "focal_point",
    "aperture",
    "blur_samples",
    "confidence",
    "variance",
    "normal",
    "bokeh",
    "translate",
    "rotate",
    "scale",
    "matrix",
    "transform",
];

const CAMERA_TYPES: &[&str] = &[
    "orthographic",
    "fisheye",
    "ultra_wide_angle",
    "omnimax",
    "panoramic",
    "cylinder",
    "spherical",
    "mesh_camera",
    "user_defined",
];

const TRANSFORMS: &[&str] = &["translate", "rotate", "scale", "matrix", "transform"];

/// What the camera's vectors are (POV-Ray's defaults where absent).
const GEOMETRY: &[&str] = &[
    "location",
    "look_at",
    "angle",
    "right",
    "up",
    "direction",
    "sky",
];

impl Wrapper<'_> {
    /// Adds `PPM_Shift` to each camera that is not a declaration.
    pub(super) fn cameras(&mut self) {
        let ks: Vec<usize> = (0..self.t.len())
            .filter(|&k| self.t[k].is_word("camera") && !self.declared(k))
            .collect();
        for k in ks {
            let Some((open, close)) = self.block(k) else {
                continue;
            };
            match self.camera_shift(open, close) {
                Ok((at, call)) => {
                    self.done.push(format!(
                        "line {}: camera: PPM_Shift added (the seeded sub-pixel shift)",
                        self.line(k)
                    ));
                    self.insert_before(at, &call);
                }
                Err(why) => self.left.push(format!(
                    "line {}: camera not wrapped ({why}): every iteration traces the same \
                     pixel centres; write PPM_Camera(...) or add PPM_Shift(...) by hand",
                    self.line(k)
                )),
            }
        }
    }

    /// The token before which `PPM_Shift(...)` goes in the camera block
    /// `open..close`, and the call, or why there is none.
    fn camera_shift(&self, open: usize, close: usize) -> Result<(usize, String), String> {
        let mut items = Vec::new();
        let first = open + 1;
        let named = self.t[first].kind == Kind::Word
            && self.t[first]
                .text
                .starts_with(|c: char| c.is_ascii_alphabetic())
            && !CAMERA_ITEMS.contains(&self.t[first].text.as_str());
        if first < close && named {
            // camera { Name ... }: the declared camera's items come first.
            let name = &self.t[first].text;
            let decl = (0..self.t.len().saturating_sub(4)).find(|&j| {
                self.t[j].is_word("#declare")
                    && self.t[j + 1].text == *name
                    && self.t[j + 2].is_punct('=')
                    && self.t[j + 3].is_word("camera")
            });
            let Some((dopen, dclose)) = decl.and_then(|j| self.block(j + 3)) else {
                return Err(format!("{name} is not declared in this file"));
            };
            items.extend(self.items(dopen, dclose, |w| CAMERA_ITEMS.contains(&w)));
        }
        let own = self.items(open, close, |w| CAMERA_ITEMS.contains(&w));
        items.extend(own.iter().copied());
        let name = |&(k, _): &(usize, (usize, usize))| self.t[k].text.as_str();
        if let Some(kind) = items.iter().map(name).find(|n| CAMERA_TYPES.contains(n)) {
            return Err(format!(
                "a {kind} camera; PPM_Shift is for perspective ones"
            ));
        }
        let first_transform = own.iter().position(|i| TRANSFORMS.contains(&name(i)));
        if let Some(f) = first_transform
            && own[f..].iter().any(|i| GEOMETRY.contains(&name(i)))
        {
            return Err("a transformation comes before its look_at or angle".into());
        }
        let value = |key: &str| {
            items
                .iter()
                .rev()
                .find(|i| name(i) == key)
                .map(|&(_, (a, b))| format!("({})", self.text_of(a, b)))
        };
        let location = value("location").unwrap_or("<0, 0, 0>".into());
        let direction = value("direction").unwrap_or("z".into());
        let right = value("right").unwrap_or("1.33 * x".into());
        let look_at = value("look_at").unwrap_or(format!("{location} + {direction}"));
        let angle = value("angle").unwrap_or(format!(
            "degrees(2 * atan(vlength({right}) / (2 * vlength({direction}))))"
        ));
        let call = format!(
            "PPM_Shift({location}, {look_at}, {}, {right}, {}, {angle})",
            value("sky").unwrap_or("y".into()),
            value("up").unwrap_or("y".into()),
        );
        let at = first_transform.map_or(close, |f| own[f].0);
        Ok((at, call))
    }
}
