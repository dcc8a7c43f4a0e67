//! A segment's geometry and motion: the BiTRRT path to the next goal (kept out of the regions it
//! does not cross and of where the others rest), cached by what it is planned from, and DMOC along it.

use super::*;
use crate::path::bitrrt::BitrrtSettings;

/// BiTRRT paths tried per segment before DMOC gives way to the minimum-jerk polyline.
pub(super) const PATH_ATTEMPTS: u32 = 3;

/// BiTRRT iterations a search kept out of the others' resting places or of the regions gets before
/// the next, less constrained search is tried, a fifth of the default budget. One that has not
/// joined its trees by then is, in practice, one its keep-outs disconnect: the successful searches
/// measured took at most 5 413 iterations in the 64-agent halls and 607 424 in the rooms of
/// MovingAI's room-32-32-4 (64 agents), while a disconnected one ran the whole budget (5·10⁶
/// iterations, up to 6 s of a planning turn every other agent waits for: 55 of the 75 s of
/// low-level planning in hall 64, draw 2).
pub(super) const KEPT_OUT_ITERATIONS: u64 = 1_000_000;

/// What a segment's BiTRRT paths and DMOC motions are planned from: the goal (its index and
/// position), the hover point, the segment (its seed) and where the others will rest. Equal
/// inputs plan equal paths, so a waiting agent replans only when one of these changed, not
/// whenever anyone published anything.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PathInputs {
    pub(super) goal: usize,
    pub(super) position: Vector3<f64>,
    pub(super) hold: Vector3<f64>,
    pub(super) segment: u32,
    pub(super) resting: Vec<(Shape, f64)>,
}

/// The paths planned from `inputs`: the first BiTRRT path, and once DMOC has been tried, the path
/// flown and its DMOC motion.
pub(super) struct CachedPath {
    pub(super) inputs: PathInputs,
    pub(super) first: KeptOutPath,
    pub(super) resolved: Option<FlownPath>,
}

/// A path to a goal and the shapes it was kept out of.
pub(super) type KeptOutPath = (Vec<Vector3<f64>>, Vec<(Shape, f64)>);

/// The path flown to a goal and its DMOC motion (`None`: the minimum-jerk fallback).
pub(super) type FlownPath = (Vec<Vector3<f64>>, Option<Arc<NodeMotion>>);

impl MapNavigator<'_> {
    /// The first BiTRRT path to `s`'s goal, planned once per [`PathInputs`].
    pub(super) fn first_path(
        &mut self,
        s: &Scheduled,
        others: &Others,
        events: &mut Vec<Event>,
    ) -> Result<KeptOutPath, Failure> {
        let inputs = PathInputs {
            goal: self.next,
            position: s.goal.position,
            hold: self.hold,
            segment: self.segment,
            resting: self.resting_kept_out(others),
        };
        if let Some(c) = &self.path_cache
            && c.inputs == inputs
        {
            return Ok(c.first.clone());
        }
        let first = self.path_to(&s.goal, &inputs.resting, 0, events)?;
        self.path_cache = Some(CachedPath {
            inputs,
            first: first.clone(),
            resolved: None,
        });
        Ok(first)
    }

    /// Every other agent with where it will rest: the end of what it published.
    pub(super) fn others_resting<'o>(
        &self,
        others: &'o Others,
    ) -> impl Iterator<Item = (&'o Occupancy, Vector3<f64>)> {
        let me = self.index;
        others
            .published()
            .filter(move |o| o.agent != me)
            .filter_map(|o| o.samples.last().map(|(_, p)| (o, *p)))
    }

    /// Where the other agents will rest (the end of what they published), kept clear by a path so
    /// that it goes around a hovering agent instead of waiting for it forever; one already nearer
    /// than that to the hover point (agents side by side) only as near as it is.
    pub(super) fn resting_kept_out(&self, others: &Others) -> Vec<(Shape, f64)> {
        let from = self.hold;
        let margin = self.settings.separation_margin_m;
        self.others_resting(others)
            .map(|(o, center)| {
                let given = (center - from).norm() - margin - 1e-6;
                let radius = (o.radius + self.agent.safety_radius).min(given).max(0.0);
                (Shape::Sphere { center, radius }, margin)
            })
            .collect()
    }

    /// The path flown to `s`'s goal and its DMOC motion (`None`: the minimum-jerk fallback): from
    /// the cache while its [`PathInputs`] hold, otherwise planned (up to [`PATH_ATTEMPTS`] BiTRRT
    /// paths, the first one first, until DMOC makes one feasible).
    pub(super) fn path_and_motion(
        &mut self,
        s: &Scheduled,
        others: &Others,
        events: &mut Vec<Event>,
    ) -> Result<FlownPath, Failure> {
        let first = self.first_path(s, others, events)?;
        if let Some((path, dmoc)) = self.path_cache.as_ref().and_then(|c| c.resolved.clone()) {
            return Ok((path, dmoc));
        }
        // When DMOC cannot make a path feasible (it grazes the edge of free space, where the corridor
        // has no room), another BiTRRT path, from another seed, usually can be.
        let mut attempt = 0;
        let mut next = Some(first);
        let (path, dmoc) = loop {
            let (p, keep_out) = match next.take() {
                Some(first) => first,
                None => {
                    let resting = self.resting_kept_out(others);
                    self.path_to(&s.goal, &resting, attempt, events)?
                }
            };
            // A hover in place (an action at the goal just reached) needs no trajectory.
            let length: f64 = p.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            let last = attempt + 1 == PATH_ATTEMPTS;
            let dmoc = if length > 1e-3 {
                self.dmoc(&p, keep_out, last, events)
            } else {
                None
            };
            if dmoc.is_some() || length <= 1e-3 || last {
                break (p, dmoc);
            }
            attempt += 1;
        };
        if let Some(c) = &mut self.path_cache {
            c.resolved = Some((path.clone(), dmoc.clone()));
        }
        Ok((path, dmoc))
    }

    pub(super) fn timing_limits(&self) -> TimingLimits {
        TimingLimits {
            max_speed: self.mission.planner.dmoc.cruise_speed,
            max_acceleration: self.settings.max_acceleration,
        }
    }

    /// The executive's DMOC settings for one segment.
    pub(super) fn segment_settings(&self) -> segment::SegmentSettings {
        let d = &self.mission.planner.dmoc;
        d.segment_settings(
            d.objective,
            d.group_transcription(d.transcription),
            d.segment_kkt_tolerance,
        )
    }

    /// DMOC for the segment along `path` in the free space of the BiTRRT search that found it (keeping
    /// out of `keep_out`); the solve is recorded. `None` when it fails: a warning on the `last` path
    /// tried, before it an info line in the recording (and another path is planned).
    pub(super) fn dmoc(
        &mut self,
        path: &[Vector3<f64>],
        keep_out: Vec<(Shape, f64)>,
        last: bool,
        events: &mut Vec<Event>,
    ) -> Option<Arc<NodeMotion>> {
        let settings = self.segment_settings();
        let limits = self.timing_limits();
        let space = Space::new(
            &self.mission.world,
            &self.plan.tree,
            self.agent.safety_radius,
        )
        .with_keep_out(keep_out);
        let started = (self.clock)();
        let outcome = leg::motion(
            path,
            &space,
            &MotionSettings {
                vehicle: &self.agent.vehicle,
                limits: &limits,
                segment: &settings,
                corridors: &self.mission.world.corridors,
            },
        );
        // Part of the low-level planning time, which the planning turn measures as a whole.
        self.tally.dmoc_s += (self.clock)() - started;
        self.tally.dmoc_solves += 1;
        let entity = format!("dmoc/{:03}", self.segment + 1);
        let iterations = match &outcome {
            SegmentOutcome::Solved(s) => &s.sqp.iterations,
            SegmentOutcome::Failed { iterations, .. } => iterations,
        };
        events.push(Event::Convergence {
            entity: format!("{entity}/kkt"),
            kkt: iterations.iter().map(|it| it.kkt_residual).collect(),
        });
        let result = format!("{entity}/result");
        match outcome {
            SegmentOutcome::Solved(s) => {
                events.push(Event::Log {
                    entity: result,
                    level: None,
                    text: format!(
                        "segment {}: DMOC solved in {} SQP iterations: {} nodes over {:.2} s, \
                         energy {:.3}, violation {:.1e}, KKT {:.1e}, free space ≥ {:.3} m",
                        self.segment + 1,
                        s.sqp.iterations.len(),
                        s.motion.positions.len(),
                        s.motion.duration(),
                        s.sqp.objective,
                        s.sqp.constraint_violation,
                        s.sqp.kkt_residual,
                        s.min_free_radius_m
                    ),
                });
                Some(Arc::new(s.motion.clone()))
            }
            SegmentOutcome::Failed { failure, .. } if !last => {
                events.push(Event::Log {
                    entity: result,
                    level: Some(Level::Info),
                    text: format!(
                        "segment {}: DMOC failed ({failure}); planning another path",
                        self.segment + 1
                    ),
                });
                None
            }
            SegmentOutcome::Failed { failure, .. } => {
                let text = format!(
                    "segment {}: DMOC failed ({failure}) on {PATH_ATTEMPTS} paths; flying the \
                     minimum-jerk path instead",
                    self.segment + 1
                );
                events.push(Event::Log {
                    entity: result,
                    level: Some(Level::Warn),
                    text: text.clone(),
                });
                self.warn(events, text);
                None
            }
        }
    }

    /// The regions a segment to `goal` keeps out of: all but those at its ends (crossing one would
    /// add letters the plan does not have).
    pub(super) fn regions_kept_out(&self, goal: &Goal) -> Vec<(Shape, f64)> {
        let world = &self.mission.world;
        let (here, _) = label_at(world, &self.hold);
        world
            .regions
            .iter()
            .enumerate()
            .filter(|(i, _)| !here.contains(i) && !goal.regions.contains(i))
            .map(|(_, r)| (r.shape, self.settings.keep_out_margin_m))
            .collect()
    }

    /// The geometric path from the hover point to `goal`: BiTRRT, keeping out of every region that is
    /// at neither end (crossing one would add letters the plan does not have).
    /// Also returns the shapes the path was kept out of. `attempt` > 0 plans from another seed.
    pub(super) fn path_to(
        &mut self,
        goal: &Goal,
        resting: &[(Shape, f64)],
        attempt: u32,
        events: &mut Vec<Event>,
    ) -> Result<KeptOutPath, Failure> {
        let from = self.hold;
        if (goal.position - from).norm() < 1e-3 {
            return Ok((vec![from, goal.position], Vec::new()));
        }
        let world = &self.mission.world;
        let regions = self.regions_kept_out(goal);
        let seed = derive_seed(
            self.mission.planner.seed,
            &self.agent.name,
            &if attempt == 0 {
                format!("bitrrt-{}-{}", self.next, self.segment)
            } else {
                format!("bitrrt-{}-{}-{attempt}", self.next, self.segment)
            },
        );
        let settings = &self.mission.planner.bitrrt;
        let kept_out = BitrrtSettings {
            max_iterations: settings.max_iterations.min(KEPT_OUT_ITERATIONS),
            ..settings.clone()
        };
        // Closed regions are kept out of by every attempt.
        let closed = self.closed_kept_out();
        let attempts = [
            [&regions[..], resting, &closed].concat(),
            [&regions[..], &closed].concat(),
            closed.clone(),
        ];
        let mut outcome = BitrrtOutcome::InvalidEndpoint {
            which: Endpoint::Start,
        };
        let mut used = Vec::new();
        for (k, keep_out) in attempts.into_iter().enumerate() {
            let space = Space::new(world, &self.plan.tree, self.agent.safety_radius)
                .with_keep_out(keep_out.clone());
            // The last search, kept out of nothing, gets the whole budget.
            let budget = if k < 2 { &kept_out } else { settings };
            outcome = bitrrt::plan(&space, from, goal.position, budget, seed, &|| false);
            if let BitrrtOutcome::Found(_) = outcome {
                used = keep_out;
                if k == 2 && !regions.is_empty() {
                    self.warn(
                        events,
                        format!(
                            "segment {}: no path outside the other regions; flying through them",
                            self.segment + 1
                        ),
                    );
                }
                break;
            }
        }
        match outcome {
            BitrrtOutcome::Found(path) => {
                // Through a corridor, the path runs along its axis: the camera flies that stretch.
                let space = Space::new(world, &self.plan.tree, self.agent.safety_radius)
                    .with_keep_out(used.clone());
                let smoothed =
                    splice_corridors(&path.smoothed, &world.corridor_chains(), &|a, b| {
                        space.valid_edge(a, b)
                    });
                events.push(Event::Bitrrt {
                    entity: format!("bitrrt/{:03}", self.segment + 1),
                    path,
                });
                Ok((smoothed, used))
            }
            BitrrtOutcome::NoPath { iterations, reason } => Err(Failure::NoPath {
                goal: self.next,
                iterations,
                reason,
            }),
            BitrrtOutcome::InvalidEndpoint { which } => Err(Failure::InvalidEndpoint {
                goal: self.next,
                which,
            }),
        }
    }
}
