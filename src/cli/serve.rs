//! `kestrel serve`: fly some of a run's agents on this host for a coordinator on another one
//! (`kestrel run --remote …` there), over iceoryx2's link and Zenoh.

use std::path::PathBuf;
use std::time::Duration;

use kestrel::executive::serve::{ServeArgs, serve};

use super::input::{agent_indices, mission_or_thesis};
use super::status::{Status, usage_error};

/// Fly some of a run's agents on this host for a coordinator on another one (`kestrel run --remote
/// …` there), over iceoryx2's link and Zenoh.
///
/// (The `multi-host` build.) Flies some agents of a run whose coordinator (`kestrel run --remote
/// …`) is on another host: creates this host's services, starts its side of the link, waits for the
/// coordinator's announcement of the run (for ever, or `--wait` seconds), checks that both hosts
/// fly the same mission (a digest of the file and every task), starts the agents (`--agents`,
/// default every remote one) with the coordinator's settings and recording id, reports how each
/// ended, and ends when the coordinator releases it. When the coordinator's heartbeats stop (it,
/// its host or the link is gone) it stops its agents with SIGTERM, so they finalize their
/// recordings.
///
/// The run folder is `runs/<recording id>/` (or `--out`); `serve.json` there has the process ids
/// and the iceoryx2 prefix. Exit status 0 when every agent exited cleanly, 1 otherwise, 2 on usage
/// or I/O errors, 130 on Ctrl-C.
#[derive(clap::Args)]
pub struct Args {
    /// Mission file (TOML), the same as the coordinator's; default: the thesis's two-agent mission.
    mission: Option<PathBuf>,
    /// The agents this host flies (comma-separated names; default: every agent the coordinator
    /// runs elsewhere).
    #[arg(long, value_delimiter = ',', value_name = "AGENTS")]
    agents: Vec<String>,
    /// Zenoh configuration (JSON5) of the link to the coordinator's host: endpoints, scouting,
    /// TLS, authentication (default: Zenoh's, a peer found by multicast scouting).
    #[arg(long, value_name = "FILE")]
    zenoh: Option<PathBuf>,
    /// Run folder for this host's agents (default `runs/<recording id>/`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Give up when no run is announced within this long, s (default: wait until interrupted).
    #[arg(long = "wait", value_name = "SECONDS")]
    wait_s: Option<f64>,
    /// Print the outcome as JSON.
    #[arg(long)]
    json: bool,
    /// No messages but errors.
    #[arg(long, short)]
    quiet: bool,
}

pub fn run(options: Args) -> Status {
    let mission = match mission_or_thesis(options.mission.as_deref()) {
        Ok(m) => m,
        Err(status) => return status,
    };
    let agents = match agent_indices(&mission, &options.agents, "--agents") {
        Ok(a) if a.is_empty() => None,
        Ok(a) => Some(a),
        Err(status) => return status,
    };
    let wait = match options.wait_s {
        Some(s) if s.is_nan() || s <= 0.0 => {
            return usage_error("--wait must be a positive number of seconds");
        }
        Some(s) => Some(Duration::from_secs_f64(s)),
        None => None,
    };
    if !options.quiet {
        eprintln!(
            "kestrel serve {}: waiting for the coordinator's run announcement (Ctrl-C to stop)",
            mission.name
        );
    }
    let args = ServeArgs {
        mission_path: options.mission.clone(),
        mission,
        agents,
        out: options.out.clone(),
        zenoh_config: options.zenoh.clone(),
        wait,
    };
    match serve(&args) {
        Ok(outcome) => {
            if options.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&outcome).unwrap_or_default()
                );
            } else if !options.quiet {
                if let Some(dir) = &outcome.run_dir {
                    eprintln!("run folder: {dir}");
                }
                for a in &outcome.agents {
                    eprintln!("  {}: {}", a.name, a.exit);
                }
                for f in &outcome.failures {
                    eprintln!("error: {f}");
                }
            }
            Status::from_code(outcome.exit_code)
        }
        Err(e) => usage_error(e),
    }
}
