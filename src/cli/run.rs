//! `kestrel run`: the coordinator of a run — one `kestrel agent` process per agent over iceoryx2,
//! lockstep simulated time, the report and the recordings in the run folder.

use std::path::PathBuf;

use kestrel::executive::RunSettings;
use kestrel::executive::coordinator::{self, RunArgs, thesis_mission};

use super::input::load_mission;
use super::status::{Status, usage_error};

#[derive(clap::Args)]
pub struct Args {
    /// Mission file (TOML); default: the thesis's two-agent mission, built in.
    mission: Option<PathBuf>,
    /// Run folder (default `runs/<mission>-<UTC time>/`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Recording id shared by every process's recording (default: the run folder's name).
    #[arg(long)]
    recording_id: Option<String>,
    /// Pace the simulation at wall-clock speed (for demonstrations).
    #[arg(long)]
    realtime: bool,
    /// Declare an agent dead after this long without a heartbeat, s.
    #[arg(long = "heartbeat-timeout", default_value_t = 1.0)]
    heartbeat_timeout_s: f64,
    /// Agents move aside only when the coordinator breaks a cycle of waits, not when another
    /// agent's intent passes them (for comparison with the default).
    #[arg(long)]
    no_intent_yielding: bool,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    /// No progress display and no summary.
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(options: Args) -> Status {
    let mission = match &options.mission {
        Some(path) => match load_mission(path) {
            Ok(m) => m,
            Err(status) => return status,
        },
        None => match thesis_mission() {
            Ok(m) => m,
            Err(e) => return usage_error(e),
        },
    };
    if options.heartbeat_timeout_s.is_nan() || options.heartbeat_timeout_s <= 0.0 {
        return usage_error("--heartbeat-timeout must be a positive number of seconds");
    }
    let settings = RunSettings {
        realtime: options.realtime,
        heartbeat_timeout_s: options.heartbeat_timeout_s,
        yield_to_intents: !options.no_intent_yielding,
        ..RunSettings::default()
    };
    if !options.quiet {
        eprintln!(
            "kestrel run {} — {} agent(s), one process each",
            mission.name,
            mission.agents.len()
        );
    }
    let args = RunArgs {
        mission_path: options.mission.clone(),
        mission,
        out: options.out.clone(),
        recording_id: options.recording_id.clone(),
        settings,
        progress: !options.quiet,
    };
    match coordinator::run(&args) {
        Ok(outcome) => {
            if options.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&outcome.report).unwrap_or_default()
                );
            } else if !options.quiet {
                print!("{}", outcome.report.human());
            }
            Status::from_code(outcome.exit_code)
        }
        Err(e) => usage_error(e),
    }
}
