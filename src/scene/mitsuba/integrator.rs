//! `<integrator>` → [`PathLimits`]. Any type is accepted (the renderer is
//! always the photon mapper): `max_depth` (-1 = unbounded, default) and
//! `rr_depth` (default 5) are read; `hide_emitters="true"` is an error;
//! `samples_per_pass` and `timeout` are ignored and anything else is a
//! warning. A wrapping integrator (`aov`, `moment`, ...) with one nested
//! integrator takes the innermost one's settings.

use roxmltree::Node;

use super::{Loader, SceneError};
use crate::scene::PathLimits;

impl<'a> Loader<'a> {
    pub(super) fn integrator(&mut self, node: Node<'a, 'a>) -> Result<PathLimits, SceneError> {
        let el = self.element(node)?;
        let mut inner = Vec::new();
        for r in el.nested.iter().copied() {
            let c = self.resolve(r)?;
            if c.tag_name().name() != "integrator" {
                let msg = "an <integrator> may only contain other integrators";
                return Err(self.misplaced(r, c, msg));
            }
            inner.push(c);
        }
        let max_depth = el.get_int("max_depth")?.unwrap_or(-1);
        let rr_depth = el.get_int("rr_depth")?.unwrap_or(5);
        // Mitsuba (src/render/integrator.cpp): max_depth is -1 or >= 0, rr_depth > 0.
        if max_depth < -1 || max_depth > u32::MAX as i64 {
            return el.fail_at_property(
                "max_depth",
                format!("max_depth must be -1 (unbounded) or >= 0, not {max_depth}"),
            );
        }
        if rr_depth <= 0 || rr_depth > u32::MAX as i64 {
            return el.fail_at_property(
                "rr_depth",
                format!("rr_depth must be greater than zero, not {rr_depth}"),
            );
        }
        if el.get_bool("hide_emitters")? == Some(true) {
            return el.fail_at_property("hide_emitters", "hide_emitters is not supported");
        }
        el.ignore(&["samples_per_pass", "timeout"]);
        self.warn_unused(&el);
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
            [one] => self.nested(*one, Self::integrator),
            [_, second, ..] => self.fail(
                *second,
                "more than one nested integrator; ppm-drive cannot tell whose max_depth to use",
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;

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
}
