//! `kestrel new`: a commented starting mission from a template.

use std::path::PathBuf;

use super::status::{Status, usage_error};

/// Write a starting mission to edit: a world, agents and tasks that check and fly as they are.
///
/// Each template is one of the shipped missions, which the test suite checks and flies, with a
/// header saying what to change first and its name set to the file's: `room` (two agents, a wall,
/// a pick action, a region to avoid), `warehouse` (shelving, columns, three vehicles, every field
/// of the format), `building` (MF-BUG2 scouts searching offices for a cue by laser alone), `corridor`
/// (a corridor flown by the camera), `fleet` (eight agents patrolling a pillared hall). Refuses to
/// overwrite a file unless `--force`. Beside it goes `kestrel.schema.json` (`kestrel schema`), which the
/// mission's first line points editors at (key completion, documentation, typos flagged).
#[derive(clap::Args)]
pub struct Args {
    /// The mission file to write.
    file: PathBuf,
    /// What to start from.
    #[arg(long, value_enum, default_value_t = Template::Room)]
    template: Template,
    /// Overwrite the file if it exists.
    #[arg(long)]
    force: bool,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Template {
    /// Two agents in a room split by a wall: a pick action, a dock, a gate to avoid.
    Room,
    /// A warehouse with shelving rows and columns, three vehicles, task files inlined.
    Warehouse,
    /// Office floors searched for a gas leak by MF-BUG2 scouts (thesis ch. 4).
    Building,
    /// Two rooms joined by a 20 m corridor flown by the camera (thesis ch. 5).
    Corridor,
    /// Eight agents patrolling a pillared hall.
    Fleet,
}

impl Template {
    /// The shipped mission it is, and what its header says to change first.
    fn source(self) -> (&'static str, &'static str, &'static str) {
        match self {
            Template::Room => (
                "room",
                include_str!("../../missions/two_rooms.toml"),
                "the room's bounds and wall, the regions (spheres or boxes), then each agent's start \
                 and task (LTL over region and action names)",
            ),
            Template::Warehouse => (
                "warehouse",
                include_str!("../../missions/warehouse_three_agents.toml"),
                "the shelving rows and regions, then the three agents; the planner sections show \
                 every setting with its default",
            ),
            Template::Building => (
                "building",
                include_str!("../../missions/building_offices.toml"),
                "the floors and their rooms, the cue's place, then the scouts' goal estimates",
            ),
            Template::Corridor => (
                "corridor",
                include_str!("../../missions/corridor_straight.toml"),
                "the corridor's entry, exit and width, then the task through it",
            ),
            Template::Fleet => (
                "fleet",
                include_str!("../../missions/fleet_hall_8.toml"),
                "the hall's pillars and regions, then the agents' starts and patrol tasks",
            ),
        }
    }
}

/// Task files the templates name, inlined so that the new mission stands alone.
const SPECS: &[(&str, &str)] = &[
    (
        "../specs/deliver.ltl",
        include_str!("../../specs/deliver.ltl"),
    ),
    (
        "../specs/patrol.ltl",
        include_str!("../../specs/patrol.ltl"),
    ),
];

/// File name of the schema written beside a new mission.
pub const SCHEMA_FILE: &str = "kestrel.schema.json";

/// The template's text for a mission named `name`: a header, the name replaced, task files inlined;
/// with `schema`, a first line pointing editors at it.
pub fn render(template: Template, name: &str, schema: Option<&str>) -> String {
    let (label, text, first) = template.source();
    let quoted = toml::Value::String(name.to_string()).to_string();
    let mut out = schema.map_or_else(String::new, |s| format!("#:schema ./{s}\n"));
    out.push_str(&format!("# Written by `kestrel new --template {label}`.\n"));
    let mut line = String::from("# Change first:");
    for word in first.split_whitespace() {
        if line.len() + 1 + word.len() > 98 {
            out.push_str(&line);
            out.push('\n');
            line = String::from("#");
        }
        line.push(' ');
        line.push_str(word);
    }
    out.push_str(&line);
    out.push_str(".\n# Every key, its unit and default: docs/mission-format.md. Then `kestrel check` this file\n\
                  # (every problem with its place) and `kestrel run` it.\n");
    let mut named = false;
    // The shipped mission's own schema line points into the repository.
    for line in text.lines().filter(|l| !l.starts_with("#:schema")) {
        if !named && line.starts_with("name = ") {
            out.push_str(&format!("name = {quoted}\n"));
            named = true;
            continue;
        }
        let spec = line
            .strip_prefix("task_file = \"")
            .and_then(|rest| rest.strip_suffix('"'))
            .and_then(|path| SPECS.iter().find(|(p, _)| *p == path));
        match spec {
            Some((path, spec)) => {
                let formula: Vec<&str> = spec
                    .lines()
                    .map(str::trim)
                    .filter(|l| !l.is_empty() && !l.starts_with('#'))
                    .collect();
                out.push_str(&format!(
                    "task = '{}'   # was {}\n",
                    formula.join(" "),
                    path.trim_start_matches("../")
                ));
            }
            None => {
                out.push_str(line);
                out.push('\n');
            }
        }
    }
    out
}

pub fn run(args: Args) -> Status {
    if args.file.exists() && !args.force {
        return usage_error(format!(
            "{} exists: choose another name, or pass --force to overwrite it",
            args.file.display()
        ));
    }
    let name = args.file.file_stem().map_or_else(
        || "mission".to_string(),
        |s| s.to_string_lossy().to_string(),
    );
    let folder = args
        .file
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    if let Err(e) = std::fs::create_dir_all(folder) {
        return usage_error(format!("cannot create {}: {e}", folder.display()));
    }
    let schema_path = folder.join(SCHEMA_FILE);
    let schema = write_schema(&schema_path);
    let text = render(args.template, &name, schema.is_ok().then_some(SCHEMA_FILE));
    if let Err(e) = std::fs::write(&args.file, text) {
        return usage_error(format!("cannot write {}: {e}", args.file.display()));
    }
    let f = args.file.display();
    match schema {
        Ok(path) => println!(
            "wrote {f} and its schema {}: `kestrel check {f}`, then `kestrel run {f}`",
            path.display()
        ),
        Err(why) => println!(
            "wrote {f} (without a schema line: {why}): `kestrel check {f}`, then `kestrel run {f}`"
        ),
    }
    Status::SUCCESS
}

/// Writes the mission schema at `path`, unless a file there is not one of kestrel's (a schema kestrel
/// wrote is replaced by the current one); says why not.
fn write_schema(path: &std::path::Path) -> Result<&std::path::Path, String> {
    let text = kestrel::mission::schema::json_schema_text();
    if let Ok(old) = std::fs::read_to_string(path) {
        if old == text {
            return Ok(path);
        }
        if !old.contains("\"title\": \"kestrel mission\"") {
            return Err(format!("{} exists and is not kestrel's", path.display()));
        }
    }
    std::fs::write(path, text)
        .map(|()| path)
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}
