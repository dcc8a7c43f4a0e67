//! BiTRRT (Devaurs, Siméon and Cortés, "Enhancing the transition-based RRT to deal with complex cost
//! spaces", ICRA 2013): two trees grown alternately from the start and the goal, each extension steered
//! by `range`, filtered by the transition test of T-RRT on a state-cost map (with the adaptive
//! temperature) and by frontier/refinement control, and joined by a greedy connection. The parameters
//! and their defaults follow OMPL's `ompl::geometric::BiTRRT`; where this differs from OMPL, it is
//! for speed in narrow, costly passages, measured on the wall benchmark (`kestrel bench bitrrt`):
//! - the transition test accepts a climb with probability exp(−Δc/T), as the T-RRT papers do, where
//!   OMPL accepts it when exp(−Δc/T) > 0.5 (kept as `transition_rule = "threshold"`);
//! - each tree has its own temperature and cost range;
//! - the other tree tries a greedy connection after every extension, at any distance;
//! - a run that takes long restarts with fresh trees, with doubling budgets.
//!
//! Validity: states and edges against the configuration-space octree (edges by walking the leaves they
//! cross, so no obstacle cell can be jumped over), then the exact obstacle shapes; the final path is
//! checked densely against the exact shapes. Post-processing shortcuts the path only where that keeps
//! it valid and does not raise its cost, then smooths it the same way and resamples waypoints.

pub mod settings;
mod smoothing;
mod space;
mod tree;

pub use settings::{BitrrtSettings, TransitionRule};
pub use smoothing::{resample, smooth};
use space::LENGTH_WEIGHT;
pub use space::Space;
pub use tree::Tree;

use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::world::World;

/// Floor of the transition test's temperature (cost units): low enough to refuse any climb, high
/// enough to warm back within a few hundred rejections instead of underflowing to a frozen zero.
const MIN_TEMPERATURE: f64 = 1e-6;

/// A found path.
#[derive(Debug, Clone)]
pub struct BitrrtPath {
    /// As the trees joined.
    pub raw: Vec<Vector3<f64>>,
    /// Shortcut and smoothed.
    pub smoothed: Vec<Vector3<f64>>,
    /// The smoothed path resampled at most `range` apart, ready for trajectory optimization.
    pub waypoints: Vec<Vector3<f64>>,
    pub start_tree: Tree,
    pub goal_tree: Tree,
    pub iterations: u64,
}

/// What a query ended with.
#[derive(Debug, Clone)]
pub enum BitrrtOutcome {
    Found(Box<BitrrtPath>),
    /// The budget ran out.
    NoPath {
        iterations: u64,
        reason: NoPathReason,
    },
    /// Start or goal is not in free space.
    InvalidEndpoint {
        which: Endpoint,
    },
}

/// Which budget of a query ran out.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum NoPathReason {
    #[error("no path found within {limit_s} s")]
    TimeLimit { limit_s: f64 },
    #[error("no path found within {max_iterations} iterations")]
    IterationLimit { max_iterations: u64 },
}

/// An end of a query.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endpoint {
    Start,
    Goal,
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Start => "start",
            Self::Goal => "goal",
        })
    }
}

struct Search<'a, 'b> {
    space: &'a Space<'b>,
    with_cost: bool,
    range: f64,
    frontier_threshold: f64,
    frontier_ratio: f64,
    temp_factor: f64,
    rule: TransitionRule,
    frontier: u64,
    refinement: u64,
    /// Draws the Metropolis acceptances (a stream separate from the samples').
    rng: ChaCha8Rng,
}

impl Search<'_, '_> {
    /// T-RRT's transition test (Jaillet, Cortés, Siméon 2010) on the motion cost, the cost increase
    /// plus a small length term; `tree`'s temperature cools after an accepted climb, scaled by its cost
    /// range, and warms after a rejected one.
    fn transition(&mut self, tree: &mut Tree, c_from: f64, c_to: f64, dist: f64) -> bool {
        if !self.with_cost {
            return true;
        }
        let d_cost = (c_to - c_from).max(0.0) + LENGTH_WEIGHT * dist;
        if d_cost < 1e-4 {
            return true;
        }
        let p = (-d_cost / tree.temperature).exp();
        let accepted = match self.rule {
            TransitionRule::Metropolis => self.rng.random::<f64>() < p,
            TransitionRule::Threshold => p > 0.5,
        };
        if accepted {
            // The range the tree has once the new state joins it: on a first climb out of a flat
            // region the old range is tiny, and dividing by it froze the tree for good.
            let range = tree.worst_cost.max(c_to) - tree.best_cost.min(c_to);
            if range.abs() > 1e-4 {
                tree.temperature =
                    (tree.temperature / (d_cost / (0.1 * range)).exp()).max(MIN_TEMPERATURE);
            }
            true
        } else {
            tree.temperature *= self.temp_factor;
            false
        }
    }

    /// Frontier/refinement control: long extensions explore; short ones refine, but only up to a ratio.
    fn expansion_control(&mut self, dist: f64) -> bool {
        if dist > self.frontier_threshold {
            self.frontier += 1;
            return true;
        }
        if self.refinement as f64 / self.frontier.max(1) as f64 > self.frontier_ratio {
            return false;
        }
        self.refinement += 1;
        true
    }

    /// One extension of `tree` towards `target`; the new state's index if added.
    fn extend(&mut self, tree: &mut Tree, target: &Vector3<f64>, control: bool) -> Option<usize> {
        let near = tree.nearest(target);
        self.extend_from(tree, near, target, control)
    }

    /// One extension of `tree` from its state `near` towards `target`.
    fn extend_from(
        &mut self,
        tree: &mut Tree,
        near: usize,
        target: &Vector3<f64>,
        control: bool,
    ) -> Option<usize> {
        let from = tree.states[near];
        let d = target - from;
        let dist = d.norm();
        if dist < 1e-12 {
            return None;
        }
        let step = dist.min(self.range);
        let new = from + d * (step / dist);
        if !self.space.valid_state(&new) || !self.space.valid_edge(&from, &new) {
            return None;
        }
        let c_new = self.space.cost(&new, self.with_cost);
        if control && !self.expansion_control(step) {
            return None;
        }
        if !self.transition(tree, tree.costs[near], c_new, step) {
            return None;
        }
        Some(tree.add(new, c_new, Some(near)))
    }

    /// Greedy connection of `tree` from its state `near` towards `target`, each step from the last
    /// (as OMPL's); the index of the state reaching it, if it does.
    fn connect(
        &mut self,
        tree: &mut Tree,
        mut near: usize,
        target: &Vector3<f64>,
    ) -> Option<usize> {
        loop {
            near = self.extend_from(tree, near, target, false)?;
            if (tree.states[near] - target).norm() < 1e-9 {
                return Some(near);
            }
        }
    }
}

/// Plans a path from `start` to `goal` in `space`; `seed` fixes every random choice, `out_of_time`
/// is polled every 64 iterations (the caller's clock; pure callers pass `|| false`).
pub fn plan(
    space: &Space,
    start: Vector3<f64>,
    goal: Vector3<f64>,
    settings: &BitrrtSettings,
    seed: u64,
    out_of_time: &dyn Fn() -> bool,
) -> BitrrtOutcome {
    if !space.valid_state(&start) {
        return BitrrtOutcome::InvalidEndpoint {
            which: Endpoint::Start,
        };
    }
    if !space.valid_state(&goal) {
        return BitrrtOutcome::InvalidEndpoint {
            which: Endpoint::Goal,
        };
    }
    let with_cost = settings.clearance_cost;
    let range = steering_range(settings, space.world);
    // Direct connection first: the straight segment, when valid, is the best path there is.
    if space.valid_edge(&start, &goal) && !with_cost {
        let trees = [start, goal].map(|p| Tree::new(p, 0.0, settings.init_temperature));
        return finish(
            space,
            vec![start, goal],
            trees,
            0,
            range,
            with_cost,
            settings.smoothing,
        );
    }
    // Restarts: BiTRRT's run times are heavy-tailed (a tree that cooled far from the passage can take
    // ten times the median to find it), and a fresh pair of trees, from a stream of its own, is the
    // remedy (Wedge and Branicky, "On heavy-tailed runtimes and restarts in rapidly-exploring random
    // trees", 2008). Each attempt gets twice the iterations of the last, so the search stays complete.
    let mut done = 0u64;
    let mut budget = match settings.restart_iterations {
        0 => u64::MAX,
        n => n,
    };
    for attempt in 0u64.. {
        let budget_now = budget.min(settings.max_iterations - done);
        match attempt_once(
            space,
            start,
            goal,
            settings,
            (seed, attempt),
            budget_now,
            out_of_time,
        ) {
            Attempt::Joined {
                path,
                trees,
                iterations,
            } => {
                return finish(
                    space,
                    path,
                    *trees,
                    done + iterations,
                    range,
                    with_cost,
                    settings.smoothing,
                );
            }
            Attempt::OutOfTime { iterations } => {
                return BitrrtOutcome::NoPath {
                    iterations: done + iterations,
                    reason: NoPathReason::TimeLimit {
                        limit_s: settings.time_limit_s,
                    },
                };
            }
            Attempt::Spent => {}
        }
        done += budget_now;
        if done >= settings.max_iterations {
            break;
        }
        budget = budget.saturating_mul(2);
    }
    BitrrtOutcome::NoPath {
        iterations: done,
        reason: NoPathReason::IterationLimit {
            max_iterations: settings.max_iterations,
        },
    }
}

/// The steering step: `range`, or 3.5 % of the world's diagonal (OMPL's default), m.
pub fn steering_range(settings: &BitrrtSettings, world: &World) -> f64 {
    settings
        .range
        .unwrap_or(0.035 * world.bounds.extents().norm())
}

/// How one attempt (one pair of trees) ended.
enum Attempt {
    Joined {
        path: Vec<Vector3<f64>>,
        trees: Box<[Tree; 2]>,
        iterations: u64,
    },
    /// Its iteration budget is spent.
    Spent,
    OutOfTime {
        iterations: u64,
    },
}

/// Grows one pair of trees for at most `budget` iterations; samples and Metropolis draws come from
/// two ChaCha streams of `seed`, numbered by the attempt.
fn attempt_once(
    space: &Space,
    start: Vector3<f64>,
    goal: Vector3<f64>,
    settings: &BitrrtSettings,
    (seed, attempt): (u64, u64),
    budget: u64,
    out_of_time: &dyn Fn() -> bool,
) -> Attempt {
    let bounds = space.world.bounds;
    let with_cost = settings.clearance_cost;
    let diagonal = bounds.extents().norm();
    let stream = |k: u64| {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        r.set_stream(2 * attempt + k);
        r
    };
    let mut rng = stream(0);
    let (c_start, c_goal) = (space.cost(&start, with_cost), space.cost(&goal, with_cost));
    let mut search = Search {
        space,
        with_cost,
        range: steering_range(settings, space.world),
        frontier_threshold: settings.frontier_threshold.unwrap_or(0.01 * diagonal),
        frontier_ratio: settings.frontier_node_ratio,
        temp_factor: settings.temp_change_factor.exp(),
        rule: settings.transition_rule,
        frontier: 0,
        refinement: 0,
        rng: stream(1),
    };
    let mut trees = [
        Tree::new(start, c_start, settings.init_temperature),
        Tree::new(goal, c_goal, settings.init_temperature),
    ];
    let mut a = 0usize;
    for iteration in 1..=budget {
        if iteration % 64 == 0 && out_of_time() {
            return Attempt::OutOfTime {
                iterations: iteration,
            };
        }
        let sample = Vector3::new(
            rng.random_range(bounds.min.x..bounds.max.x),
            rng.random_range(bounds.min.y..bounds.max.y),
            rng.random_range(bounds.min.z..bounds.max.z),
        );
        let (first, second) = if a == 0 {
            let (x, y) = trees.split_at_mut(1);
            (&mut x[0], &mut y[0])
        } else {
            let (x, y) = trees.split_at_mut(1);
            (&mut y[0], &mut x[0])
        };
        // After every extension the other tree makes a greedy connection towards the new state, as
        // in RRT-Connect, each step under its own transition test. (OMPL only tries when the trees
        // are within a tenth of the diagonal; on the wall that left trees on both sides of the window
        // waiting for a close pair, and the tail of the run times three times longer.)
        if let Some(i) = search.extend(first, &sample, true) {
            let target = first.states[i];
            let near = second.nearest(&target);
            if let Some(j) = search.connect(second, near, &target) {
                let (from_a, from_b) = (first.branch(i), second.branch(j));
                let (mut path, tail) = if a == 0 {
                    (from_a, from_b)
                } else {
                    (from_b, from_a)
                };
                path.extend(tail.into_iter().rev().skip(1));
                return Attempt::Joined {
                    path,
                    trees: Box::new(trees),
                    iterations: iteration,
                };
            }
        }
        a = 1 - a;
    }
    Attempt::Spent
}

fn finish(
    space: &Space,
    raw: Vec<Vector3<f64>>,
    trees: [Tree; 2],
    iterations: u64,
    range: f64,
    with_cost: bool,
    smoothing: bool,
) -> BitrrtOutcome {
    let smoothed = if smoothing {
        smooth(space, &raw, with_cost)
    } else {
        raw.clone()
    };
    let waypoints = resample(&smoothed, range);
    let [start_tree, goal_tree] = trees;
    BitrrtOutcome::Found(Box::new(BitrrtPath {
        raw,
        smoothed,
        waypoints,
        start_tree,
        goal_tree,
        iterations,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Aabb, Shape};
    use crate::world::Obstacle;
    use crate::world::octree::Octree;

    fn wall_world() -> World {
        let wall = |min: [f64; 3], max: [f64; 3]| Obstacle {
            name: "w".into(),
            shape: Shape::Box {
                min: Vector3::from(min),
                max: Vector3::from(max),
            },
        };
        World {
            bounds: Aabb::new(Vector3::zeros(), Vector3::repeat(10.0)),
            resolution: 0.1,
            obstacles: vec![
                wall([4.8, 0.0, 0.0], [5.2, 10.0, 7.5]),
                wall([4.8, 0.0, 8.5], [5.2, 10.0, 10.0]),
                wall([4.8, 0.0, 7.5], [5.2, 7.5, 8.5]),
                wall([4.8, 8.5, 7.5], [5.2, 10.0, 8.5]),
            ],
            regions: Vec::new(),
            corridors: Vec::new(),
            building: Default::default(),
        }
    }

    #[test]
    fn keep_out_shapes_are_avoided_by_states_edges_and_smoothing() {
        // An open room with a sphere in the straight line between start and goal.
        let world = World::open(Aabb::new(Vector3::zeros(), Vector3::repeat(4.0)), 0.1);
        let tree = Octree::build(&world, 0.0);
        let sphere = Shape::Sphere {
            center: Vector3::new(2.0, 2.0, 2.0),
            radius: 0.6,
        };
        let (start, goal) = (Vector3::new(0.5, 2.0, 2.0), Vector3::new(3.5, 2.0, 2.0));
        for seed in 0..10 {
            let space = Space::new(&world, &tree, 0.0).with_keep_out(vec![(sphere, 0.05)]);
            let BitrrtOutcome::Found(path) = plan(
                &space,
                start,
                goal,
                &BitrrtSettings::default(),
                seed,
                &|| false,
            ) else {
                panic!("a path around the sphere exists");
            };
            for p in resample(&path.smoothed, 0.005) {
                assert!(
                    sphere.signed_distance(&p) > 0.05 - 1e-9,
                    "seed {seed}: {p:?}"
                );
            }
        }
        // Without the keep-out the smoothed path is the straight line through it.
        let space = Space::new(&world, &tree, 0.0);
        let BitrrtOutcome::Found(path) =
            plan(&space, start, goal, &BitrrtSettings::default(), 1, &|| {
                false
            })
        else {
            panic!("solved");
        };
        assert!(
            resample(&path.smoothed, 0.01)
                .iter()
                .any(|p| sphere.contains_point(p))
        );
        // A start inside a keep-out shape is an invalid endpoint, not a path.
        let space = Space::new(&world, &tree, 0.0).with_keep_out(vec![(sphere, 0.0)]);
        assert!(matches!(
            plan(
                &space,
                Vector3::new(2.0, 2.0, 2.0),
                goal,
                &BitrrtSettings::default(),
                1,
                &|| false
            ),
            BitrrtOutcome::InvalidEndpoint {
                which: Endpoint::Start
            }
        ));
    }

    #[test]
    fn finds_the_window_deterministically_and_never_collides() {
        let world = wall_world();
        let tree = Octree::build(&world, 0.0);
        let space = Space::new(&world, &tree, 0.0);
        // With and without the cost, both transition rules, and restarts every 200 iterations (far
        // below what the wall takes, so the doubling budgets are what finds the window).
        let variants = [
            (true, TransitionRule::Metropolis, 10_000),
            (true, TransitionRule::Threshold, 10_000),
            (true, TransitionRule::Metropolis, 200),
            (false, TransitionRule::Metropolis, 10_000),
        ];
        for (clearance_cost, transition_rule, restart_iterations) in variants {
            let settings = BitrrtSettings {
                clearance_cost,
                transition_rule,
                restart_iterations,
                ..BitrrtSettings::default()
            };
            let run = |seed| {
                plan(
                    &space,
                    Vector3::new(1.0, 2.0, 2.0),
                    Vector3::new(9.0, 2.0, 2.0),
                    &settings,
                    seed,
                    &|| false,
                )
            };
            let (BitrrtOutcome::Found(a), BitrrtOutcome::Found(b)) = (run(3), run(3)) else {
                panic!("solved");
            };
            assert_eq!(a.smoothed, b.smoothed, "deterministic for a seed");
            if restart_iterations == 200 {
                assert!(a.iterations > 200, "{} iterations", a.iterations);
            }
            for p in [&a.raw, &a.smoothed, &a.waypoints] {
                assert!(
                    space.min_clearance(p, 0.01) >= 0.0,
                    "collision-free against the exact shapes"
                );
            }
            // Through the window: some point of the path is inside it.
            assert!(a.smoothed.windows(2).any(|w| {
                (0..=20).any(|i| {
                    let p = w[0] + (w[1] - w[0]) * (i as f64 / 20.0);
                    (4.8..=5.2).contains(&p.x) && p.y > 7.5 && p.z > 7.5
                })
            }));
        }
    }

    #[test]
    fn blocked_endpoints_and_budgets_are_outcomes() {
        let world = wall_world();
        let tree = Octree::build(&world, 0.0);
        let space = Space::new(&world, &tree, 0.0);
        let s = BitrrtSettings::default();
        assert!(matches!(
            plan(
                &space,
                Vector3::new(5.0, 2.0, 2.0),
                Vector3::new(9.0, 2.0, 2.0),
                &s,
                0,
                &|| false
            ),
            BitrrtOutcome::InvalidEndpoint {
                which: Endpoint::Start
            }
        ));
        let tight = BitrrtSettings {
            max_iterations: 5,
            ..BitrrtSettings::default()
        };
        assert!(matches!(
            plan(
                &space,
                Vector3::new(1.0, 2.0, 2.0),
                Vector3::new(9.0, 2.0, 2.0),
                &tight,
                0,
                &|| false
            ),
            BitrrtOutcome::NoPath { .. }
        ));
    }
}
