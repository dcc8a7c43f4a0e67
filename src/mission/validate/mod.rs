//! From the raw file to a [`Mission`]: every check, every problem reported with its span.

use std::collections::HashMap;
use std::io;
use std::ops::Range;
use std::path::Path;

use super::schema::Spanned;
use nalgebra::Vector3;

use super::diagnostic::{Diagnostic, DiagnosticKind as Kind, SourceFile};
use super::schema::{RawAgent, RawMission, RawShape, RawVehicle, RawWorld, Vec3};
use super::settings::PlannerSettings;
use super::spans;
use super::{Action, Agent, AtEnd, Checked, Mission, Navigation, Task};
use crate::dynamics::QuadrotorParams;
use crate::geometry::{Aabb, Shape};
use crate::ltl;
use crate::mf_bug2::{Bug2Task, Direction};
use crate::vision::CameraSettings;
use crate::world::building::{Building, Cue, DEFAULT_SLAB_THICKNESS, Floor, Passage};
use crate::world::corridor::Corridor;
use crate::world::octree::MAX_REGIONS;
use crate::world::{Obstacle, Region, World};

mod agent;
mod building;
mod events;
mod navigation;
mod task;
mod vehicle;
mod world;

/// The warning of a mission without agents.
const NO_AGENTS: &str = "the mission has no agents";

/// Unknown keys and bad values reported before the parse gives up on the rest of the file.
const MAX_RECOVERIES: usize = 64;

/// Finest octree depth accepted: 2^16 cells per axis.
const MAX_OCTREE_DEPTH: u32 = 16;

/// Parses and validates a mission source. `base` is the folder `task_file`s are relative to;
/// `read_file` reads them (I/O stays with the caller). `default_name` names a mission without `name`.
pub fn check_source(
    source: &SourceFile,
    default_name: &str,
    base: &Path,
    read_file: &mut dyn FnMut(&Path) -> io::Result<String>,
) -> Checked {
    let (parsed, unknown, recovered) = parse_recovering(source);
    // A misspelled key leaves the key it meant missing: that follows from the first problem and is
    // not reported again.
    let meant: Vec<String> = unknown
        .iter()
        .filter_map(|d| d.help.as_deref()?.strip_prefix("did you mean `"))
        .filter_map(|rest| rest.split('`').next())
        .map(|name| format!("`{name}`"))
        .collect();
    let mut v = Validator {
        source,
        out: unknown,
    };
    let mission = parsed.and_then(|raw| v.mission(raw, default_name, base, read_file));
    let mut diagnostics = v.out;
    diagnostics.retain(|d| {
        d.kind != Kind::MissingField || !meant.iter().any(|name| d.message.contains(name.as_str()))
    });
    diagnostics.retain(|d| !recovered.follows(d));
    diagnostics.sort_by_key(|d| (d.file.name != source.name, d.span.start));
    let ok = !diagnostics.iter().any(Diagnostic::is_error);
    Checked {
        mission: if ok { mission } else { None },
        diagnostics,
    }
}

/// What the parse left out to go on past a value of the wrong type: the checks that then miss it
/// are not reported again.
#[derive(Default)]
struct Recovered {
    /// Entries blanked, by key, with the table that held them.
    entries: Vec<(String, Range<usize>)>,
    /// Names of the array elements (agents, regions, …) that held a bad value: blanked, or dropped
    /// when the value's key is required.
    items: Vec<String>,
    /// Whether an agent was dropped: "no agents" may follow.
    agent_dropped: bool,
}

impl Recovered {
    /// Whether `d` only repeats a problem already reported: a key found missing after its bad value
    /// was blanked, or a name unknown because its element was dropped.
    fn follows(&self, d: &Diagnostic) -> bool {
        let missing = d.kind == Kind::MissingField
            && self.entries.iter().any(|(key, table)| {
                table.start <= d.span.start && d.span.end <= table.end && d.message.contains(key)
            });
        let dropped = matches!(
            d.kind,
            Kind::UnknownName | Kind::UnknownRegion | Kind::UnknownProposition
        ) && d
            .message
            .rsplit_once("unknown ")
            .and_then(|(_, rest)| rest.split('`').nth(1))
            .is_some_and(|unknown| self.items.iter().any(|name| name == unknown));
        let no_agents = self.agent_dropped && d.message == NO_AGENTS;
        missing || dropped || no_agents
    }
}

/// Parses the file, going on past every problem the deserializer stops at that can be located: an
/// unknown key is reported and blanked out of the text (offsets and lines unchanged); so is a value
/// of the wrong type, shape or range, and when its key is required, the array element that holds it
/// (an agent, an obstacle, an action) is dropped instead. Returns the mission when the rest parses,
/// every such problem, and what was left out.
fn parse_recovering(source: &SourceFile) -> (Option<RawMission>, Vec<Diagnostic>, Recovered) {
    let mut found = Vec::new();
    let mut recovered = Recovered::default();
    let mut text = source.text.to_string();
    // The entries blanked for a bad value: if a later parse misses one, its element goes.
    let mut blanked: Vec<spans::Owner> = Vec::new();
    let parsed = loop {
        let e = match toml::from_str::<RawMission>(&text) {
            Ok(raw) => break Some(raw),
            Err(e) => e,
        };
        let Some(span) = e.span().filter(|_| found.len() < MAX_RECOVERIES) else {
            found.push(toml_error(source, &e));
            break None;
        };
        let diagnostic = toml_error(source, &e);
        let ranges = match diagnostic.kind {
            Kind::UnknownField => {
                found.push(diagnostic);
                spans::entry_ranges(&text, &span)
            }
            Kind::InvalidType | Kind::InvalidValue | Kind::UnknownName => {
                found.push(diagnostic);
                let owner = spans::owner(&text, &span);
                let ranges = owner
                    .as_ref()
                    .and_then(|o| spans::entry_ranges(&text, &o.key));
                if let Some(o) = &owner {
                    recovered.entries.push((o.name.clone(), o.table.clone()));
                    // The element may not survive its checks without the value: a name
                    // unknown because of it follows too.
                    recovered
                        .items
                        .extend(o.item.as_ref().and_then(|item| item.name.clone()));
                }
                blanked.extend(owner);
                ranges
            }
            Kind::MissingField => {
                // Missing because its bad value was blanked: a follow-on, not reported.
                let required = blanked
                    .iter()
                    .position(|o| {
                        e.message().contains(&format!("`{}`", o.name))
                            && o.item.as_ref().is_none_or(|item| {
                                item.extent.start <= span.start && span.start <= item.extent.end
                            })
                    })
                    .map(|at| blanked.remove(at));
                match required {
                    // The bad value's key is required: its element goes, already reported.
                    Some(o) => o.item.map(|item| {
                        recovered.agent_dropped |= item.array == "agents";
                        item.ranges
                    }),
                    None => {
                        found.push(diagnostic);
                        None
                    }
                }
            }
            _ => {
                found.push(diagnostic);
                None
            }
        };
        match ranges.map(|r| spans::blanked(&text, &r)) {
            Some(rest) if rest != text => text = rest,
            _ => break None,
        }
    };
    (parsed, found, recovered)
}

/// A TOML or schema error from the deserializer, classified.
fn toml_error(source: &SourceFile, e: &toml::de::Error) -> Diagnostic {
    let message = e.message().trim().to_string();
    let span = e.span().unwrap_or(0..0);
    let (kind, help) = if message.starts_with("unknown field") {
        (Kind::UnknownField, unknown_field_help(&message))
    } else if message.starts_with("missing field") {
        (
            Kind::MissingField,
            "add the missing key to this table".to_string(),
        )
    } else if message.starts_with("invalid type") || message.starts_with("invalid length") {
        (
            Kind::InvalidType,
            "see the mission format in docs/mission-format.md".to_string(),
        )
    } else if message.starts_with("unknown variant") {
        (Kind::UnknownName, unknown_field_help(&message))
    } else if message.contains("out of range") || message.starts_with("invalid value") {
        (
            Kind::InvalidValue,
            "see the mission format in docs/mission-format.md".to_string(),
        )
    } else {
        (Kind::Syntax, "this is not valid TOML here".to_string())
    };
    let first_line = message.lines().next().unwrap_or("invalid TOML");
    let first_line = match kind {
        Kind::InvalidType | Kind::InvalidValue => in_words(first_line),
        _ => first_line.to_string(),
    };
    Diagnostic::error(kind, source, span, first_line.clone())
        .with_label(first_line)
        .with_help(help)
}

/// serde's expectation in the mission's words: "expected f64" is "expected a number".
fn in_words(message: &str) -> String {
    let Some((head, expected)) = message.rsplit_once("expected ") else {
        return message.to_string();
    };
    let words = match expected.trim() {
        "f64" | "f32" => "a number",
        "u8" | "u16" | "u32" | "u64" | "usize" => "a whole number, 0 or more",
        "i8" | "i16" | "i32" | "i64" | "isize" => "a whole number",
        "a boolean" | "bool" => "true or false",
        other => other,
    };
    format!("{head}expected {words}")
}

/// The help of an unknown key or variant: "did you mean …" when one known name is close, then the
/// names serde expected (its message reads "unknown field `x`, expected one of `a`, `b`").
fn unknown_field_help(message: &str) -> String {
    let Some((head, rest)) = message.split_once("expected") else {
        return "check the spelling against docs/mission-format.md".to_string();
    };
    let expected = format!("expected {}", rest.trim());
    let word = head.split('`').nth(1).unwrap_or("");
    let known: Vec<&str> = rest.split('`').skip(1).step_by(2).collect();
    match suggestion(word, &known) {
        s if s.starts_with("did you mean") => format!("{s} ({expected})"),
        _ => expected,
    }
}

struct Validator<'a> {
    source: &'a SourceFile,
    out: Vec<Diagnostic>,
}

impl Validator<'_> {
    fn error(
        &mut self,
        kind: Kind,
        span: Range<usize>,
        message: impl Into<String>,
        help: impl Into<String>,
    ) {
        let message = message.into();
        self.out.push(
            Diagnostic::error(kind, self.source, span, message.clone())
                .with_label(message)
                .with_help(help),
        );
    }

    fn finite3(&mut self, v: &Spanned<Vec3>, what: &str) -> Option<Vector3<f64>> {
        if v.get_ref().iter().all(|x| x.is_finite()) {
            Some(Vector3::from(*v.get_ref()))
        } else {
            self.error(
                Kind::InvalidValue,
                v.span(),
                format!("{what} must be finite numbers"),
                "replace nan/inf by a number",
            );
            None
        }
    }

    /// A key the format requires but the struct keeps optional (so that a bad value in it does not
    /// stop the parse): reported at its table when missing, as the deserializer would.
    fn required<'r, T>(
        &mut self,
        v: &'r Option<Spanned<T>>,
        table: Range<usize>,
        key: &str,
    ) -> Option<&'r Spanned<T>> {
        if v.is_none() {
            self.error(
                Kind::MissingField,
                table,
                format!("missing field `{key}`"),
                "add the missing key to this table",
            );
        }
        v.as_ref()
    }

    fn positive(&mut self, v: &Spanned<f64>, what: &str, unit: &str) -> Option<f64> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Some(x)
        } else {
            self.error(
                Kind::InvalidValue,
                v.span(),
                format!("{what} must be positive, got {x}"),
                format!("give {what} in {unit}, greater than 0"),
            );
            None
        }
    }

    fn mission(
        &mut self,
        raw: RawMission,
        default_name: &str,
        base: &Path,
        read_file: &mut dyn FnMut(&Path) -> io::Result<String>,
    ) -> Option<Mission> {
        if *raw.schema_version.get_ref() != 1 {
            self.error(
                Kind::SchemaVersion,
                raw.schema_version.span(),
                format!(
                    "unsupported schema_version {}",
                    raw.schema_version.get_ref()
                ),
                "this kestrel reads schema_version = 1",
            );
        }
        let name = raw
            .name
            .as_ref()
            .map_or_else(|| default_name.to_string(), |n| n.get_ref().clone());
        if let Some(n) = &raw.name
            && !valid_entity_name(n.get_ref())
        {
            self.error(
                Kind::InvalidValue,
                n.span(),
                format!("invalid mission name `{}`", n.get_ref()),
                NAME_HELP,
            );
        }
        let world = self.world(&raw);
        let planner = match &raw.planner {
            Some(p) => {
                for (path, problem) in p.get_ref().validate() {
                    let mut key_path = vec!["planner"];
                    key_path.extend_from_slice(&path);
                    let span =
                        spans::value_span(&self.source.text, &key_path).unwrap_or_else(|| p.span());
                    self.error(
                        Kind::InvalidValue,
                        span,
                        format!("planner.{} {problem}", path.join(".")),
                        "see the [planner] defaults in docs/mission-format.md",
                    );
                }
                p.get_ref().clone()
            }
            None => PlannerSettings::default(),
        };
        let agents = self.agents(&raw.agents, world.as_ref(), base, read_file);
        let events = self.events(&raw.events, world.as_ref(), agents.as_deref());
        Some(Mission {
            name,
            description: raw.description.clone(),
            world: world?,
            agents: agents?,
            planner,
            events: events?,
        })
    }
}

const NAME_HELP: &str =
    "names match [a-z_][a-zA-Z0-9_.]* so they can appear in tasks and entity paths";

fn valid_entity_name(s: &str) -> bool {
    ltl::syntax::is_plain_identifier(s) && !s.contains('.')
}

/// "did you mean …" from the closest known name, else the list of known names.
pub fn suggestion(word: &str, known: &[&str]) -> String {
    let best = known
        .iter()
        .map(|k| (strsim::damerau_levenshtein(word, k), *k))
        .filter(|(d, k)| *d <= (k.len().max(word.len()) / 3).max(1))
        .min();
    match best {
        Some((_, k)) => format!("did you mean `{k}`?"),
        None if known.is_empty() => "no names are defined here".to_string(),
        None => format!("known names: {}", quoted_list(known)),
    }
}

fn quoted_list(items: &[&str]) -> String {
    items
        .iter()
        .map(|s| format!("`{s}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Spec-file text with `#` comments (outside double quotes) replaced by spaces, so offsets still match.
pub(crate) fn blank_comments(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut in_quotes = false;
    let mut in_comment = false;
    for c in text.chars() {
        match c {
            '\n' => {
                in_comment = false;
                out.push('\n');
            }
            _ if in_comment => out.extend(std::iter::repeat_n(' ', c.len_utf8())),
            '#' if !in_quotes => {
                in_comment = true;
                out.push(' ');
            }
            '"' => {
                in_quotes = !in_quotes;
                out.push(c);
            }
            _ => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::unknown_field_help;

    #[test]
    fn a_misspelled_key_gets_the_closest_known_one_and_the_list() {
        let help = unknown_field_help(
            "unknown field `saftey_radius`, expected one of `name`, `start`, `safety_radius`, `task`",
        );
        assert!(
            help.starts_with("did you mean `safety_radius`? (expected one of"),
            "{help}"
        );
        let far = unknown_field_help("unknown field `zzz`, expected one of `name`, `start`");
        assert_eq!(far, "expected one of `name`, `start`");
        let variant = unknown_field_help(
            "unknown variant `cylindre`, expected `box`, `sphere` or `cylinder`",
        );
        assert!(variant.starts_with("did you mean `cylinder`?"), "{variant}");
    }
}
