//! `[[world.corridors]]` and `[world.building]`: corridors with their walls and joins, floors,
//! passages and cues.

use super::*;

impl Validator<'_> {
    /// `[[world.corridors]]`, with the walls of those kestrel builds added to `obstacles`.
    pub(super) fn corridors(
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
    pub(super) fn building(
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
}
