//! `[world]`: bounds, resolution, obstacles and regions, their shapes and names.

use super::*;

impl Validator<'_> {
    pub(super) fn world(&mut self, raw: &RawMission) -> Option<World> {
        let w = raw.world.get_ref();
        let table = raw.world.span();
        let raw_bounds = self.required(&w.bounds, table.clone(), "bounds");
        let (raw_min, raw_max) = match raw_bounds {
            Some(b) => {
                let inner = b.get_ref();
                (
                    self.required(&inner.min, b.span(), "min"),
                    self.required(&inner.max, b.span(), "max"),
                )
            }
            None => (None, None),
        };
        let bmin = raw_min.and_then(|m| self.finite3(m, "bounds.min"));
        let bmax = raw_max.and_then(|m| self.finite3(m, "bounds.max"));
        let bounds = match (bmin, bmax, raw_bounds) {
            (Some(min), Some(max), Some(raw_bounds)) => {
                let b = Aabb::new(min, max);
                if b.is_proper() {
                    Some(b)
                } else {
                    self.error(
                        Kind::EmptyBounds,
                        raw_bounds.span(),
                        "the world bounds enclose no volume",
                        "every component of bounds.min must be below the same component of bounds.max",
                    );
                    None
                }
            }
            _ => None,
        };
        let raw_resolution = self.required(&w.resolution, table, "resolution");
        let resolution = raw_resolution.and_then(|r| self.positive(r, "resolution", "metres"));
        if let (Some(b), Some(r), Some(raw_resolution)) = (bounds, resolution, raw_resolution) {
            let longest = b.extents().max();
            let depth = (longest / r).log2().ceil().max(0.0) as u32;
            if r > b.extents().min() {
                self.error(
                    Kind::InvalidValue,
                    raw_resolution.span(),
                    format!("resolution {r} m is coarser than the world's smallest extent"),
                    "choose a resolution below the smallest side of the bounds",
                );
            } else if depth > MAX_OCTREE_DEPTH {
                self.error(
                    Kind::InvalidValue,
                    raw_resolution.span(),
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

    pub(super) fn unique_name(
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
    pub(super) fn shape(&mut self, raw: &RawShape, allowed: &[&str]) -> Option<Shape> {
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
}
