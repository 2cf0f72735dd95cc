//! `<film type="hdrfilm">` → the image size, and its `<rfilter>`.
//!
//! Film properties: `width`, `height` (default 768 × 576); `pixel_format`,
//! `component_format`, `file_format`, `sample_border`, `banner`,
//! `high_quality_edges` are accepted and ignored; a crop window other than
//! the whole film is an error. The renderer jitters samples over each pixel
//! (a box of radius 0.5): a `box` rfilter of another `radius` and the other
//! known filters (`stddev`, `radius`, `B`, `C`, `lobes` accepted) load with a
//! warning.

use roxmltree::Node;

use super::{Loader, SceneError};

impl<'a> Loader<'a> {
    /// The film's `(width, height)`.
    pub(super) fn film(&mut self, node: Node<'a, 'a>) -> Result<(usize, usize), SceneError> {
        self.type_among(node, "film", &["hdrfilm"])?;
        let el = self.element(node)?;
        let mut size = [768usize, 576];
        for (k, key) in ["width", "height"].iter().enumerate() {
            if let Some(v) = el.get_int(key)? {
                if v <= 0 || v > 1 << 20 {
                    return el.fail_at_property(
                        key,
                        format!("the film {key} must be positive, not {v}"),
                    );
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
            if let Some(v) = el.get_int(key)?
                && v != whole
            {
                return el
                    .fail_at_property(key, "cropping is not supported; render the whole film");
            }
        }
        el.ignore(&[
            "pixel_format",
            "component_format",
            "file_format",
            "sample_border",
            "banner",
            "high_quality_edges",
        ]);
        el.reject_unused(
            "width, height, pixel_format, component_format, file_format, sample_border",
        )?;
        let mut filter_seen = false;
        for r in el.nested.iter().copied() {
            let c = self.resolve(r)?;
            if c.tag_name().name() != "rfilter" || filter_seen {
                return Err(self.misplaced(r, c, "a <film> may only contain one <rfilter>"));
            }
            filter_seen = true;
            self.rfilter(c)?;
        }
        Ok((size[0], size[1]))
    }

    /// Checks the reconstruction filter; anything but a box of radius 0.5
    /// is a warning.
    fn rfilter(&mut self, node: Node<'a, 'a>) -> Result<(), SceneError> {
        let ty = self.required_attr(node, "type")?;
        let el = self.element(node)?;
        if let Some(c) = el.nested.first() {
            return self.fail(*c, "an <rfilter> has no nested objects");
        }
        match ty.as_str() {
            "box" => {
                let radius = el.get_float("radius")?;
                el.reject_unused("radius")?;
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
                el.ignore(&["stddev", "radius", "B", "C", "lobes"]);
                el.reject_unused("stddev, radius, B, C, lobes")?;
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
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;

    #[test]
    fn film_and_rfilter_errors() {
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
            r#"<sensor type="perspective"><film type="hdrfilm"><integer name="crop_width" value="10"/></film></sensor>"#,
        ));
        assert!(e.message.contains("cropping"), "{e}");
        let e = fails(&scene(
            r#"<sensor type="perspective"><film type="ldrfilm"/></sensor>"#,
        ));
        assert!(e.message.contains("unsupported film type 'ldrfilm'"), "{e}");
    }
}
