//! The global edits of `povray-wrap`: the scene's global `photons { }`
//! block and its `assumed_gamma` become `PPM_*` declarations, placed with
//! `#include "ppm.inc"` after the scene's `#version`.

use super::Wrapper;
use crate::backend::povray::scan::{Kind, global_photons_blocks};

impl Wrapper<'_> {
    /// The declarations that keep what the scene's global settings set,
    /// then the include.
    pub(super) fn globals(&mut self) {
        let mut declares = self.global_photons();
        declares.extend(self.assumed_gamma());
        self.include(&declares);
    }

    /// Removes each global photons block and returns the `#declare`s that
    /// keep what it set.
    fn global_photons(&mut self) -> Vec<String> {
        let mut declares = Vec::new();
        for (kw, close) in global_photons_blocks(&self.t) {
            let line = self.line(kw);
            if self.t[kw + 2..close]
                .iter()
                .any(|t| t.text.starts_with('#'))
            {
                self.left.push(format!(
                    "line {line}: the global photons block holds directives; move its settings \
                     to PPM_* declarations before the include by hand and delete it"
                ));
                continue;
            }
            let (mut kept, mut dropped) = (Vec::new(), Vec::new());
            for (name, value) in self.items(kw + 1, close, |_| true) {
                let v = self.text_of(value.0, value.1);
                match self.t[name].text.as_str() {
                    "jitter" => kept.push(("PPM_Jitter", v)),
                    "max_trace_level" => kept.push(("PPM_MaxTraceLevel", v)),
                    "adc_bailout" => kept.push(("PPM_AdcBailout", v)),
                    "autostop" => kept.push(("PPM_Autostop", v)),
                    "media" => {
                        let mut parts = v.splitn(2, ',');
                        kept.push(("PPM_Media", parts.next().unwrap_or("").trim().to_string()));
                        if let Some(f) = parts.next() {
                            kept.push(("PPM_MediaFactor", f.trim().to_string()));
                        }
                    }
                    other => dropped.push(format!("{other} {v}").trim().to_string()),
                }
            }
            let mut note = format!("line {line}: the global photons block is removed");
            if !kept.is_empty() {
                let names: Vec<String> = kept.iter().map(|(n, v)| format!("{n} = {v}")).collect();
                note += &format!("; kept as {}", names.join(", "));
            }
            if !dropped.is_empty() {
                note += &format!(
                    "; dropped `{}` (the driver sets spacing, radius and gather: --photons, \
                     --radius, --radius3)",
                    dropped.join("`, `")
                );
            }
            if let Some(count) = dropped.iter().find_map(|d| d.strip_prefix("count ")) {
                note += &format!(
                    "; the scene asked for {count} photons in all: --photons is per target and \
                     light, so about {count} / (targets x lights) matches it"
                );
            }
            self.done.push(note);
            declares.extend(
                kept.into_iter()
                    .map(|(n, v)| format!("#declare {n} = {v};")),
            );
            let (s, e) = (self.t[kw].start, self.t[close].end);
            self.remove(s, e);
        }
        declares
    }

    /// Moves the scene's `assumed_gamma` to PPM_AssumedGamma: POV-Ray
    /// ignores a second one, and ppm.inc's global_settings comes first.
    fn assumed_gamma(&mut self) -> Option<String> {
        let ks: Vec<usize> = (1..self.t.len().saturating_sub(1))
            .filter(|&k| self.t[k].is_word("assumed_gamma"))
            .filter(|&k| {
                self.parent[k].is_some_and(|o| o > 0 && self.t[o - 1].is_word("global_settings"))
            })
            .filter(|&k| self.t[k + 1].kind == Kind::Word)
            .collect();
        let last = *ks.last()?;
        for &k in &ks {
            let (s, e) = (self.t[k].start, self.t[k + 1].end);
            self.remove(s, e);
        }
        let v = self.t[last + 1].text.clone();
        self.done.push(format!(
            "line {}: assumed_gamma {v} moved to PPM_AssumedGamma (ppm.inc's global_settings \
             comes first, and POV-Ray ignores a second one)",
            self.line(last)
        ));
        Some(format!("#declare PPM_AssumedGamma = {v};"))
    }

    /// Inserts the declarations and the include after `#version ...;`.
    fn include(&mut self, declares: &[String]) {
        let at = self
            .t
            .iter()
            .position(|t| t.is_word("#version"))
            .and_then(|v| {
                self.t[v..]
                    .iter()
                    .position(|t| t.is_punct(';'))
                    .map(|s| v + s)
            })
            .map_or(0, |semi| self.t[semi].end);
        let media = declares
            .iter()
            .any(|d| d.starts_with("#declare PPM_Media ="));
        let mut text = format!(
            "\n// Wrapped by `ppm-drive povray-wrap`: render with\n\
             //   ppm-drive render THIS.pov --backend povray --radius R{} --photons M -n N\n",
            if media {
                " --radius3 R3 (media photons, Eq. 20)"
            } else {
                ""
            }
        );
        for d in declares {
            text += d;
            text.push('\n');
        }
        text += "#include \"ppm.inc\"\n";
        let line = self.src[..at].matches('\n').count() + 1;
        self.done
            .push(format!("line {line}: #include \"ppm.inc\" added"));
        self.edit(at, at, text);
    }
}
