//! `ppm-drive doctor`: one line per backend saying whether it can run on
//! this machine, and if not, how to make it.
//!
//! Uses the backends' probes (`povray::probe`, `mitsuba::probe`).

use crate::backend::mitsuba;

/// The report `doctor` prints.
pub fn doctor() -> String {
    let povray = match crate::backend::povray::probe() {
        Ok(v) => format!("available: {v}"),
        Err(e) => format!("not available: {e}"),
    };
    let venv = mitsuba::venv::default_venv();
    let mitsuba = match mitsuba::probe(&venv) {
        Ok(v) => format!("available: {v}"),
        Err(e) => format!("not available: {e}"),
    };
    format!(
        "builtin  available: built into ppm-drive\n\
         command  available: runs the program given with --command\n\
         povray   {povray}\n\
         mitsuba  {mitsuba}\n"
    )
}
