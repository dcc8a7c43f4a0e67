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
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

// The commands; each one's help (`kestrel <command> --help`) is the doc comment of its `Args`.
#[derive(Subcommand)]
enum Command {
    Check(cli::check::Args),
    Ltl(cli::ltl::Args),
    Bench(cli::bench::Args),
    Bitrrt(cli::bitrrt::Args),
    Sim(cli::sim::Args),
    Plan(cli::plan::Args),
    Run(cli::run::Args),
    Serve(cli::serve::Args),
    Dmoc(cli::dmoc::Args),
    /// One agent of a run (internal: started by `kestrel run`).
    #[command(hide = true)]
    Agent(cli::agent::Args),
    Show(cli::show::Args),
    Export(cli::export::Args),
    Fly(cli::fly::Args),
    New(cli::new::Args),
    Schema(cli::schema::Args),
    Completions(cli::completions::CompletionsArgs),
    Man(cli::completions::ManArgs),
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
        Command::Export(args) => cli::export::run(args),
        Command::Fly(args) => cli::fly::run(args),
        Command::New(args) => cli::new::run(args),
        Command::Schema(args) => cli::schema::run(args),
        Command::Completions(args) => cli::completions::completions(args),
        Command::Man(args) => cli::completions::man(args),
        Command::Clean(args) => cli::clean::run(args),
    }
    .into()
}

#[cfg(test)]
mod tests {
    use super::Cli;

    /// `docs/commands.md`, generated from the clap definitions: every command with its help and
    /// options, as `kestrel <command> --help` prints them.
    fn commands_page() -> String {
        let options = clap_markdown::MarkdownOptions::new()
            .title("kestrel's commands".to_string())
            .show_footer(false);
        let page = clap_markdown::help_markdown_custom::<Cli>(&options);
        format!(
            "<!-- Generated from the clap definitions in src/cli/ by the test `commands_page_is_current`: \
             edit those, then run `KESTREL_BLESS=1 cargo test --release --bin kestrel`. -->\n\n{}",
            page.trim_end()
        ) + "\n"
    }

    #[test]
    fn commands_page_is_current() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/commands.md");
        let page = commands_page();
        if std::env::var_os("KESTREL_BLESS").is_some() {
            std::fs::write(&path, &page).expect("docs/commands.md is writable");
        }
        let shipped = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            shipped == page,
            "docs/commands.md is stale: the clap definitions changed; regenerate it with \
             `KESTREL_BLESS=1 cargo test --release --bin kestrel`"
        );
    }

    #[test]
    fn the_command_line_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }
}
