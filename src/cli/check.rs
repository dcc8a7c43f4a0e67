//! `kestrel check`: parse and validate mission files, every problem reported with its location.

use std::path::PathBuf;

use kestrel::mission::{self, Checked};

use super::input::print_diagnostics;
use super::status::{Status, usage_error};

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
