//! `kestrel show`: a Rerun recording of a mission's world.

use std::path::PathBuf;

use kestrel::record;

use super::input::load_mission;
use super::output::{RecordingTitle, write_recording};
use super::status::{Status, usage_error};

/// Write a Rerun recording of a mission's world (open it with `rerun FILE.rrd`).
///
/// Writes a Rerun recording of the world: bounds, obstacles (solid), regions (translucent,
/// labelled), each agent's start as a quadrotor marker, and a blueprint that opens on a 3-D view.
/// Default output `<mission name>.rrd`.
#[derive(clap::Args)]
pub struct Args {
    /// Mission file (TOML).
    mission: PathBuf,
    /// Output recording; default `<mission name>.rrd` in the current folder.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

pub fn run(args: Args) -> Status {
    let mission = match load_mission(&args.mission) {
        Ok(m) => m,
        Err(status) => return status,
    };
    let out = args
        .output
        .unwrap_or_else(|| PathBuf::from(format!("{}.rrd", mission.name)));
    let title = RecordingTitle {
        stream: "show",
        recording_id: format!("world-{}", mission.name),
        name: format!("{} — world", mission.name),
    };
    match write_recording(
        &out,
        &title,
        &record::scene::world_blueprint(),
        &mission,
        |_| Ok(()),
    ) {
        Ok(()) => {
            println!(
                "wrote {} — open it with `rerun {}`",
                out.display(),
                out.display()
            );
            Status::SUCCESS
        }
        Err(e) => usage_error(e),
    }
}
