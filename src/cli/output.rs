//! What commands write: JSON on standard output, a benchmark's table or JSON, and a recording of a
//! mission (its name, blueprint and world first, then what the command logs).

use std::path::Path;

use kestrel::mission::Mission;
use kestrel::record::blueprint::Blueprint;
use kestrel::record::{self, RecordError, RrdWriter};

use super::status::{Status, usage_error};

/// A recording file being written by a command.
pub type Recording = RrdWriter<std::io::BufWriter<std::fs::File>>;

/// Prints `value` as pretty JSON on standard output.
pub fn print_json(value: &impl serde::Serialize) -> Result<(), Status> {
    let text = serde_json::to_string_pretty(value).map_err(usage_error)?;
    println!("{text}");
    Ok(())
}

/// Prints a benchmark's rows as JSON, or as the table `table` prints.
pub fn emit(rows: &impl serde::Serialize, json: bool, table: impl FnOnce()) -> Status {
    if json {
        if let Err(status) = print_json(rows) {
            return status;
        }
    } else {
        table();
    }
    Status::SUCCESS
}

/// What names a command's recording: its stream, recording id and the name the viewer shows.
pub struct RecordingTitle {
    pub stream: &'static str,
    pub recording_id: String,
    pub name: String,
}

/// Writes `out`: the title, `blueprint`, the world of `mission`, then whatever `body` logs; the file
/// is finalized (footer written) before this returns.
pub fn write_recording(
    out: &Path,
    title: &RecordingTitle,
    blueprint: &Blueprint,
    mission: &Mission,
    body: impl FnOnce(&mut Recording) -> Result<(), RecordError>,
) -> Result<(), RecordError> {
    let mut rec = RrdWriter::create(out, &title.recording_id, title.stream)?;
    rec.set_recording_name(&title.name)?;
    // The blueprint goes first so the viewer lays the recording out while it is still loading.
    rec.send_blueprint(blueprint)?;
    record::scene::log_world(&mut rec, mission)?;
    body(&mut rec)?;
    rec.finish()?;
    Ok(())
}
