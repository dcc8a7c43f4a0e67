//! Subcommands of the `kestrel` binary that live outside `main.rs`: the executive's `run` and `agent`.

pub mod dmoc;
pub mod run;
