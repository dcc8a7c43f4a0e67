//! `kestrel clean`: what runs that died hard (SIGKILL, power loss) left behind — their iceoryx2
//! shared memory, released through iceoryx2's API, and recordings without a footer, re-finalized.
//! Runs whose processes are alive are left alone.

use std::path::{Path, PathBuf};

use clap::Args as ClapArgs;

use super::status::{Status, usage_error};
use kestrel::comm::services;
use kestrel::record::repair::{self, Refinalized};

/// Remove what runs killed hard left behind: their shared memory, and recordings without a footer
/// (re-finalized).
///
/// What runs killed hard left behind: the shared memory of every run whose processes are all dead
/// (through iceoryx2's API; `kestrel run` does this part at start too), and, in the given run
/// folders or folders of run folders (default `runs/`), recordings without a footer, re-finalized
/// with every complete message they hold. Runs still alive are left alone.
#[derive(ClapArgs)]
pub struct Args {
    /// Run folders, or folders of run folders, whose recordings to check (default `runs/`).
    folders: Vec<PathBuf>,
}

pub fn run(args: Args) -> Status {
    let released = services::clean_stale_runs("");
    println!("shared memory: released {released} dead run(s)");
    // The default `runs/` may not exist yet; a folder the user named must.
    let named = !args.folders.is_empty();
    let folders = if named {
        args.folders
    } else {
        vec![PathBuf::from("runs")]
    };
    let mut status = Status::SUCCESS;
    let (mut repaired, mut complete) = (0, 0);
    for folder in &folders {
        if !folder.is_dir() {
            if named {
                status = status.max(usage_error(format!("{} is not a folder", folder.display())));
            }
            continue;
        }
        for run in run_folders(folder) {
            if let Some(pid) = live_process(&run) {
                println!("{}: still running (pid {pid}), left alone", run.display());
                continue;
            }
            for file in recordings(&run) {
                match repair::refinalize(&file) {
                    Ok(Refinalized::Complete) => complete += 1,
                    Ok(Refinalized::Repaired { messages }) => {
                        repaired += 1;
                        println!(
                            "{}: had no footer; re-finalized with its {messages} complete messages",
                            file.display()
                        );
                    }
                    Err(e) => status = status.max(usage_error(e)),
                }
            }
        }
    }
    println!("recordings: {repaired} re-finalized, {complete} already complete");
    status
}

/// `folder` itself when it is a run folder (it has recordings or `processes.json`), else its
/// subfolders that are, sorted.
fn run_folders(folder: &Path) -> Vec<PathBuf> {
    let is_run = |p: &Path| p.join("processes.json").is_file() || !recordings(p).is_empty();
    if is_run(folder) {
        return vec![folder.to_path_buf()];
    }
    let mut out: Vec<PathBuf> = std::fs::read_dir(folder)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir() && is_run(p))
        .collect();
    out.sort();
    out
}

fn recordings(run: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(run)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "rrd"))
        .collect();
    out.sort();
    out
}

/// A process of the run (from its `processes.json`, or the `serve.json` of a host that served agents
/// for it) that is still a live kestrel process.
fn live_process(run: &Path) -> Option<u32> {
    let mut pids = Vec::new();
    for (file, head) in [("processes.json", "coordinator"), ("serve.json", "serve")] {
        let Some(json) = std::fs::read_to_string(run.join(file))
            .ok()
            .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        else {
            continue;
        };
        pids.extend(json.get(head).and_then(serde_json::Value::as_u64));
        pids.extend(
            json.get("agents")
                .and_then(serde_json::Value::as_array)
                .into_iter()
                .flatten()
                .filter_map(|a| a.get("pid").and_then(serde_json::Value::as_u64)),
        );
    }
    pids.into_iter()
        .filter_map(|pid| u32::try_from(pid).ok())
        .find(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|cmd| String::from_utf8_lossy(&cmd).contains("kestrel"))
        })
}
