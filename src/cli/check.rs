//! `kestrel check`: parse and validate mission files, every problem reported with its location.

use std::path::PathBuf;

use kestrel::mission::{self, Checked};

use super::input::print_diagnostics;
use super::status::{Status, usage_error};

/// Parse and validate mission files; report every problem with its location.
///
/// Parses and validates; reports every problem at once with file, line, column, the source line
/// with a caret and a one-line hint. Neither an unknown key (with "did you mean" the known one) nor
/// a value of the wrong type or shape hides the rest: each is reported and set aside (a bad value of
/// a required key sets aside its agent, obstacle or action), the rest of the file validated, and
/// what only follows from a set-aside value not reported again. Exit status 0 valid, 1 invalid, 2
/// usage or I/O error.
#[derive(clap::Args)]
pub struct Args {
    /// Mission files (TOML).
    #[arg(required = true)]
    missions: Vec<PathBuf>,
}

pub fn run(args: Args) -> Status {
    let mut worst = Status::SUCCESS;
    for path in &args.missions {
        let checked = match mission::check_file(path) {
            Ok(c) => c,
            Err(e) => {
                worst = worst.max(usage_error(e));
                continue;
            }
        };
        let Checked {
            mission,
            diagnostics,
        } = checked;
        print_diagnostics(&diagnostics);
        let errors = diagnostics.iter().filter(|d| d.is_error()).count();
        let warnings = diagnostics.len() - errors;
        match mission {
            Some(m) => {
                println!(
                    "ok: {} — {} agent(s), {} obstacle(s), {} region(s){}",
                    path.display(),
                    m.agents.len(),
                    m.world.obstacles.len(),
                    m.world.regions.len(),
                    if warnings > 0 {
                        format!(", {warnings} warning(s)")
                    } else {
                        String::new()
                    }
                );
            }
            None => {
                eprintln!(
                    "invalid: {} — {errors} error(s), {warnings} warning(s)",
                    path.display()
                );
                worst = worst.max(Status::FAILURE);
            }
        }
    }
    worst
}
