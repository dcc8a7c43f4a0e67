//! The `kestrel` command line.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use kestrel::mission::{self, Checked, Diagnostic, LoadError};
use kestrel::record::{self, RrdWriter};

#[derive(Parser)]
#[command(
    name = "kestrel",
    version,
    about = "Multi-agent mission executive for quadrotors"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse and validate mission files; report every problem with its location.
    /// Exit status: 0 valid, 1 invalid, 2 usage or I/O error.
    Check {
        /// Mission files (TOML).
        #[arg(required = true)]
        missions: Vec<PathBuf>,
    },
    /// Write a Rerun recording of a mission's world (open it with `rerun FILE.rrd`).
    Show {
        /// Mission file (TOML).
        mission: PathBuf,
        /// Output recording; default `<mission name>.rrd` in the current folder.
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check { missions } => check(&missions),
        Command::Show { mission, output } => show(&mission, output.as_deref()),
    }
}

fn use_color() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none()
}

fn print_diagnostics(diagnostics: &[Diagnostic]) {
    let color = use_color();
    for d in diagnostics {
        eprintln!("{}", d.render(color));
    }
}

fn io_error(e: &LoadError) -> ExitCode {
    eprintln!("error: {e}");
    ExitCode::from(2)
}

fn check(paths: &[PathBuf]) -> ExitCode {
    let mut worst = 0u8;
    for path in paths {
        let checked = match mission::check_file(path) {
            Ok(c) => c,
            Err(e) => {
                io_error(&e);
                worst = 2;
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
                worst = worst.max(1);
            }
        }
    }
    ExitCode::from(worst)
}

/// Loads a mission, printing diagnostics; `Err` carries the exit code.
fn load_mission(path: &Path) -> Result<mission::Mission, ExitCode> {
    match mission::check_file(path) {
        Ok(Checked {
            mission: Some(m),
            diagnostics,
        }) => {
            print_diagnostics(&diagnostics);
            Ok(m)
        }
        Ok(Checked { diagnostics, .. }) => {
            print_diagnostics(&diagnostics);
            eprintln!(
                "error: {} is not a valid mission (run `kestrel check` for details)",
                path.display()
            );
            Err(ExitCode::from(1))
        }
        Err(e) => Err(io_error(&e)),
    }
}

fn show(path: &Path, output: Option<&Path>) -> ExitCode {
    let mission = match load_mission(path) {
        Ok(m) => m,
        Err(code) => return code,
    };
    let out = output.map_or_else(
        || PathBuf::from(format!("{}.rrd", mission.name)),
        Path::to_path_buf,
    );
    let result = (|| -> Result<(), record::RecordError> {
        let mut rec = RrdWriter::create(&out, &format!("world-{}", mission.name), "show")?;
        rec.set_recording_name(&format!("{} — world", mission.name))?;
        record::scene::log_world(&mut rec, &mission)?;
        rec.send_blueprint(&record::scene::world_blueprint())?;
        rec.finish()?;
        Ok(())
    })();
    match result {
        Ok(()) => {
            println!(
                "wrote {} — open it with `rerun {}`",
                out.display(),
                out.display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
