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
    found.has_targets |= tokens.iter().any(|t| {
        matches!(t, Token::Word(w, _) if w == "PPM_Target" || w == "PPM_TargetAround" || w == "target")
    });
    if found.raw_target.is_none()
        && let Some(line) = tokens.iter().find_map(|t| match t {
            Token::Word(w, line) if w == "target" => Some(*line),
            _ => None,
        })
    {
        found.raw_target = Some((file.to_path_buf(), line));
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

/// A word, a string's contents or one punctuation character, with its line.
#[derive(Debug, PartialEq)]
enum Token {
    Word(String, usize),
    Str(String),
    Punct(char),
}

/// The scene's tokens, without `//` and `/* */` comments (which nest in
/// POV-Ray) and with strings kept whole.
fn tokens(text: &str) -> Vec<Token> {
    let chars: Vec<char> = text.chars().collect();
    let (mut out, mut i, mut line) = (Vec::new(), 0, 1usize);
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '\n' {
            line += 1;
            i += 1;
        } else if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < chars.len() {
                if chars[i] == '/' && chars.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if chars[i] == '*' && chars.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    line += usize::from(chars[i] == '\n');
                    i += 1;
                }
            }
        } else if c == '"' {
            let start = i + 1;
            i += 1;
            while i < chars.len() && chars[i] != '"' && chars[i] != '\n' {
                i += 1 + usize::from(chars[i] == '\\');
            }
            out.push(Token::Str(
                chars[start..i.min(chars.len())].iter().collect(),
            ));
            i += 1;
        } else if c.is_alphanumeric() || c == '_' || c == '#' {
            let start = i;
            i += 1;
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push(Token::Word(chars[start..i].iter().collect(), line));
        } else {
            if !c.is_whitespace() {
                out.push(Token::Punct(c));
            }
            i += 1;
        }
    }
    out
}

/// The file names of `#include "..."` directives.
fn included_names(tokens: &[Token]) -> Vec<String> {
    tokens
        .windows(2)
        .filter_map(|w| match w {
            [Token::Word(k, _), Token::Str(name)] if k == "#include" => Some(name.clone()),
            _ => None,
        })
        .collect()
}

/// The line of the first `photons` directly inside a `global_settings { }`.
fn photons_in_global_settings(tokens: &[Token]) -> Option<usize> {
    let mut k = 0;
    while k < tokens.len() {
        if matches!(&tokens[k], Token::Word(w, _) if w == "global_settings")
            && tokens.get(k + 1) == Some(&Token::Punct('{'))
        {
            let mut depth = 0usize;
            for t in &tokens[k + 1..] {
                match t {
                    Token::Punct('{') => depth += 1,
                    Token::Punct('}') => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    Token::Word(w, line) if w == "photons" && depth == 1 => return Some(*line),
                    _ => {}
                }
            }
        }
        k += 1;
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
