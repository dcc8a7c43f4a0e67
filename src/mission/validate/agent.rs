//! `[[agents]]`: names, starts, safety radii, actions, `at_end`, and everything else an agent has.

use super::*;

impl Validator<'_> {
    pub(super) fn agents(
        &mut self,
        raw: &[Spanned<RawAgent>],
        world: Option<&World>,
        base: &Path,
        read_file: &mut dyn FnMut(&Path) -> io::Result<String>,
    ) -> Option<Vec<Agent>> {
        if raw.is_empty() {
            self.out.push(
                Diagnostic::error(Kind::MissingField, self.source, 0..0, NO_AGENTS)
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

    pub(super) fn agent(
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
        let crazyflie = a.crazyflie.as_ref().and_then(|c| {
            let c = c.get_ref();
            let uri = c.uri.get_ref().trim();
            let schemes = ["radio://", "usb://"];
            let well_formed = schemes
                .iter()
                .any(|s| uri.strip_prefix(s).is_some_and(|rest| !rest.is_empty()));
            if !well_formed {
                self.error(
                    Kind::InvalidValue,
                    c.uri.span(),
                    format!("`{uri}` is not a Crazyflie address"),
                    "write it as Crazyflie's tools do, e.g. \"radio://0/80/2M/E7E7E7E701\" or \"usb://0\"",
                );
                return None;
            }
            let kind = c.kind.as_ref().map_or("cf21", |k| k.get_ref().as_str());
            if kind.is_empty() || !kind.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_') {
                self.error(
                    Kind::InvalidValue,
                    c.kind.as_ref().map_or(c.uri.span(), Spanned::span),
                    format!("`{kind}` is not a Crazyswarm2 robot type name"),
                    "use letters, digits and underscores, e.g. \"cf21\"",
                );
                return None;
            }
            Some(crate::mission::CrazyflieLink {
                uri: uri.to_string(),
                kind: kind.to_string(),
            })
        });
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
            crazyflie,
        })
    }
}
