//! The `kestrel` command line: parses the arguments and hands them to the command's file in `cli/`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;

/// mimalloc instead of the system allocator: the translator, the planner and the solvers allocate
/// many small, short-lived vectors, where glibc's malloc took a quarter of the LTL benchmark's time.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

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
    Check(cli::check::Args),
    /// Translate an LTL formula into a state-based Büchi automaton.
    /// `-` reads one formula per line from standard input.
    Ltl(cli::ltl::Args),
    /// Run a benchmark suite and print its table.
    Bench(cli::bench::Args),
    /// Plan one BiTRRT path for an agent, from its start to a region, and record the trees and paths.
    Bitrrt(cli::bitrrt::Args),
    /// Fly one agent of a mission through a reference maneuver in the simulator and record it.
    Sim(cli::sim::Args),
    /// Plan every agent (or one): the optimal prefix–suffix lasso of its task over the octree's
    /// transition system.
    Plan(cli::plan::Args),
    /// Execute a mission: one process per agent over iceoryx2, lockstep simulation, everything recorded
    /// in `runs/<mission>-<UTC time>/`. Without a mission, flies the shipped thesis mission.
    /// Exit status: 0 every task satisfied safely, 1 the run failed, 2 usage or I/O error, 130 interrupted.
    Run(cli::run::Args),
    /// Fly some of a run's agents on this host for a coordinator on another one (`kestrel run
    /// --remote …` there), over iceoryx2's link and Zenoh (needs the `multi-host` build).
    Serve(cli::serve::Args),
    /// Optimize one trajectory with DMOC (thesis ch. 3): the mission's first agent, rest to rest from its
    /// start to a region's centre past the mission's obstacles.
    Dmoc(cli::dmoc::Args),
    /// One agent of a run (internal: started by `kestrel run`).
    #[command(hide = true)]
    Agent(cli::agent::Args),
    /// Write a Rerun recording of a mission's world (open it with `rerun FILE.rrd`).
    Show(cli::show::Args),
    /// Remove what runs killed hard left behind: their shared memory, and recordings without a
    /// footer (re-finalized). Runs still alive are left alone.
    Clean(cli::clean::Args),
}

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, so printing into a closed pipe (`kestrel bench … | head`) would panic;
    // the default action ends the program quietly, as for any command-line tool.
    // SAFETY: the first thing main does, before any thread exists; SIG_DFL is a valid action.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match Cli::parse().command {
        Command::Check(args) => cli::check::run(args),
        Command::Ltl(args) => cli::ltl::run(args),
        Command::Bench(args) => cli::bench::run(args),
        Command::Bitrrt(args) => cli::bitrrt::run(args),
        Command::Sim(args) => cli::sim::run(args),
        Command::Plan(args) => cli::plan::run(args),
        Command::Run(args) => cli::run::run(args),
        Command::Serve(args) => cli::serve::run(args),
        Command::Dmoc(args) => cli::dmoc::run(args),
        Command::Agent(args) => cli::agent::run(args),
        Command::Show(args) => cli::show::run(args),
        Command::Clean(args) => cli::clean::run(args),
    }
    .into()
}
