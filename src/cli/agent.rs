//! `kestrel agent` (internal): one agent process of a run, started by `kestrel run`.

use kestrel::executive::agent::{AgentArgs, run_agent};

use super::status::{Status, usage_error};

/// Where the agent runs and how (every flag is written by the coordinator, from the same
/// definition: [`AgentArgs::to_args`]).
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    agent: AgentArgs,
}

pub fn run(args: Args) -> Status {
    let index = args.agent.index;
    match run_agent(&args.agent) {
        Ok(code) => Status::from_code(code),
        Err(e) => usage_error(format!("agent {index}: {e}")),
    }
}
