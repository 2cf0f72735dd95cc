//! What the POV-Ray backend reads from POV-Ray's log (its stderr): the
//! error message of a failed render, the photon statistics (photons shot
//! and stored), and the warnings, which it passes on to the user.

use crate::backend::PhotonCounts;

/// POV-Ray's error message in a log: the `File '...' line N: ... Error`
/// line with its wrapped continuation, or else the lines that say `Error`.
pub fn error_lines(log: &str) -> Option<String> {
    let lines: Vec<&str> = log.lines().collect();
    let is_error = |l: &str| {
        (l.contains("Error") || l.contains("error"))
            && !l.contains("Possible Parse Error")
            && !l.starts_with("Fatal error in")
    };
    let start = lines
        .iter()
        .position(|l| l.starts_with("File '") && is_error(l))
        .or_else(|| lines.iter().position(|l| is_error(l)))?;
    let mut msg = lines[start].trim().to_string();
    for l in &lines[start + 1..] {
        let t = l.trim();
        if t.is_empty()
            || t.starts_with("Fatal error")
            || t.starts_with("Render failed")
            || t.starts_with("File '")
            || t.starts_with("---")
            || t.starts_with("===")
        {
            break;
        }
        msg.push(' ');
        msg.push_str(t);
    }
    Some(msg)
}

/// The sum of the numbers on the statistics lines that contain `key`.
fn statistic(log: &str, key: &str) -> Option<u64> {
    let counts: Vec<u64> = log
        .lines()
        .filter(|l| l.contains(key))
        .filter_map(|l| l.rsplit(':').next()?.trim().parse().ok())
        .collect();
    (!counts.is_empty()).then(|| counts.iter().sum())
}

/// Photons POV-Ray stored (surface plus media), from its statistics.
pub fn photons_stored(log: &str) -> Option<u64> {
    statistic(log, "photons stored:")
}

/// Photons POV-Ray shot and stored, if its statistics say: they do when
/// photon mapping ran ("Photon Time"), and leave out the count when no
/// photon was shot.
pub fn photon_counts(log: &str) -> Option<PhotonCounts> {
    let shot = statistic(log, "Number of photons shot:")
        .or_else(|| log.contains("Photon Time:").then_some(0))?;
    Some(PhotonCounts {
        shot,
        stored: photons_stored(log).unwrap_or(0),
    })
}

/// POV-Ray's warnings (`... Warning: ...`, `Possible Parse Error: ...`),
/// each with its wrapped continuation lines and once, without the ones
/// ppm.inc causes on purpose (the sheared window of PPM_Camera and
/// PPM_Shift is "not perpendicular"). Each is cut at 400 characters.
pub fn warnings(log: &str) -> Vec<String> {
    let mut all: Vec<String> = Vec::new();
    let mut open = false;
    for l in log.lines() {
        let t = l.trim();
        if t.contains("Warning:") || t.contains("Possible Parse Error:") {
            all.push(t.to_string());
            open = true;
        } else if open && l.starts_with(' ') && !t.is_empty() {
            let w = all.last_mut().expect("a warning is open");
            w.push(' ');
            w.push_str(t);
        } else {
            open = false;
        }
    }
    let mut out: Vec<String> = Vec::new();
    for mut w in all {
        if w.contains("not perpendicular") || out.contains(&w) {
            continue;
        }
        if let Some((cut, _)) = w.char_indices().nth(400) {
            w.truncate(cut);
            w.push_str(" ...");
        }
        out.push(w);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn povray_messages_are_extracted() {
        let log = "==== [Parsing...] ====\n\
                   Possible Parse Error: assumed_gamma not specified\n\
                   File '/s/bad.pov' line 3: Parse Error: No matching } in 'sphere', undeclared\n \
                   identifier 'pigmnt' found instead\n\
                   Fatal error in parser: Cannot parse input.\nRender failed\n";
        assert_eq!(
            error_lines(log).unwrap(),
            "File '/s/bad.pov' line 3: Parse Error: No matching } in 'sphere', undeclared identifier 'pigmnt' found instead"
        );
        assert_eq!(error_lines("all good\n"), None);
        let stats = "Number of photons shot:            8623\n\
                     Surface photons stored:           14589\n";
        assert_eq!(photons_stored(stats), Some(14589));
        assert_eq!(photons_stored("nothing"), None);
        assert_eq!(
            photon_counts(stats),
            Some(PhotonCounts {
                shot: 8623,
                stored: 14589
            })
        );
        assert_eq!(photon_counts("Surface photons stored: 3\n"), None);
        assert_eq!(
            photon_counts("  Photon Time:      0 hours\n"),
            Some(PhotonCounts { shot: 0, stored: 0 })
        );
    }

    #[test]
    fn warnings_are_kept_once_without_the_intended_ones() {
        let log = "File 'ppm.inc' line 182: Possible Parse Error: Normalizing zero-length vector.\n\
                   File 's.pov' line 37: Parse Warning: Camera vectors are not\n \
                   perpendicular. Making look_at the last statement may help.\n\
                   File 's.pov' line 27: Parse Warning: New instance of assumed_gamma\n \
                   ignored\n\
                   File 'ppm.inc' line 182: Possible Parse Error: Normalizing zero-length vector.\n\
                   Parse Warning: assumed_gamma not specified\n";
        assert_eq!(
            warnings(log),
            [
                "File 'ppm.inc' line 182: Possible Parse Error: Normalizing zero-length vector.",
                "File 's.pov' line 27: Parse Warning: New instance of assumed_gamma ignored",
                "Parse Warning: assumed_gamma not specified"
            ]
        );
    }
}
