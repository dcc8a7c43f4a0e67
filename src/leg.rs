//! One leg of a flight, from a hover point to the next: a BiTRRT path in the agent's configuration
//! space, then DMOC along it, each node kept in the ball of free space around the path (thesis
//! ch. 3 on the paths of ch. 2). The map navigator flies its segments so and `kestrel dmoc
//! --corridor` solves one so: this is the one pipeline both use.

use nalgebra::Vector3;

use crate::dmoc::segment::{
    self, SegmentFailure, SegmentOutcome, SegmentSettings, SegmentSolution,
};
use crate::dynamics::quadrotor::QuadrotorParams;
use crate::path::bitrrt::{
    self, BitrrtOutcome, BitrrtPath, BitrrtSettings, Endpoint, NoPathReason, Space,
};
use crate::servo::corridor_free_radius;
use crate::trajectory::timing::TimingLimits;
use crate::world::corridor::Corridor;

/// What a leg is planned with, besides its space and its ends.
pub struct LegSettings<'a> {
    pub bitrrt: &'a BitrrtSettings,
    /// The BiTRRT query's seed.
    pub seed: u64,
    /// Asked between BiTRRT batches: true stops the search (its time limit).
    pub stop: &'a dyn Fn() -> bool,
    pub motion: MotionSettings<'a>,
}

/// What DMOC along a path is solved with.
pub struct MotionSettings<'a> {
    pub vehicle: &'a QuadrotorParams,
    pub limits: &'a TimingLimits,
    pub segment: &'a SegmentSettings,
    /// The world's corridors: inside one, DMOC keeps to the path's axis, where the camera flies.
    pub corridors: &'a [Corridor],
}

/// Why a leg could not be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LegFailure {
    #[error("no BiTRRT path within {iterations} iterations: {reason}")]
    NoPath {
        iterations: u64,
        reason: NoPathReason,
    },
    #[error("the {which} is not in free space")]
    InvalidEndpoint { which: Endpoint },
    #[error(transparent)]
    Dmoc(SegmentFailure),
}

/// The room DMOC gets around a path node at `p` in `space`: its free radius, and inside a corridor
/// no more than the camera's axis tolerance allows ([`corridor_free_radius`]).
pub fn free_radius(space: &Space, corridors: &[Corridor], p: &Vector3<f64>) -> f64 {
    corridor_free_radius(corridors, p, space.free_radius(p))
}

/// DMOC along `path` in the free space of `space`, the space its BiTRRT search ran in.
pub fn motion(path: &[Vector3<f64>], space: &Space, settings: &MotionSettings) -> SegmentOutcome {
    segment::plan(
        path,
        settings.vehicle,
        settings.limits,
        &|p| free_radius(space, settings.corridors, p),
        settings.segment,
    )
}

/// The BiTRRT path from `from` to `to` in `space`.
pub fn plan_path(
    space: &Space,
    from: Vector3<f64>,
    to: Vector3<f64>,
    settings: &LegSettings,
) -> Result<Box<BitrrtPath>, LegFailure> {
    match bitrrt::plan(
        space,
        from,
        to,
        settings.bitrrt,
        settings.seed,
        settings.stop,
    ) {
        BitrrtOutcome::Found(p) => Ok(p),
        BitrrtOutcome::NoPath { iterations, reason } => {
            Err(LegFailure::NoPath { iterations, reason })
        }
        BitrrtOutcome::InvalidEndpoint { which } => Err(LegFailure::InvalidEndpoint { which }),
    }
}

/// [`motion`] as a result: the solution, or why there is none.
pub fn solve_along(
    path: &[Vector3<f64>],
    space: &Space,
    settings: &MotionSettings,
) -> Result<Box<SegmentSolution>, LegFailure> {
    match motion(path, space, settings) {
        SegmentOutcome::Solved(solution) => Ok(solution),
        SegmentOutcome::Failed { failure, .. } => Err(LegFailure::Dmoc(failure)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dmoc::segment::SegmentSettings;
    use crate::geometry::shapes::Shape;
    use crate::world::octree::Octree;
    use crate::world::{Obstacle, World};

    /// A leg past a box: the path and the motion stay in free space, the motion ends at the goal,
    /// and a goal inside the box is refused by name.
    #[test]
    fn a_leg_goes_round_a_box_and_an_end_inside_it_is_named() {
        let mut world = World::open(
            crate::geometry::Aabb {
                min: Vector3::new(0.0, 0.0, 0.0),
                max: Vector3::new(6.0, 4.0, 3.0),
            },
            0.1,
        );
        world.obstacles.push(Obstacle {
            name: "box".into(),
            shape: Shape::Box {
                min: Vector3::new(2.5, 0.0, 0.0),
                max: Vector3::new(3.5, 3.0, 3.0),
            },
        });
        let radius = 0.15;
        let tree = Octree::build(&world, radius);
        let space = Space::new(&world, &tree, radius);
        let vehicle = QuadrotorParams::crazyflie();
        let limits = TimingLimits {
            max_speed: 1.0,
            ..TimingLimits::default()
        };
        let segment = SegmentSettings::default();
        let bitrrt = BitrrtSettings::default();
        let settings = LegSettings {
            bitrrt: &bitrrt,
            seed: 7,
            stop: &|| false,
            motion: MotionSettings {
                vehicle: &vehicle,
                limits: &limits,
                segment: &segment,
                corridors: &[],
            },
        };
        let (from, to) = (Vector3::new(1.0, 1.0, 1.5), Vector3::new(5.0, 1.0, 1.5));
        let path = plan_path(&space, from, to, &settings).expect("a path round the box");
        let solution =
            solve_along(&path.smoothed, &space, &settings.motion).expect("DMOC along it");
        let positions = &solution.motion.positions;
        assert!((positions[positions.len() - 1] - to).norm() < 1e-6);
        assert!(solution.min_free_radius_m >= 0.0);
        for p in positions {
            assert!(space.clearance(p) > -1e-9, "{p:?} is inside the box");
        }
        let inside = Vector3::new(3.0, 1.0, 1.5);
        assert_eq!(
            plan_path(&space, from, inside, &settings).err(),
            Some(LegFailure::InvalidEndpoint {
                which: Endpoint::Goal
            })
        );
    }
}
