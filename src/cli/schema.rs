//! `kestrel schema`: the mission format as a JSON Schema, for editors.

use std::path::PathBuf;

use super::status::{Status, usage_error};

/// Print the JSON Schema (draft-07) of the mission format, for an editor's TOML support.
///
/// Generated from the definitions the loader uses: each key's documentation, its type and shape,
/// the planner's defaults, and unknown keys flagged. Point a mission at it with a first line
/// `#:schema ./mission.schema.json` (taplo, VS Code's Even Better TOML, Helix); the repository's
/// copy is `schema/mission.schema.json`. What needs the whole file — names, geometry, tasks — is
/// still `kestrel check`'s.
#[derive(clap::Args)]
pub struct Args {
    /// Write the schema to this file instead of printing it.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

pub fn run(args: Args) -> Status {
    let text = kestrel::mission::schema::json_schema_text();
    match args.output {
        None => {
            print!("{text}");
            Status::SUCCESS
        }
        Some(path) => match std::fs::write(&path, text) {
            Ok(()) => {
                println!("wrote the mission schema to {}", path.display());
                Status::SUCCESS
            }
            Err(e) => usage_error(format!("cannot write {}: {e}", path.display())),
        },
    }
}
