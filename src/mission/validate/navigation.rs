//! An agent's navigation: the map, or MF-BUG2 with its sensors, goals and settings; its camera.

use super::*;

impl Validator<'_> {
    /// `navigation` and `[agents.bug2]`.
    pub(super) fn navigation(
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
}
