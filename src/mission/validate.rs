//! From the raw file to a [`Mission`]: every check, every problem reported with its span.

use std::collections::HashMap;
use std::io;
use std::ops::Range;
use std::path::Path;

use nalgebra::Vector3;
use toml::Spanned;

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

/// Unknown keys reported before the parse gives up on the rest of the file.
const MAX_UNKNOWN_KEYS: usize = 64;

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
    // An unknown key must not hide the file's other problems: each one is reported, blanked out of
    // the text (offsets and lines unchanged) and the rest parsed again.
    let mut unknown = Vec::new();
    let mut text = source.text.to_string();
    let parsed: Option<RawMission> = loop {
        match toml::from_str(&text) {
            Ok(raw) => break Some(raw),
            Err(e) => {
                let key = e
                    .span()
                    .filter(|_| e.message().starts_with("unknown field"));
                let ranges = key
                    .filter(|_| unknown.len() < MAX_UNKNOWN_KEYS)
                    .and_then(|key| spans::entry_ranges(&text, &key));
                unknown.push(toml_error(source, &e));
                match ranges.map(|r| spans::blanked(&text, &r)) {
                    Some(rest) if rest != text => text = rest,
                    _ => break None,
                }
            }
        }
    };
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
    diagnostics.sort_by_key(|d| (d.file.name != source.name, d.span.start));
    let ok = !diagnostics.iter().any(Diagnostic::is_error);
    Checked {
        mission: if ok { mission } else { None },
        diagnostics,
    }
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
    let first_line = message.lines().next().unwrap_or("invalid TOML").to_string();
    Diagnostic::error(kind, source, span, first_line.clone())
        .with_label(first_line)
        .with_help(help)
}

/// serde lists the accepted names after "expected"; pass them on.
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
        Some(Mission {
            name,
            description: raw.description.clone(),
            world: world?,
            agents: agents?,
            planner,
        })
    }

    fn world(&mut self, raw: &RawMission) -> Option<World> {
        let w = raw.world.get_ref();
        let bmin = self.finite3(&w.bounds.get_ref().min, "bounds.min");
        let bmax = self.finite3(&w.bounds.get_ref().max, "bounds.max");
        let bounds = match (bmin, bmax) {
            (Some(min), Some(max)) => {
                let b = Aabb::new(min, max);
                if b.is_proper() {
                    Some(b)
                } else {
                    self.error(
                        Kind::EmptyBounds,
                        w.bounds.span(),
                        "the world bounds enclose no volume",
                        "every component of bounds.min must be below the same component of bounds.max",
                    );
                    None
                }
            }
            _ => None,
        };
        let resolution = self.positive(&w.resolution, "resolution", "metres");
        if let (Some(b), Some(r)) = (bounds, resolution) {
            let longest = b.extents().max();
            let depth = (longest / r).log2().ceil().max(0.0) as u32;
            if r > b.extents().min() {
                self.error(
                    Kind::InvalidValue,
                    w.resolution.span(),
                    format!("resolution {r} m is coarser than the world's smallest extent"),
                    "choose a resolution below the smallest side of the bounds",
                );
            } else if depth > MAX_OCTREE_DEPTH {
                self.error(
                    Kind::InvalidValue,
                    w.resolution.span(),
                    format!("resolution {r} m needs an octree {depth} levels deep (at most {MAX_OCTREE_DEPTH})"),
                    format!("use a resolution of at least {:.3e} m", longest / f64::from(1u32 << MAX_OCTREE_DEPTH)),
                );
            }
        }

        let mut names: HashMap<String, Range<usize>> = HashMap::new();
        let mut obstacles = Vec::new();
        for o in &w.obstacles {
            let obstacle = o.get_ref();
            self.unique_name(&mut names, &obstacle.name, "world object");
            if obstacle.props.is_some() {
                let span = obstacle.props.as_ref().map_or(o.span(), Spanned::span);
                self.error(
                    Kind::UnknownField,
                    span,
                    "obstacles carry no propositions",
                    "move `props` to a region, or make this a region",
                );
            }
            if let Some(shape) = self.shape(obstacle, &["box", "sphere", "cylinder"]) {
                if let Some(b) = bounds
                    && !b.intersects(&shape.aabb())
                {
                    self.error(
                        Kind::OutsideBounds,
                        o.span(),
                        format!(
                            "obstacle `{}` lies entirely outside the world bounds",
                            obstacle.name.get_ref()
                        ),
                        "move it inside the bounds or remove it",
                    );
                }
                obstacles.push(Obstacle {
                    name: obstacle.name.get_ref().clone(),
                    shape,
                });
            }
        }

        let mut regions = Vec::new();
        for r in &w.regions {
            let region = r.get_ref();
            self.unique_name(&mut names, &region.name, "world object");
            let mut props = vec![region.name.get_ref().clone()];
            if let Some(extra) = &region.props {
                for p in extra.get_ref() {
                    if !ltl::syntax::is_plain_identifier(p.get_ref()) {
                        self.error(
                            Kind::InvalidValue,
                            p.span(),
                            format!("`{}` is not a valid proposition name", p.get_ref()),
                            "propositions match [a-z_][a-zA-Z0-9_.]*",
                        );
                    } else if !props.contains(p.get_ref()) {
                        props.push(p.get_ref().clone());
                    }
                }
            }
            let Some(shape) = self.shape(region, &["box", "sphere"]) else {
                continue;
            };
            if let Some(b) = bounds {
                let aabb = shape.aabb();
                if !b.intersects(&aabb) {
                    self.error(
                        Kind::OutsideBounds,
                        r.span(),
                        format!(
                            "region `{}` lies entirely outside the world bounds",
                            region.name.get_ref()
                        ),
                        "move it inside the bounds",
                    );
                } else if !b.contains_aabb(&aabb) {
                    self.out.push(
                        Diagnostic::error(
                            Kind::OutsideBounds,
                            self.source,
                            r.span(),
                            format!(
                                "region `{}` extends outside the world bounds",
                                region.name.get_ref()
                            ),
                        )
                        .with_label("only the part inside the bounds can be reached")
                        .with_help("shrink or move the region")
                        .warning(),
                    );
                }
            }
            if let Some(o) = obstacles.iter().find(|o| o.shape.contains_shape(&shape)) {
                self.error(
                    Kind::RegionInsideObstacle,
                    region.name.span(),
                    format!(
                        "region `{}` lies entirely inside obstacle `{}`",
                        region.name.get_ref(),
                        o.name
                    ),
                    "no agent can ever be in it: move the region or the obstacle",
                );
            }
            regions.push(Region {
                name: region.name.get_ref().clone(),
                shape,
                props,
            });
        }
        let corridors = self.corridors(w, bounds, &mut names, &mut obstacles);
        let building = self.building(w, bounds, &mut names, &mut obstacles);
        Some(World {
            bounds: bounds?,
            resolution: resolution?,
            obstacles,
            regions,
            corridors,
            building,
        })
    }

    /// `[[world.corridors]]`, with the walls of those kestrel builds added to `obstacles`.
    fn corridors(
        &mut self,
        w: &RawWorld,
        bounds: Option<Aabb>,
        names: &mut HashMap<String, Range<usize>>,
        obstacles: &mut Vec<Obstacle>,
    ) -> Vec<Corridor> {
        let mut out = Vec::new();
        for c in &w.corridors {
            let raw = c.get_ref();
            self.unique_name(names, &raw.name, "world object");
            let name = raw.name.get_ref().clone();
            let entry = self.finite3(&raw.entry, "entry");
            let exit = self.finite3(&raw.exit, "exit");
            let width = self.positive(&raw.width, "width", "metres");
            let height = self.positive(&raw.height, "height", "metres");
            let floor = match &raw.floor {
                Some(f) if !f.get_ref().is_finite() => {
                    self.error(
                        Kind::InvalidValue,
                        f.span(),
                        "floor must be a finite height",
                        "give it in metres",
                    );
                    None
                }
                Some(f) => Some(*f.get_ref()),
                None => bounds.map(|b| b.min.z),
            };
            let walls = raw.walls.as_ref().is_none_or(|w| *w.get_ref());
            let (Some(entry), Some(exit), Some(width), Some(height), Some(floor)) =
                (entry, exit, width, height, floor)
            else {
                continue;
            };
            let corridor = Corridor {
                name: name.clone(),
                entry,
                exit,
                width,
                height,
                floor,
                walls,
            };
            let mut ok = true;
            if (entry.z - exit.z).abs() > 1e-9 {
                self.error(
                    Kind::InvalidValue,
                    raw.exit.span(),
                    format!(
                        "corridor `{name}` climbs: its entry is at z = {} and its exit at z = {}",
                        entry.z, exit.z
                    ),
                    "corridors are level: give entry and exit the same height (the flight height)",
                );
                ok = false;
            } else if corridor.length() < 2.0 * width {
                self.error(
                    Kind::InvalidValue,
                    raw.exit.span(),
                    format!(
                        "corridor `{name}` is {:.2} m long, shorter than twice its width",
                        corridor.length()
                    ),
                    "move entry and exit apart along the corridor's axis",
                );
                ok = false;
            }
            let h = entry.z - floor;
            if ok && !(h > 0.0 && h < height) {
                self.error(
                    Kind::InvalidValue,
                    raw.entry.span(),
                    format!("corridor `{name}`'s axis is {h:.2} m above its floor, outside the walls' 0 to {height} m"),
                    "the axis is the flight height: put entry and exit between the floor and the wall tops",
                );
                ok = false;
            }
            if ok && walls && !corridor.is_axis_aligned() {
                let span = raw.walls.as_ref().map_or(c.span(), Spanned::span);
                self.error(
                    Kind::InvalidValue,
                    span,
                    format!("kestrel builds walls along x or y only, and corridor `{name}` runs at {:.1}°", corridor.heading().to_degrees()),
                    "align the corridor with x or y, or set walls = false and write its walls as box obstacles",
                );
                ok = false;
            }
            if let Some(b) = bounds {
                for (p, span) in [(entry, raw.entry.span()), (exit, raw.exit.span())] {
                    if !b.contains_point(&p) {
                        self.error(
                            Kind::OutsideBounds,
                            span,
                            format!("corridor `{name}` ends outside the world bounds"),
                            "move it inside [world.bounds]",
                        );
                        ok = false;
                    }
                }
            }
            if !ok {
                continue;
            }
            for (side, shape) in ["left", "right"].into_iter().zip(corridor.wall_shapes()) {
                obstacles.push(Obstacle {
                    name: format!("{name}_wall_{side}"),
                    shape,
                });
            }
            out.push(corridor);
        }
        out
    }

    /// `[[world.floors]]`, `[[world.passages]]` and `[[world.cues]]`, with the floors' slabs
    /// (passages cut out) added to `obstacles` as `<floor>_slab_<k>`.
    fn building(
        &mut self,
        w: &RawWorld,
        bounds: Option<Aabb>,
        names: &mut HashMap<String, Range<usize>>,
        obstacles: &mut Vec<Obstacle>,
    ) -> Building {
        let mut building = Building::default();
        let mut ok = true;
        let mut last_level: Option<f64> = None;
        for f in &w.floors {
            let raw = f.get_ref();
            self.unique_name(names, &raw.name, "world object");
            let level = *raw.level.get_ref();
            let thickness = match &raw.thickness {
                Some(t) => self.positive(t, "thickness", "metres"),
                None => Some(DEFAULT_SLAB_THICKNESS),
            };
            if !level.is_finite() || bounds.is_some_and(|b| level < b.min.z || level >= b.max.z) {
                self.error(
                    Kind::OutsideBounds,
                    raw.level.span(),
                    format!(
                        "floor `{}` is at level {level}, outside the world's height",
                        raw.name.get_ref()
                    ),
                    "give the height of the floor's surface, between bounds.min.z and bounds.max.z",
                );
                ok = false;
            } else if last_level.is_some_and(|l| level <= l) {
                self.error(
                    Kind::InvalidValue,
                    raw.level.span(),
                    format!(
                        "floor `{}` is not above the floor listed before it",
                        raw.name.get_ref()
                    ),
                    "list the floors from the lowest up",
                );
                ok = false;
            }
            last_level = Some(level);
            building.floors.push(Floor {
                name: raw.name.get_ref().clone(),
                level,
                thickness: thickness.unwrap_or(DEFAULT_SLAB_THICKNESS),
            });
        }
        for p in &w.passages {
            let raw = p.get_ref();
            self.unique_name(names, &raw.name, "world object");
            let name = raw.name.get_ref();
            let [x, y] = *raw.center.get_ref();
            let radius = self.positive(&raw.radius, "radius", "metres");
            if !(x.is_finite() && y.is_finite()) {
                self.error(
                    Kind::InvalidValue,
                    raw.center.span(),
                    "center must be finite numbers",
                    "give [x, y] in metres",
                );
                ok = false;
            } else if let (Some(b), Some(r)) = (bounds, radius)
                && (x - r < b.min.x || x + r > b.max.x || y - r < b.min.y || y + r > b.max.y)
            {
                self.error(
                    Kind::OutsideBounds,
                    raw.center.span(),
                    format!("passage `{name}` reaches outside the world's footprint"),
                    "move it inside [world.bounds] by at least its radius",
                );
                ok = false;
            }
            let mut floors = Vec::new();
            for f in raw.floors.get_ref() {
                match building.floor_index(f.get_ref()) {
                    Some(i) if !floors.contains(&i) => floors.push(i),
                    Some(_) => {}
                    None => {
                        let known: Vec<&str> =
                            building.floors.iter().map(|f| f.name.as_str()).collect();
                        self.error(
                            Kind::UnknownName,
                            f.span(),
                            format!("passage `{name}` names unknown floor `{}`", f.get_ref()),
                            suggestion(f.get_ref(), &known),
                        );
                        ok = false;
                    }
                }
            }
            if floors.len() < 2 && raw.floors.get_ref().len() < 2 {
                self.error(
                    Kind::InvalidValue,
                    raw.floors.span(),
                    format!("passage `{name}` connects fewer than two floors"),
                    "list the floors it connects, for example floors = [\"ground\", \"first\"]",
                );
                ok = false;
            }
            floors.sort_unstable();
            building.passages.push(Passage {
                name: name.clone(),
                center: nalgebra::Vector2::new(x, y),
                radius: radius.unwrap_or(0.0),
                floors,
            });
        }
        for c in &w.cues {
            let raw = c.get_ref();
            self.unique_name(names, &raw.name, "world object");
            let position = self.finite3(&raw.position, "position");
            let radius = self.positive(&raw.radius, "radius", "metres");
            if let (Some(p), Some(b)) = (position, bounds)
                && !b.contains_point(&p)
            {
                self.error(
                    Kind::OutsideBounds,
                    raw.position.span(),
                    format!("cue `{}` lies outside the world bounds", raw.name.get_ref()),
                    "move it inside [world.bounds]",
                );
            }
            if !ltl::syntax::is_plain_identifier(raw.name.get_ref()) {
                self.error(
                    Kind::InvalidValue,
                    raw.name.span(),
                    format!("`{}` is not a valid proposition name", raw.name.get_ref()),
                    "a cue is its agent's proposition: names match [a-z_][a-zA-Z0-9_.]*",
                );
            }
            building.cues.push(Cue {
                name: raw.name.get_ref().clone(),
                position: position.unwrap_or_else(Vector3::zeros),
                radius: radius.unwrap_or(0.0),
            });
        }
        if let (Some(b), true) = (bounds, ok) {
            let mut counts = vec![0usize; building.floors.len()];
            for (floor, shape) in building.slabs(&b) {
                counts[floor] += 1;
                obstacles.push(Obstacle {
                    name: format!("{}_slab_{}", building.floors[floor].name, counts[floor]),
                    shape,
                });
            }
        }
        building
    }

    fn unique_name(
        &mut self,
        seen: &mut HashMap<String, Range<usize>>,
        name: &Spanned<String>,
        what: &str,
    ) {
        if !valid_entity_name(name.get_ref()) {
            self.error(
                Kind::InvalidValue,
                name.span(),
                format!("invalid {what} name `{}`", name.get_ref()),
                NAME_HELP,
            );
            return;
        }
        if let Some(first) = seen.get(name.get_ref()) {
            let message = format!("duplicate {what} name `{}`", name.get_ref());
            self.out.push(
                Diagnostic::error(
                    Kind::DuplicateName,
                    self.source,
                    name.span(),
                    message.clone(),
                )
                .with_label(message)
                .with_related(first.clone(), "first defined here")
                .with_help("give each one a distinct name"),
            );
        } else {
            seen.insert(name.get_ref().clone(), name.span());
        }
    }

    /// The geometric fields of an obstacle or region, checked against its `shape`.
    fn shape(&mut self, raw: &RawShape, allowed: &[&str]) -> Option<Shape> {
        let kind = raw.shape.get_ref().as_str();
        if !allowed.contains(&kind) {
            self.error(
                Kind::UnknownName,
                raw.shape.span(),
                format!("unknown shape `{kind}`"),
                format!("expected one of {}", quoted_list(allowed)),
            );
            return None;
        }
        let fields: [(&str, Option<Range<usize>>); 5] = [
            ("min", raw.min.as_ref().map(Spanned::span)),
            ("max", raw.max.as_ref().map(Spanned::span)),
            ("center", raw.center.as_ref().map(Spanned::span)),
            ("radius", raw.radius.as_ref().map(Spanned::span)),
            ("height", raw.height.as_ref().map(Spanned::span)),
        ];
        let needed: &[&str] = match kind {
            "box" => &["min", "max"],
            "sphere" => &["center", "radius"],
            _ => &["center", "radius", "height"],
        };
        let mut complete = true;
        for (field, span) in &fields {
            match (needed.contains(field), span) {
                (true, None) => {
                    self.error(
                        Kind::MissingField,
                        raw.shape.span(),
                        format!("a {kind} needs `{field}`"),
                        format!("a {kind} is given by {}", quoted_list(needed)),
                    );
                    complete = false;
                }
                (false, Some(span)) => {
                    self.error(
                        Kind::UnknownField,
                        span.clone(),
                        format!("`{field}` does not apply to a {kind}"),
                        format!("a {kind} is given by {}", quoted_list(needed)),
                    );
                }
                _ => {}
            }
        }
        if !complete {
            return None;
        }
        match kind {
            "box" => {
                let (min_raw, max_raw) = (raw.min.as_ref()?, raw.max.as_ref()?);
                let (min, max) = (self.finite3(min_raw, "min")?, self.finite3(max_raw, "max")?);
                if !Aabb::new(min, max).is_proper() {
                    self.error(
                        Kind::InvalidValue,
                        max_raw.span(),
                        "a box needs max > min on every axis",
                        "swap or correct the corners",
                    );
                    return None;
                }
                Some(Shape::Box { min, max })
            }
            "sphere" => {
                let center = self.finite3(raw.center.as_ref()?, "center")?;
                let radius = self.positive(raw.radius.as_ref()?, "radius", "metres")?;
                Some(Shape::Sphere { center, radius })
            }
            _ => {
                let center = self.finite3(raw.center.as_ref()?, "center")?;
                let radius = self.positive(raw.radius.as_ref()?, "radius", "metres");
                let height = self.positive(raw.height.as_ref()?, "height", "metres");
                Some(Shape::Cylinder {
                    center,
                    radius: radius?,
                    height: height?,
                })
            }
        }
    }

    fn agents(
        &mut self,
        raw: &[Spanned<RawAgent>],
        world: Option<&World>,
        base: &Path,
        read_file: &mut dyn FnMut(&Path) -> io::Result<String>,
    ) -> Option<Vec<Agent>> {
        if raw.is_empty() {
            self.out.push(
                Diagnostic::error(
                    Kind::MissingField,
                    self.source,
                    0..0,
                    "the mission has no agents",
                )
                .with_label("no [[agents]] table")
                .with_help("add at least one [[agents]] table")
                .warning(),
            );
        }
        let mut names = HashMap::new();
        let mut agents = Vec::new();
        let mut placed: Vec<(String, Vector3<f64>, f64, Range<usize>)> = Vec::new();
        let mut ok = true;
        for (index, a) in raw.iter().enumerate() {
            match self.agent(a.get_ref(), index, &mut names, world, base, read_file) {
                Some(agent) => {
                    for (other, start, radius, span) in &placed {
                        let gap = (agent.start - start).norm();
                        if gap < agent.safety_radius + radius {
                            let message = format!(
                                "`{}` starts {gap:.3} m from `{other}`, closer than their safety radii allow ({:.3} m)",
                                agent.name,
                                agent.safety_radius + radius
                            );
                            self.out.push(
                                Diagnostic::error(
                                    Kind::AgentsTooClose,
                                    self.source,
                                    a.get_ref().start.span(),
                                    message.clone(),
                                )
                                .with_label(message)
                                .with_related(span.clone(), format!("`{other}` starts here"))
                                .with_help("move the starts apart"),
                            );
                        }
                    }
                    placed.push((
                        agent.name.clone(),
                        agent.start,
                        agent.safety_radius,
                        a.get_ref().start.span(),
                    ));
                    agents.push(agent);
                }
                None => ok = false,
            }
        }
        ok.then_some(agents)
    }

    fn agent(
        &mut self,
        a: &RawAgent,
        index: usize,
        names: &mut HashMap<String, Range<usize>>,
        world: Option<&World>,
        base: &Path,
        read_file: &mut dyn FnMut(&Path) -> io::Result<String>,
    ) -> Option<Agent> {
        self.unique_name(names, &a.name, "agent");
        let name = a.name.get_ref().clone();
        let start = self.finite3(&a.start, "start");
        let yaw = match &a.yaw {
            Some(y) if !y.get_ref().is_finite() => {
                self.error(
                    Kind::InvalidValue,
                    y.span(),
                    "yaw must be a finite angle in radians",
                    "for example yaw = 1.5708",
                );
                None
            }
            Some(y) => Some(*y.get_ref()),
            None => Some(0.0),
        };
        let safety_radius = match &a.safety_radius {
            Some(r) if !(r.get_ref().is_finite() && *r.get_ref() >= 0.0) => {
                self.error(
                    Kind::InvalidValue,
                    r.span(),
                    format!(
                        "safety_radius must be zero or positive, got {}",
                        r.get_ref()
                    ),
                    "give it in metres",
                );
                None
            }
            Some(r) => Some(*r.get_ref()),
            None => Some(0.0),
        };
        if let (Some(world), Some(p), Some(radius)) = (world, start, safety_radius) {
            if !world.bounds.contains_point(&p) {
                self.error(
                    Kind::StartOutsideBounds,
                    a.start.span(),
                    format!("agent `{name}` starts outside the world bounds"),
                    "move the start inside [world.bounds]",
                );
            } else if let Some(o) = world
                .obstacles
                .iter()
                .find(|o| o.shape.signed_distance(&p) < radius)
            {
                let depth = o.shape.signed_distance(&p);
                let message = if depth <= 0.0 {
                    format!("agent `{name}` starts inside obstacle `{}`", o.name)
                } else {
                    format!(
                        "agent `{name}` starts {depth:.3} m from obstacle `{}`, within its safety radius {radius} m",
                        o.name
                    )
                };
                self.error(
                    Kind::StartInObstacle,
                    a.start.span(),
                    message,
                    "move the start into free space",
                );
            }
        }
        let (vehicle_preset, vehicle) = self.vehicle(&a.vehicle)?;

        let mut action_names: HashMap<String, Range<usize>> = HashMap::new();
        let mut actions = Vec::new();
        for act in &a.actions {
            let act = act.get_ref();
            self.unique_name(&mut action_names, &act.name, "action");
            if let Some(w) = world
                && w.region(act.name.get_ref()).is_some()
            {
                self.error(
                    Kind::DuplicateName,
                    act.name.span(),
                    format!("action `{}` has the name of a region", act.name.get_ref()),
                    "the task could not tell them apart: rename the action",
                );
            }
            if act.regions.get_ref().is_empty() {
                self.error(
                    Kind::InvalidValue,
                    act.regions.span(),
                    "an action needs at least one region",
                    "list the regions where the action may be performed",
                );
            }
            if let Some(w) = world {
                for r in act.regions.get_ref() {
                    if w.region(r.get_ref()).is_none() {
                        let names: Vec<&str> = w.regions.iter().map(|r| r.name.as_str()).collect();
                        self.error(
                            Kind::UnknownRegion,
                            r.span(),
                            format!(
                                "action `{}` names unknown region `{}`",
                                act.name.get_ref(),
                                r.get_ref()
                            ),
                            suggestion(r.get_ref(), &names),
                        );
                    }
                }
            }
            let duration = self.positive(&act.duration, "duration", "seconds");
            actions.push(Action {
                name: act.name.get_ref().clone(),
                regions: act
                    .regions
                    .get_ref()
                    .iter()
                    .map(|r| r.get_ref().clone())
                    .collect(),
                duration: duration.unwrap_or(0.0),
            });
        }
        let navigation = self.navigation(a, index, world);
        let task = match &navigation {
            Some(Navigation::MfBug2(t)) => {
                if let Some(span) = a
                    .task
                    .as_ref()
                    .map(Spanned::span)
                    .or(a.task_file.as_ref().map(Spanned::span))
                {
                    self.error(
                        Kind::InvalidValue,
                        span,
                        format!("agent `{name}` navigates by MF-BUG2, whose task is its cue"),
                        "remove the task: an mf_bug2 agent searches for [agents.bug2] cue (or reaches its goal)",
                    );
                }
                let cue = t
                    .cue
                    .and_then(|c| world.and_then(|w| w.building.cues.get(c)));
                let text = format!("F {}", cue.map_or("goal", |c| c.name.as_str()));
                ltl::parse(&text).ok().map(|p| Task {
                    text,
                    formula: p.formula,
                    file: None,
                })
            }
            Some(Navigation::Map) => self.task(a, world, &actions, base, read_file),
            None => None,
        };
        let camera = match &a.camera {
            Some(c) => {
                for (key, problem) in c.get_ref().validate() {
                    let path = ["agents", &index.to_string(), "camera", key];
                    let span = spans::value_span(&self.source.text, &path).unwrap_or(c.span());
                    self.error(
                        Kind::InvalidValue,
                        span,
                        format!("camera.{key} {problem}"),
                        "see [agents.camera] in docs/mission-format.md for the defaults",
                    );
                }
                c.get_ref().clone()
            }
            None => CameraSettings::default(),
        };
        let at_end = match a.at_end.as_ref().map(|s| (s.get_ref().as_str(), s.span())) {
            None | Some(("home", _)) => Some(AtEnd::Home),
            Some(("stay", _)) => Some(AtEnd::Stay),
            Some((other, span)) => {
                self.error(
                    Kind::UnknownName,
                    span,
                    format!("unknown at_end `{other}`"),
                    format!(
                        "{} (choose \"home\" or \"stay\")",
                        suggestion(other, &["home", "stay"])
                    ),
                );
                None
            }
        };
        Some(Agent {
            name,
            start: start?,
            yaw: yaw?,
            vehicle_preset,
            vehicle,
            task: task?,
            actions,
            safety_radius: safety_radius?,
            camera,
            navigation: navigation?,
            at_end: at_end?,
        })
    }

    /// `navigation` and `[agents.bug2]`.
    fn navigation(
        &mut self,
        a: &RawAgent,
        index: usize,
        world: Option<&World>,
    ) -> Option<Navigation> {
        let name = a.name.get_ref();
        let kind = a
            .navigation
            .as_ref()
            .map_or("map", |n| n.get_ref().as_str());
        match kind {
            "map" => {
                if let Some(b) = &a.bug2 {
                    self.error(
                        Kind::InvalidValue,
                        b.span(),
                        format!("agent `{name}` has [agents.bug2] but navigates by the map"),
                        "add navigation = \"mf_bug2\", or remove the table",
                    );
                }
                return Some(Navigation::Map);
            }
            "mf_bug2" => {}
            other => {
                let span = a.navigation.as_ref().map_or(0..0, Spanned::span);
                self.error(
                    Kind::UnknownName,
                    span,
                    format!("unknown navigation `{other}`"),
                    format!(
                        "{} (choose \"map\" or \"mf_bug2\")",
                        suggestion(other, &["map", "mf_bug2"])
                    ),
                );
                return None;
            }
        }
        let Some(raw) = &a.bug2 else {
            let span = a.navigation.as_ref().map_or(0..0, Spanned::span);
            self.error(
                Kind::MissingField,
                span,
                format!("agent `{name}` navigates by MF-BUG2 but has no [agents.bug2]"),
                "add [agents.bug2] with at least its goal estimate, goal = [x, y]",
            );
            return None;
        };
        let b = raw.get_ref();
        let world = world?;
        let building = &world.building;
        if building.floors.is_empty() {
            self.error(
                Kind::MissingField,
                raw.span(),
                format!(
                    "agent `{name}` navigates by MF-BUG2, and the world has no [[world.floors]]"
                ),
                "describe the building's floors (the ground floor at least) and its passages",
            );
            return None;
        }
        let mut ok = true;
        let inside = |p: &[f64; 2]| {
            p.iter().all(|x| x.is_finite())
                && (world.bounds.min.x..=world.bounds.max.x).contains(&p[0])
                && (world.bounds.min.y..=world.bounds.max.y).contains(&p[1])
        };
        let mut goals: Vec<Option<nalgebra::Vector2<f64>>> = vec![None; building.floors.len()];
        if let Some(g) = &b.goal {
            if inside(g.get_ref()) {
                goals.fill(Some(nalgebra::Vector2::from(*g.get_ref())));
            } else {
                self.error(
                    Kind::OutsideBounds,
                    g.span(),
                    "the goal estimate lies outside the world's footprint",
                    "give [x, y] inside [world.bounds]",
                );
                ok = false;
            }
        }
        if let Some(per_floor) = &b.goals {
            for (floor, g) in per_floor.get_ref() {
                match building.floor_index(floor) {
                    None => {
                        let known: Vec<&str> =
                            building.floors.iter().map(|f| f.name.as_str()).collect();
                        self.error(
                            Kind::UnknownName,
                            g.span(),
                            format!("goals names unknown floor `{floor}`"),
                            suggestion(floor, &known),
                        );
                        ok = false;
                    }
                    Some(_) if !inside(g.get_ref()) => {
                        self.error(Kind::OutsideBounds, g.span(), format!("the goal estimate of floor `{floor}` lies outside the world's footprint"), "give [x, y] inside [world.bounds]");
                        ok = false;
                    }
                    Some(i) => goals[i] = Some(nalgebra::Vector2::from(*g.get_ref())),
                }
            }
        }
        if ok && let Some(missing) = goals.iter().position(Option::is_none) {
            self.error(
                Kind::MissingField,
                raw.span(),
                format!("agent `{name}` has no goal estimate for floor `{}`", building.floors[missing].name),
                "give goal = [x, y] for every floor, or one per floor in goals = { floor = [x, y], … }",
            );
            ok = false;
        }
        let direction = match b
            .direction
            .as_ref()
            .map(|d| (d.get_ref().as_str(), d.span()))
        {
            None | Some(("up", _)) => Direction::Up,
            Some(("down", _)) => Direction::Down,
            Some((other, span)) => {
                self.error(
                    Kind::UnknownName,
                    span,
                    format!("unknown search direction `{other}`"),
                    "choose \"up\" or \"down\"",
                );
                ok = false;
                Direction::Up
            }
        };
        let cue = match &b.cue {
            None => None,
            Some(c) => match building.cues.iter().position(|k| &k.name == c.get_ref()) {
                Some(i) => Some(i),
                None => {
                    let known: Vec<&str> = building.cues.iter().map(|k| k.name.as_str()).collect();
                    self.error(
                        Kind::UnknownName,
                        c.span(),
                        format!("agent `{name}` searches for unknown cue `{}`", c.get_ref()),
                        suggestion(c.get_ref(), &known),
                    );
                    ok = false;
                    None
                }
            },
        };
        let altitude = match &b.altitude {
            Some(h) => self.positive(h, "altitude", "metres"),
            None => Some(1.0),
        };
        if let Some(h) = altitude {
            for (i, f) in building.floors.iter().enumerate() {
                let ceiling = building
                    .floors
                    .get(i + 1)
                    .map_or(world.bounds.max.z, |n| n.level - n.thickness);
                if f.level + h > ceiling - 0.2 {
                    let span = b.altitude.as_ref().map_or(raw.span(), Spanned::span);
                    self.error(
                        Kind::InvalidValue,
                        span,
                        format!("flying {h} m above floor `{}` leaves less than 0.2 m below its ceiling at {ceiling} m", f.name),
                        "lower the altitude, or raise the floor above",
                    );
                    ok = false;
                    break;
                }
            }
        }
        let table = |this: &mut Self,
                     key: &str,
                     problems: Vec<crate::settings::SettingsProblem>,
                     whole: Range<usize>| {
            for (k, problem) in problems {
                let path = ["agents", &index.to_string(), "bug2", key, k];
                let span = spans::value_span(&this.source.text, &path).unwrap_or(whole.clone());
                this.error(
                    Kind::InvalidValue,
                    span,
                    format!("bug2.{key}.{k} {problem}"),
                    format!("see [agents.bug2.{key}] in docs/mission-format.md for the defaults"),
                );
            }
        };
        let laser = b.laser.as_ref().map_or_else(Default::default, |l| {
            table(self, "laser", l.get_ref().validate(), l.span());
            l.get_ref().clone()
        });
        let cue_sensor = b.cue_sensor.as_ref().map_or_else(Default::default, |l| {
            table(self, "cue_sensor", l.get_ref().validate(), l.span());
            l.get_ref().clone()
        });
        let position = b.position.as_ref().map_or_else(Default::default, |l| {
            table(self, "position", l.get_ref().validate(), l.span());
            l.get_ref().clone()
        });
        if !ok {
            return None;
        }
        Some(Navigation::MfBug2(Box::new(Bug2Task {
            goals: goals.into_iter().flatten().collect(),
            direction,
            cue,
            altitude: altitude?,
            laser,
            cue_sensor,
            position,
        })))
    }

    fn vehicle(&mut self, v: &Spanned<RawVehicle>) -> Option<(Option<String>, QuadrotorParams)> {
        let unknown_preset = |this: &mut Self, name: &str, span: Range<usize>| {
            this.error(
                Kind::UnknownName,
                span,
                format!("unknown vehicle preset `{name}`"),
                suggestion(name, &QuadrotorParams::PRESETS),
            );
        };
        match v.get_ref() {
            RawVehicle::Preset(name) => match QuadrotorParams::preset(name) {
                Some(p) => Some((Some(name.clone()), p)),
                None => {
                    unknown_preset(self, name, v.span());
                    None
                }
            },
            RawVehicle::Explicit(e) => {
                let (preset, mut params) = match &e.preset {
                    Some(name) => match QuadrotorParams::preset(name.get_ref()) {
                        Some(p) => (Some(name.get_ref().clone()), p),
                        None => {
                            unknown_preset(self, name.get_ref(), name.span());
                            return None;
                        }
                    },
                    None => {
                        let required = [
                            ("mass", e.mass.is_some()),
                            ("inertia", e.inertia.is_some()),
                            ("arm_length", e.arm_length.is_some()),
                            ("thrust_coefficient", e.thrust_coefficient.is_some()),
                            ("drag_coefficient", e.drag_coefficient.is_some()),
                            ("rotor_speed", e.rotor_speed.is_some()),
                        ];
                        let missing: Vec<&str> = required
                            .iter()
                            .filter(|(_, p)| !p)
                            .map(|(n, _)| *n)
                            .collect();
                        if !missing.is_empty() {
                            self.error(Kind::MissingField, v.span(), format!("vehicle parameters missing: {}", missing.join(", ")), "give them all, or start from a preset with `preset = \"hummingbird\"`");
                            return None;
                        }
                        (None, QuadrotorParams::hummingbird())
                    }
                };
                let mut spans: HashMap<&str, Range<usize>> = HashMap::new();
                if let Some(m) = &e.mass {
                    params.mass = *m.get_ref();
                    spans.insert("mass", m.span());
                }
                if let Some(j) = &e.inertia {
                    params.inertia = Vector3::from(*j.get_ref());
                    spans.insert("inertia", j.span());
                }
                if let Some(l) = &e.arm_length {
                    params.arm_length = *l.get_ref();
                    spans.insert("arm_length", l.span());
                }
                if let Some(k) = &e.thrust_coefficient {
                    params.thrust_coefficient = *k.get_ref();
                    spans.insert("thrust_coefficient", k.span());
                }
                if let Some(k) = &e.drag_coefficient {
                    params.drag_coefficient = *k.get_ref();
                    spans.insert("drag_coefficient", k.span());
                }
                if let Some(r) = &e.rotor_speed {
                    params.rotor_speed_min = r.get_ref()[0];
                    params.rotor_speed_max = r.get_ref()[1];
                    spans.insert("rotor_speed", r.span());
                }
                if let Some(t) = &e.motor_time_constant {
                    params.motor_time_constant = Some(*t.get_ref());
                    spans.insert("motor_time_constant", t.span());
                }
                let problems = params.problems();
                for (field, problem) in &problems {
                    // Thrust below weight involves several fields: point at whichever the user set.
                    let span = spans
                        .get(field)
                        .or_else(|| {
                            ["rotor_speed", "mass", "thrust_coefficient"]
                                .iter()
                                .find_map(|f| spans.get(f))
                        })
                        .cloned()
                        .unwrap_or_else(|| v.span());
                    self.error(
                        Kind::NonPhysicalVehicle,
                        span,
                        problem.clone(),
                        "correct the vehicle parameters (SI units, rotor speeds in rpm)",
                    );
                }
                problems.is_empty().then_some((preset, params))
            }
        }
    }

    fn task(
        &mut self,
        a: &RawAgent,
        world: Option<&World>,
        actions: &[Action],
        base: &Path,
        read_file: &mut dyn FnMut(&Path) -> io::Result<String>,
    ) -> Option<Task> {
        let name = a.name.get_ref();
        // Where the formula text lives, and how to map an offset in it back to a file position.
        let (text, source, to_file, file): (String, SourceFile, Box<dyn Fn(usize) -> usize>, _) =
            match (&a.task, &a.task_file) {
                (Some(t), None) => {
                    let token = t.span();
                    let full = self.source.text.clone();
                    (
                        t.get_ref().clone(),
                        self.source.clone(),
                        Box::new(move |off| spans::string_offset(&full, token.clone(), off)),
                        None,
                    )
                }
                (None, Some(f)) => {
                    let path = base.join(f.get_ref());
                    match read_file(&path) {
                        Ok(content) => {
                            let formula_text = blank_comments(&content);
                            let spec = SourceFile::new(path.display().to_string(), content);
                            (formula_text, spec, Box::new(|off| off), Some(path))
                        }
                        Err(e) => {
                            self.error(
                                Kind::TaskFile,
                                f.span(),
                                format!("cannot read task_file `{}`: {e}", f.get_ref()),
                                "the path is relative to the mission file's folder",
                            );
                            return None;
                        }
                    }
                }
                (Some(t), Some(f)) => {
                    let message = "give either `task` or `task_file`, not both";
                    self.out.push(
                        Diagnostic::error(Kind::TaskMissing, self.source, f.span(), message)
                            .with_label(message)
                            .with_related(t.span(), "inline task here")
                            .with_help("remove one of them"),
                    );
                    return None;
                }
                (None, None) => {
                    self.error(
                        Kind::TaskMissing,
                        a.name.span(),
                        format!("agent `{name}` has no task"),
                        "add `task = 'F goal'` or `task_file = \"specs/goal.ltl\"`",
                    );
                    return None;
                }
            };
        let parsed = match ltl::parse(&text) {
            Ok(p) => p,
            Err(e) => {
                let span =
                    to_file(e.span.start)..to_file(e.span.end).max(to_file(e.span.start) + 1);
                self.out.push(
                    Diagnostic::error(
                        Kind::TaskSyntax,
                        &source,
                        span,
                        format!("task of `{name}`: {}", e.message),
                    )
                    .with_label(e.message.clone())
                    .with_help(e.hint),
                );
                return None;
            }
        };
        let mut known: Vec<&str> = world.map(|w| w.propositions()).unwrap_or_default();
        known.extend(actions.iter().map(|a| a.name.as_str()));
        let mut ok = true;
        if world.is_some() {
            for (atom, span) in &parsed.atoms {
                if !known.contains(&atom.as_str()) {
                    ok = false;
                    let file_span = to_file(span.start)..to_file(span.end);
                    let message = format!("task of `{name}` uses unknown proposition `{atom}`");
                    self.out.push(
                        Diagnostic::error(Kind::UnknownProposition, &source, file_span, message)
                            .with_label("not a region, region proposition or action of this agent")
                            .with_help(suggestion(atom, &known)),
                    );
                }
            }
        }
        if !ok {
            return None;
        }
        let whole = to_file(0)..to_file(text.trim_end().len()).max(to_file(0) + 1);
        if let Some(w) = world {
            // The regions this agent's plan reads (scenario::agent_regions): its octree tags each
            // leaf with a set of at most MAX_REGIONS of them; the world itself may have any number.
            let read = w
                .regions_read(
                    &parsed.formula.atoms(),
                    actions
                        .iter()
                        .flat_map(|a| a.regions.iter().map(String::as_str)),
                )
                .len();
            if read > MAX_REGIONS {
                self.out.push(
                    Diagnostic::error(
                        Kind::InvalidValue,
                        &source,
                        whole,
                        format!(
                            "the task of `{name}` reads {read} regions; one agent's plan reads at \
                             most {MAX_REGIONS}"
                        ),
                    )
                    .with_label("the regions of its propositions and its actions count")
                    .with_help(
                        "split the task between agents, or give the regions one visits alike a \
                         shared proposition with `props`",
                    ),
                );
                return None;
            }
        }
        match ltl::translate(&parsed.formula, ltl::TranslateOptions::default()) {
            Ok(automaton) if automaton.is_empty() => {
                self.out.push(
                    Diagnostic::error(
                        Kind::UnsatisfiableTask,
                        &source,
                        whole,
                        format!("the task of `{name}` is unsatisfiable"),
                    )
                    .with_label("no behaviour at all satisfies this formula")
                    .with_help("look for contradictory conjuncts, such as `G a & F !a`"),
                );
                return None;
            }
            Ok(_) => {}
            Err(e) => {
                self.out.push(
                    Diagnostic::error(
                        Kind::TaskSyntax,
                        &source,
                        whole,
                        format!("the task of `{name}` cannot be translated: {e}"),
                    )
                    .with_help("simplify the task"),
                );
                return None;
            }
        }
        Some(Task {
            text,
            formula: parsed.formula,
            file,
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
