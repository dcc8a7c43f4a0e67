//! The commands of the `kestrel` binary, one file each: its clap `Args` and its `run`, which returns
//! the command's [`status::Status`]. Shared here: the exit status, reading a mission (and the agent or region
//! a command names), and writing JSON, tables and recordings. Adding a command is adding a file and
//! one variant of `Command` in `main.rs`.

pub mod agent;
pub mod bench;
pub mod bitrrt;
pub mod check;
pub mod clean;
pub mod completions;
pub mod dmoc;
pub mod export;
pub mod fly;
pub mod input;
pub mod ltl;
pub mod new;
pub mod output;
pub mod plan;
pub mod run;
pub mod schema;
pub mod serve;
pub mod show;
pub mod sim;
pub mod status;
