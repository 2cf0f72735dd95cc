//! What the POV-Ray backend reads from a scene's text before rendering it:
//! whether it includes `ppm.inc` (directly or through its own includes), and
//! whether it has a `photons { }` block of its own in a `global_settings`,
//! which would reset ppm.inc's photon settings (radius, spacing, gather)
//! without a word from POV-Ray. Comments and strings are skipped; includes
//! that exist next to the including file are followed to a depth of 4.

use std::fs;
use std::path::{Path, PathBuf};

/// What the scan found.
#[derive(Debug, Default, PartialEq)]
pub struct Scan {
    pub includes_ppm_inc: bool,
    /// The first `photons` keyword inside a `global_settings` block, outside
    /// ppm.inc: the file and its line.
    pub photons_block: Option<(PathBuf, usize)>,
    /// Whether it names a photon target (`PPM_Target`, `PPM_TargetAround`
    /// or POV-Ray's own `target`): then photons are expected.
    pub has_targets: bool,
    /// The first `target` of the scene's own (outside ppm.inc's macros): a
    /// target whose photons do not change with the seed.
    pub raw_target: Option<(PathBuf, usize)>,
}

/// Scans `scene` and the includes it names.
pub fn scan(scene: &Path) -> Result<Scan, String> {
    let text = fs::read_to_string(scene)
        .map_err(|e| format!("cannot read scene {}: {e}", scene.display()))?;
    let mut found = Scan::default();
    walk(scene, &text, 4, &mut found);
    Ok(found)
}

fn walk(file: &Path, text: &str, depth: u32, found: &mut Scan) {
    let tokens = tokens(text);
    found.has_targets |= tokens
        .iter()
        .any(|t| t.is_word("PPM_Target") || t.is_word("PPM_TargetAround") || t.is_word("target"));
    if found.raw_target.is_none()
        && let Some(t) = tokens.iter().find(|t| t.is_word("target"))
    {
        found.raw_target = Some((file.to_path_buf(), t.line));
    }
    if found.photons_block.is_none()
        && let Some(line) = photons_in_global_settings(&tokens)
    {
        found.photons_block = Some((file.to_path_buf(), line));
    }
    let dir = file.parent().unwrap_or(Path::new("."));
    for name in included_names(&tokens) {
        if Path::new(&name).file_name().is_some_and(|f| f == "ppm.inc") {
            found.includes_ppm_inc = true;
            continue;
        }
        let path = dir.join(&name);
        if depth > 0
            && let Ok(t) = fs::read_to_string(&path)
        {
            walk(&path, &t, depth - 1, found);
        }
    }
}

/// What a token is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Kind {
    /// A keyword, identifier, number or `#directive`.
    Word,
    /// A string's contents (without the quotes).
    Str,
    /// One punctuation character.
    Punct,
}

/// A token of a scene's text, with its line (1-based) and byte range.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Token {
    pub kind: Kind,
    pub text: String,
    pub line: usize,
    pub start: usize,
    pub end: usize,
}

impl Token {
    pub fn is_word(&self, w: &str) -> bool {
        self.kind == Kind::Word && self.text == w
    }
    pub fn is_punct(&self, c: char) -> bool {
        self.kind == Kind::Punct && self.text.starts_with(c)
    }
}

/// The scene's tokens, without `//` and `/* */` comments (which nest in
/// POV-Ray) and with strings kept whole.
pub(super) fn tokens(text: &str) -> Vec<Token> {
    let b = text.as_bytes();
    let (mut out, mut i, mut line) = (Vec::new(), 0, 1usize);
    let push = |out: &mut Vec<Token>, kind, start: usize, end: usize, line| {
        out.push(Token {
            kind,
            text: text[start..end].to_string(),
            line,
            start,
            end,
        })
    };
    while i < b.len() {
        let (c, next) = (b[i], b.get(i + 1).copied());
        if c == b'\n' {
            line += 1;
            i += 1;
        } else if c == b'/' && next == Some(b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c == b'/' && next == Some(b'*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                    depth += 1;
                    i += 2;
                } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    line += usize::from(b[i] == b'\n');
                    i += 1;
                }
            }
        } else if c == b'"' {
            let start = i + 1;
            i += 1;
            while i < b.len() && b[i] != b'"' && b[i] != b'\n' {
                i += 1 + usize::from(b[i] == b'\\');
            }
            let end = i.min(b.len());
            push(&mut out, Kind::Str, start, end, line);
            i += 1;
        } else if c.is_ascii_alphanumeric()
            || c == b'_'
            || c == b'#'
            || c == b'.' && next.is_some_and(|n| n.is_ascii_digit())
        {
            let start = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_' || b[i] == b'.') {
                i += 1;
            }
            push(&mut out, Kind::Word, start, i, line);
        } else {
            let len = text[i..].chars().next().map_or(1, char::len_utf8);
            if !c.is_ascii_whitespace() {
                push(&mut out, Kind::Punct, i, i + len, line);
            }
            i += len;
        }
    }
    out
}

/// The file names of `#include "..."` directives.
fn included_names(tokens: &[Token]) -> Vec<String> {
    tokens
        .windows(2)
        .filter(|w| w[0].is_word("#include") && w[1].kind == Kind::Str)
        .map(|w| w[1].text.clone())
        .collect()
}

/// The line of the first `photons` directly inside a `global_settings { }`.
fn photons_in_global_settings(tokens: &[Token]) -> Option<usize> {
    global_settings_photons(tokens).map(|(k, _)| tokens[k].line)
}

/// The token range of the first `photons { ... }` directly inside a
/// `global_settings { }`: the index of `photons` and of its closing brace.
fn global_settings_photons(tokens: &[Token]) -> Option<(usize, usize)> {
    global_photons_blocks(tokens).into_iter().next()
}

/// The token ranges (`photons` to its closing brace) of every `photons { }`
/// directly inside a `global_settings { }`, in order.
pub(super) fn global_photons_blocks(tokens: &[Token]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut k = 0;
    while k < tokens.len() {
        let opens = tokens[k].is_word("global_settings")
            && tokens.get(k + 1).is_some_and(|t| t.is_punct('{'));
        let Some(close) = opens.then(|| matching_brace(tokens, k + 1)).flatten() else {
            k += 1;
            continue;
        };
        let mut j = k + 2;
        while j < close {
            if tokens[j].is_word("photons") && tokens.get(j + 1).is_some_and(|t| t.is_punct('{')) {
                let Some(end) = matching_brace(tokens, j + 1) else {
                    break;
                };
                out.push((j, end));
                j = end;
            } else if tokens[j].is_punct('{') {
                j = matching_brace(tokens, j).unwrap_or(close);
            }
            j += 1;
        }
        k = close + 1;
    }
    out
}

/// The index of the `}` that closes the `{` at `open`.
pub(super) fn matching_brace(tokens: &[Token], open: usize) -> Option<usize> {
    let mut depth = 0usize;
    for (k, t) in tokens.iter().enumerate().skip(open) {
        if t.is_punct('{') {
            depth += 1;
        } else if t.is_punct('}') {
            depth = depth.checked_sub(1)?;
            if depth == 0 {
                return Some(k);
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn includes_outside_comments_are_found() {
        let t = tokens(
            "#include \"colors.inc\" // #include \"x.inc\"\n  #include  \"ppm.inc\"\n/* #include \"y\" /* nested */ */",
        );
        assert_eq!(included_names(&t), ["colors.inc", "ppm.inc"]);
        let d = tempfile::tempdir().unwrap();
        let scene = d.path().join("s.pov");
        fs::write(d.path().join("mine.inc"), "#include \"ppm.inc\"\n").unwrap();
        fs::write(&scene, "#include \"mine.inc\"\n").unwrap();
        assert!(scan(&scene).unwrap().includes_ppm_inc);
        fs::write(&scene, "#include \"colors.inc\"\n// #include \"ppm.inc\"\n").unwrap();
        assert!(!scan(&scene).unwrap().includes_ppm_inc);
    }

    #[test]
    fn a_photons_block_in_global_settings_is_found_with_its_line() {
        let t = tokens(
            "global_settings { assumed_gamma 1 }\n// global_settings { photons { } }\n\
             sphere { 0, 1 photons { target } }\n\
             global_settings {\n  max_trace_level 5\n  photons { jitter 0 }\n}\n",
        );
        assert_eq!(photons_in_global_settings(&t), Some(6));
        let none = tokens(
            "global_settings { radiosity { } }\nlight_source { 0 photons { refraction on } }",
        );
        assert_eq!(photons_in_global_settings(&none), None);
        let d = tempfile::tempdir().unwrap();
        let scene = d.path().join("s.pov");
        fs::write(
            d.path().join("set.inc"),
            "\nglobal_settings { photons { count 5 } }\n",
        )
        .unwrap();
        fs::write(&scene, "#include \"ppm.inc\"\n#include \"set.inc\"\n").unwrap();
        let s = scan(&scene).unwrap();
        assert_eq!(s.photons_block, Some((d.path().join("set.inc"), 2)));
    }
}
