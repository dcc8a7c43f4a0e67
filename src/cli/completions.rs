//! `kestrel completions` and `kestrel man`: shell completions and manual pages, generated from the
//! same clap definitions as `--help`.

use std::path::PathBuf;

use clap::CommandFactory;

use super::status::{Status, usage_error};

/// Print a completion script for a shell, generated from the command line's definitions.
///
/// bash: `kestrel completions bash > ~/.local/share/bash-completion/completions/kestrel`; zsh:
/// into a folder on `$fpath` as `_kestrel`; fish: `~/.config/fish/completions/kestrel.fish`.
#[derive(clap::Args)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    shell: clap_complete::Shell,
}

pub fn completions(args: CompletionsArgs) -> Status {
    let mut command = crate::Cli::command();
    clap_complete::generate(args.shell, &mut command, "kestrel", &mut std::io::stdout());
    Status::SUCCESS
}

/// Write the manual pages (roff): `kestrel.1` and one `kestrel-<command>.1` per command.
///
/// Without `-o` prints `kestrel.1`; `man -l kestrel.1` reads it. Generated from the same
/// definitions as `--help`.
#[derive(clap::Args)]
pub struct ManArgs {
    /// Folder to write every page into.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

pub fn man(args: ManArgs) -> Status {
    let command = crate::Cli::command();
    let Some(dir) = args.output else {
        return match clap_mangen::Man::new(command).render(&mut std::io::stdout()) {
            Ok(()) => Status::SUCCESS,
            Err(e) => usage_error(format!("cannot write the page: {e}")),
        };
    };
    if let Err(e) = std::fs::create_dir_all(&dir) {
        return usage_error(format!("cannot create {}: {e}", dir.display()));
    }
    match clap_mangen::generate_to(command, &dir) {
        Ok(()) => {
            println!(
                "wrote the manual pages to {}: `man -l {}/kestrel.1`",
                dir.display(),
                dir.display()
            );
            Status::SUCCESS
        }
        Err(e) => usage_error(format!("cannot write into {}: {e}", dir.display())),
    }
}
