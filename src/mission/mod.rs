//! Mission files: the TOML format (`schema_version = 1`), validation that reports every problem at once
//! with its exact location, and the validated [`Mission`].

pub mod diagnostic;
pub mod schema;
pub mod settings;
mod spans;
pub mod thesis;
mod validate;

use std::io;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use crate::dynamics::QuadrotorParams;
use crate::ltl::Formula;
use crate::world::World;

pub use diagnostic::{Diagnostic, DiagnosticKind, SourceFile};
pub use settings::PlannerSettings;
pub use validate::{check_source, suggestion};

/// A validated mission.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    pub name: String,
    pub description: Option<String>,
    pub world: World,
    pub agents: Vec<Agent>,
    pub planner: PlannerSettings,
    /// What changes while the mission is flown (`[[events]]`), in time order.
    pub events: Vec<MissionEvent>,
}

/// A change to the world at a simulated time (`[[events]]`).
#[derive(Debug, Clone, PartialEq)]
pub struct MissionEvent {
    /// Simulated time, s.
    pub at_s: f64,
    pub change: WorldChange,
}

/// What an event changes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum WorldChange {
    /// No agent may enter the region (by index into the world's regions) from then on.
    Close { region: usize },
    /// The region may be entered again.
    Open { region: usize },
    /// The agent (by index) is lost: its process is killed, as a crash would end it.
    Lost { agent: usize },
}

impl MissionEvent {
    /// "`gate` closed at t = 6.00 s", "`uav2` lost at t = 3.00 s", for messages.
    pub fn describe(&self, world: &World, agents: &[Agent]) -> String {
        let region = |r: usize| world.regions.get(r).map_or("?", |r| r.name.as_str());
        let (name, what) = match self.change {
            WorldChange::Close { region: r } => (region(r), "closed"),
            WorldChange::Open { region: r } => (region(r), "opened"),
            WorldChange::Lost { agent } => {
                (agents.get(agent).map_or("?", |a| a.name.as_str()), "lost")
            }
        };
        format!("`{name}` {what} at t = {:.2} s", self.at_s)
    }
}

/// One quadrotor and its task.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    pub name: String,
    /// Start position, m.
    pub start: Vector3<f64>,
    /// Start heading about world z, rad.
    pub yaw: f64,
    /// The preset the vehicle was built from, if any.
    pub vehicle_preset: Option<String>,
    pub vehicle: QuadrotorParams,
    pub task: Task,
    pub actions: Vec<Action>,
    /// Radius kept free of obstacles and other agents, m.
    pub safety_radius: f64,
    /// The onboard camera, which flies the corridors.
    pub camera: crate::vision::CameraSettings,
    pub navigation: Navigation,
    /// Where the agent ends once its task is flown.
    pub at_end: AtEnd,
    /// The real vehicle that flies its exported trajectory, if the mission names one.
    pub crazyflie: Option<CrazyflieLink>,
}

/// A Crazyflie by its radio address (`[agents.crazyflie]`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CrazyflieLink {
    /// `radio://…` or `usb://…`.
    pub uri: String,
    /// Crazyswarm2 robot type (default `cf21`).
    pub kind: String,
}

/// Where an agent ends once its task is flown (`at_end` in the mission).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AtEnd {
    /// Back to its start, and hover there (the default).
    #[default]
    Home,
    /// Hover at its last goal, as a multi-agent path finding agent stays at its target.
    Stay,
}

/// How an agent navigates.
#[derive(Debug, Clone, PartialEq)]
pub enum Navigation {
    /// Its LTL task planned on the map (octree, product, BiTRRT, DMOC; thesis ch. 6).
    Map,
    /// MF-BUG2 through a building by laser, position fix and cue sensor alone (thesis ch. 4).
    MfBug2(Box<crate::mf_bug2::Bug2Task>),
}

impl Agent {
    /// The MF-BUG2 task, if the agent navigates by it.
    pub fn bug2(&self) -> Option<&crate::mf_bug2::Bug2Task> {
        match &self.navigation {
            Navigation::MfBug2(t) => Some(t),
            Navigation::Map => None,
        }
    }
}

/// An agent's LTL task.
#[derive(Debug, Clone, PartialEq)]
pub struct Task {
    /// The formula as written (comments of spec files blanked out).
    pub text: String,
    pub formula: Formula,
    /// `None` for an inline task, else the spec file it was read from.
    pub file: Option<PathBuf>,
}

/// Something an agent can do in some regions, which becomes an atomic proposition of its task.
#[derive(Debug, Clone, PartialEq)]
pub struct Action {
    pub name: String,
    pub regions: Vec<String>,
    /// s.
    pub duration: f64,
}

/// The outcome of checking a mission: the mission when there is no error, and every diagnostic
/// (errors and warnings) in file order.
#[derive(Debug, Clone)]
pub struct Checked {
    pub mission: Option<Mission>,
    pub diagnostics: Vec<Diagnostic>,
}

impl Task {
    /// The task's text on one line, whitespace collapsed (file tasks keep blanked comments for spans).
    pub fn display(&self) -> String {
        self.text.split_whitespace().collect::<Vec<_>>().join(" ")
    }
}

/// Failure to load a mission file.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot read {path}: {source}")]
    Io { path: PathBuf, source: io::Error },
    #[error("{path} is not valid: {count} problem(s)", count = diagnostics.len())]
    Invalid {
        path: PathBuf,
        diagnostics: Vec<Diagnostic>,
    },
}

/// Largest mission file accepted, bytes (a mission is a page of TOML; this bounds memory on bad input).
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;

/// Reads a file as UTF-8 text, refusing anything larger than [`MAX_FILE_BYTES`].
pub fn read_text(path: &Path) -> io::Result<String> {
    String::from_utf8(read_bytes(path)?).map_err(|e| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// Reads a file, refusing a directory or anything larger than [`MAX_FILE_BYTES`].
fn read_bytes(path: &Path) -> io::Result<Vec<u8>> {
    let meta = std::fs::metadata(path)?;
    if meta.is_dir() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "is a directory",
        ));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "file is {} bytes, more than the {} accepted",
                meta.len(),
                MAX_FILE_BYTES
            ),
        ));
    }
    std::fs::read(path)
}

/// Checks the mission file at `path`; spec files named by `task_file` are read relative to its folder.
pub fn check_file(path: &Path) -> Result<Checked, LoadError> {
    let bytes = read_bytes(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let text = match String::from_utf8(bytes) {
        Ok(text) => text,
        // The file was read: it is an invalid mission, shown at its first bad byte.
        Err(e) => return Ok(not_utf8(path, e)),
    };
    let source = SourceFile::new(path.display().to_string(), text);
    let base = path.parent().unwrap_or(Path::new("."));
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(check_source(&source, &stem, base, &mut |p: &Path| {
        read_text(p)
    }))
}

/// The diagnostic of a file that is not UTF-8, with its caret on the first invalid byte (the text
/// shown is the file with each invalid sequence replaced by U+FFFD).
fn not_utf8(path: &Path, e: std::string::FromUtf8Error) -> Checked {
    let at = e.utf8_error().valid_up_to();
    let byte = e.as_bytes().get(at).copied().unwrap_or(0);
    let text = String::from_utf8_lossy(e.as_bytes()).into_owned();
    let end = (at + '\u{FFFD}'.len_utf8()).min(text.len());
    let source = SourceFile::new(path.display().to_string(), text);
    let diagnostic = Diagnostic::error(
        DiagnosticKind::Encoding,
        &source,
        at..end,
        format!("not UTF-8 text: byte 0x{byte:02x} at offset {at} is not valid here"),
    )
    .with_label("this byte")
    .with_help("a mission is TOML, which is UTF-8: save the file as UTF-8");
    Checked {
        mission: None,
        diagnostics: vec![diagnostic],
    }
}

/// Loads and validates the mission at `path`.
pub fn load(path: &Path) -> Result<Mission, LoadError> {
    let checked = check_file(path)?;
    match checked.mission {
        Some(m) => Ok(m),
        None => Err(LoadError::Invalid {
            path: path.to_path_buf(),
            diagnostics: checked
                .diagnostics
                .into_iter()
                .filter(Diagnostic::is_error)
                .collect(),
        }),
    }
}

/// `text` with its `task_file = "<file>"` line replaced by the task itself, read from `spec` (comment
/// and blank lines dropped), so that an embedded mission needs no file beside it.
pub fn inline_task_file(text: &str, file: &str, spec: &str) -> String {
    let task = spec
        .lines()
        .filter(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .collect::<Vec<_>>()
        .join(" ");
    text.replace(
        &format!("task_file = \"{file}\""),
        &format!("task = '{}'", task.trim()),
    )
}

impl Mission {
    /// Parses a mission from text (for embedded missions; `task_file`s are resolved against `base`).
    pub fn from_text(name: &str, text: &str, base: &Path) -> Result<Mission, Vec<Diagnostic>> {
        let source = SourceFile::new(name, text);
        let checked = check_source(&source, name, base, &mut |p: &Path| read_text(p));
        checked.mission.ok_or(checked.diagnostics)
    }
}
