//! `kestrel agent` (internal): one agent process of a run, started by `kestrel run`.

use std::path::PathBuf;

use kestrel::executive::RunSettings;
use kestrel::executive::agent::{AgentArgs, run_agent};

use super::status::{Status, usage_error};

/// Where the agent runs and how (every flag is written by the coordinator).
#[derive(clap::Args)]
pub struct Args {
    #[arg(long)]
    mission: PathBuf,
    #[arg(long)]
    run_dir: PathBuf,
    #[arg(long)]
    token: String,
    #[arg(long)]
    index: usize,
    #[arg(long)]
    recording_id: String,
    /// The run's settings as JSON.
    #[arg(long)]
    settings: String,
    /// Links to other hosts in this host's domain (sizes the services).
    #[arg(long, default_value_t = 0)]
    links: usize,
}

pub fn run(args: Args) -> Status {
    let settings: RunSettings = match serde_json::from_str(&args.settings) {
        Ok(s) => s,
        Err(e) => return usage_error(format!("bad --settings: {e}")),
    };
    let index = args.index;
    let args = AgentArgs {
        mission: args.mission,
        run_dir: args.run_dir,
        token: args.token,
        index,
        recording_id: args.recording_id,
        settings,
        links: args.links,
    };
    match run_agent(&args) {
        Ok(code) => Status::from_code(code),
        Err(e) => usage_error(format!("agent {index}: {e}")),
    }
}
