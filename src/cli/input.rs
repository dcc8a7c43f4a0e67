//! What commands read: a mission file (diagnostics printed, the status when it is not valid), and the
//! agent or region a command names in it.

use std::io::IsTerminal;
use std::path::Path;

use kestrel::mission::{self, Agent, Checked, Diagnostic, Mission};
use kestrel::world::Region;

use super::status::{Status, usage_error};

fn use_color() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none()
}

/// Prints diagnostics on standard error, in colour on a terminal unless `NO_COLOR` is set.
pub fn print_diagnostics(diagnostics: &[Diagnostic]) {
    let color = use_color();
    for d in diagnostics {
        eprintln!("{}", d.render(color));
    }
}

/// Loads a mission, printing its diagnostics; `Err` carries the exit status (1 invalid, 2 unreadable).
/// The mission a finished run flew — `mission`, or the copy in `run_dir` — and its path; a usage
/// error when `run_dir` is not a run folder.
pub fn run_mission(
    run_dir: &Path,
    mission: Option<&Path>,
) -> Result<(Mission, std::path::PathBuf), Status> {
    if !run_dir.is_dir() {
        return Err(super::status::usage_error(format!(
            "{} is not a run folder: give the folder `kestrel run` wrote (its --out)",
            run_dir.display()
        )));
    }
    let path = mission.map_or_else(|| run_dir.join("mission.toml"), Path::to_path_buf);
    load_mission(&path).map(|m| (m, path))
}

pub fn load_mission(path: &Path) -> Result<Mission, Status> {
    match mission::check_file(path) {
        Ok(Checked {
            mission: Some(m),
            diagnostics,
        }) => {
            print_diagnostics(&diagnostics);
            Ok(m)
        }
        Ok(Checked { diagnostics, .. }) => {
            print_diagnostics(&diagnostics);
            eprintln!(
                "error: {} is not a valid mission (run `kestrel check` for details)",
                path.display()
            );
            Err(Status::FAILURE)
        }
        Err(e) => Err(usage_error(e)),
    }
}

/// The mission at `path`, or without one the thesis's two-agent mission built into the binary;
/// `Err` carries the exit status.
pub fn mission_or_thesis(path: Option<&Path>) -> Result<Mission, Status> {
    match path {
        Some(path) => load_mission(path),
        None => kestrel::mission::thesis::thesis_mission().map_err(usage_error),
    }
}

/// The agent named `name` (default: the first) with its index, or a usage error listing the agents.
pub fn find_agent<'m>(
    mission: &'m Mission,
    path: &Path,
    name: Option<&str>,
) -> Result<(usize, &'m Agent), Status> {
    mission
        .agents
        .iter()
        .enumerate()
        .find(|(_, a)| name.is_none_or(|n| a.name == n))
        .ok_or_else(|| {
            let names: Vec<&str> = mission.agents.iter().map(|a| a.name.as_str()).collect();
            usage_error(format!(
                "no agent `{}` in {} (agents: {})",
                name.unwrap_or(""),
                path.display(),
                names.join(", ")
            ))
        })
}

/// The region named `name` (default: the first), or a usage error listing the regions.
pub fn find_region<'m>(mission: &'m Mission, name: Option<&str>) -> Result<&'m Region, Status> {
    mission
        .world
        .regions
        .iter()
        .find(|r| name.is_none_or(|n| r.name == n))
        .ok_or_else(|| {
            let names: Vec<&str> = mission
                .world
                .regions
                .iter()
                .map(|r| r.name.as_str())
                .collect();
            usage_error(format!(
                "no region `{}` (regions: {})",
                name.unwrap_or(""),
                names.join(", ")
            ))
        })
}

/// The indices of the agents `names` (as given to `option`), in mission order, or a usage error
/// naming the unknown one with the closest name or the list of agents.
pub fn agent_indices(
    mission: &Mission,
    names: &[String],
    option: &str,
) -> Result<Vec<usize>, Status> {
    let known: Vec<&str> = mission.agents.iter().map(|a| a.name.as_str()).collect();
    let mut indices = Vec::new();
    for name in names.iter().map(|n| n.trim()).filter(|n| !n.is_empty()) {
        let Some(i) = known.iter().position(|k| *k == name) else {
            return Err(usage_error(format!(
                "{option}: no agent `{name}` in the mission; {}",
                mission::suggestion(name, &known)
            )));
        };
        if !indices.contains(&i) {
            indices.push(i);
        }
    }
    indices.sort_unstable();
    Ok(indices)
}
