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
    without_huge_pages();
    let index = args.agent.index;
    match run_agent(&args.agent) {
        Ok(code) => Status::from_code(code),
        Err(e) => usage_error(format!("agent {index}: {e}")),
    }
}

/// An agent process is one of dozens on a few cores, each with a few tens of MB: backing its heap
/// by 2 MiB transparent huge pages (which mimalloc asks the kernel for) zeroes whole huge pages it
/// barely touches, and that kernel time was 40 % of a 32-agent run's start. Off for this process
/// (Linux's `PR_SET_THP_DISABLE`, applied at each later page fault); elsewhere a no-op.
fn without_huge_pages() {
    #[cfg(target_os = "linux")]
    // SAFETY: prctl with PR_SET_THP_DISABLE takes integer arguments only and touches no memory of
    // ours; a failure (an old kernel) leaves the process as it was, which is only slower.
    unsafe {
        libc::prctl(libc::PR_SET_THP_DISABLE, 1, 0, 0, 0);
    }
}
