//! The configuration space BiTRRT searches: free space of one agent (the octree for its safety radius,
//! then the exact obstacle shapes), the regions it must keep out of, and the state cost.

use nalgebra::Vector3;

use crate::geometry::shapes::Shape;
use crate::world::World;
use crate::world::octree::Octree;

/// Clearance offset of the state cost 1 / (clearance + 0.1), m.
const COST_OFFSET: f64 = 0.1;
/// Weight of path length in the motion cost (OMPL's mechanical-work objective uses 1e-5).
pub(super) const LENGTH_WEIGHT: f64 = 1e-5;
/// The configuration space of one agent: world, its octree, and its safety radius, with the obstacles'
/// parry shapes built once.
pub struct Space<'a> {
    pub world: &'a World,
    pub tree: &'a Octree,
    pub safety_radius: f64,
    shapes: Vec<(nalgebra::Isometry3<f64>, Box<dyn parry3d_f64::shape::Shape>)>,
    /// Shapes the path must stay out of, with a margin (m): regions whose propositions would change
    /// the task's trace if the agent crossed them.
    keep_out: Vec<(Shape, f64)>,
}

impl<'a> Space<'a> {
    pub fn new(world: &'a World, tree: &'a Octree, safety_radius: f64) -> Self {
        Self {
            world,
            tree,
            safety_radius,
            shapes: world.obstacles.iter().map(|o| o.shape.parry()).collect(),
            keep_out: Vec::new(),
        }
    }

    /// The same space with `shapes` (each with its margin, m) also forbidden.
    pub fn with_keep_out(mut self, shapes: Vec<(Shape, f64)>) -> Self {
        self.keep_out = shapes;
        self
    }

    fn outside_keep_out(&self, p: &Vector3<f64>) -> bool {
        self.keep_out
            .iter()
            .all(|(shape, margin)| shape.signed_distance(p) > *margin)
    }

    /// Distance to the nearest obstacle inflated by the safety radius (exact), m.
    pub fn clearance(&self, p: &Vector3<f64>) -> f64 {
        self.world
            .obstacles
            .iter()
            .map(|o| o.shape.signed_distance(p))
            .fold(f64::INFINITY, f64::min)
            - self.safety_radius
    }

    /// Radius of the ball of free space around `p` for the agent's centre, m: the clearance (which
    /// accounts for the safety radius), the distance to every keep-out shape beyond its margin and to
    /// the workspace's faces (which bound the centre, as for BiTRRT); negative outside free space.
    pub fn free_radius(&self, p: &Vector3<f64>) -> f64 {
        let b = &self.world.bounds;
        let to_faces = (p - b.min).min().min((b.max - p).min());
        self.keep_out
            .iter()
            .map(|(shape, margin)| shape.signed_distance(p) - margin)
            .fold(self.clearance(p).min(to_faces), f64::min)
    }

    /// The state cost 1 / (clearance + 0.1), or 0 without a cost map.
    pub fn cost(&self, p: &Vector3<f64>, with_cost: bool) -> f64 {
        if with_cost {
            1.0 / (self.clearance(p).max(0.0) + COST_OFFSET)
        } else {
            0.0
        }
    }

    pub(super) fn valid_state(&self, p: &Vector3<f64>) -> bool {
        self.tree.is_free(p) && self.outside_keep_out(p)
    }

    /// The octree check (cheap, conservative at the resolution), then the exact narrow phase: the
    /// segment keeps the safety radius from every obstacle near it.
    pub fn valid_edge(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        if !self.tree.segment_is_free(a, b) {
            return false;
        }
        let mid = (a + b) / 2.0;
        let half = (b - a).norm() / 2.0;
        if !self.keep_out.is_empty() {
            // Broad phase: the shapes' signed distances are 1-Lipschitz, so a shape farther from the
            // midpoint than half the segment beyond its margin is clear of every point of it.
            // The others are sampled at a quarter of the resolution, like the octree check.
            let n = ((b - a).norm() / (self.tree.resolution / 4.0))
                .ceil()
                .max(1.0) as usize;
            let clear = |(shape, margin): &(Shape, f64)| {
                shape.signed_distance(&mid) > margin + half + 1e-9
                    || (0..=n).all(|i| {
                        shape.signed_distance(&(a + (b - a) * (i as f64 / n as f64))) > *margin
                    })
            };
            if !self.keep_out.iter().all(clear) {
                return false;
            }
        }
        let segment = parry3d_f64::shape::Segment::new(
            nalgebra::Point3::from(*a),
            nalgebra::Point3::from(*b),
        );
        let identity = nalgebra::Isometry3::identity();
        let reach = half + self.safety_radius;
        self.shapes
            .iter()
            .zip(&self.world.obstacles)
            .all(|((pose, shape), o)| {
                // Broad phase: an obstacle farther from the midpoint than half the segment plus the radius
                // cannot touch it; only the others get the exact segment distance.
                o.shape.signed_distance(&mid) > reach
                    || parry3d_f64::query::distance(pose, shape.as_ref(), &identity, &segment)
                        .is_ok_and(|d| d > self.safety_radius)
            })
    }

    /// The state cost integrated along `path`, sampled every `step` metres.
    pub fn path_cost(&self, path: &[Vector3<f64>], step: f64) -> f64 {
        path.windows(2)
            .map(|w| {
                let len = (w[1] - w[0]).norm();
                let n = (len / step).ceil().max(1.0) as usize;
                (0..n)
                    .map(|i| {
                        self.cost(
                            &(w[0] + (w[1] - w[0]) * ((i as f64 + 0.5) / n as f64)),
                            true,
                        ) * len
                            / n as f64
                    })
                    .sum::<f64>()
            })
            .sum()
    }

    /// OMPL's mechanical-work cost of `path` sampled every `step` metres: the sum of the positive state
    /// cost increases plus 1e-5 × length (the objective OMPL's BiTRRT optimizes and reports).
    pub fn mechanical_work(&self, path: &[Vector3<f64>], step: f64) -> f64 {
        let mut work = 0.0;
        let mut prev: Option<f64> = None;
        for w in path.windows(2) {
            let len = (w[1] - w[0]).norm();
            let n = (len / step).ceil().max(1.0) as usize;
            for i in 0..=n {
                let c = self.cost(&(w[0] + (w[1] - w[0]) * (i as f64 / n as f64)), true);
                if let Some(p) = prev {
                    work += (c - p).max(0.0);
                }
                prev = Some(c);
            }
            work += LENGTH_WEIGHT * len;
        }
        work
    }

    /// The smallest exact clearance along `path`, sampled every `step` metres.
    pub fn min_clearance(&self, path: &[Vector3<f64>], step: f64) -> f64 {
        let mut best = f64::INFINITY;
        for w in path.windows(2) {
            let n = ((w[1] - w[0]).norm() / step).ceil().max(1.0) as usize;
            for i in 0..=n {
                best = best.min(self.clearance(&(w[0] + (w[1] - w[0]) * (i as f64 / n as f64))));
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Aabb;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The broad phase of the keep-out check only skips shapes that no sample could touch: on random
    /// shapes and segments, `valid_edge` agrees with every sample checked against every shape.
    #[test]
    fn the_keep_out_broad_phase_never_changes_an_edges_verdict() {
        let world = World::open(Aabb::new(Vector3::zeros(), Vector3::repeat(6.0)), 0.1);
        let tree = Octree::build(&world, 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(36);
        let point = |rng: &mut ChaCha8Rng| {
            Vector3::new(
                rng.random_range(0.5..5.5),
                rng.random_range(0.5..5.5),
                rng.random_range(0.5..5.5),
            )
        };
        let (mut valid, mut invalid) = (0, 0);
        for _ in 0..300 {
            let shapes: Vec<(Shape, f64)> = (0..rng.random_range(1..12))
                .map(|k| {
                    let c = point(&mut rng);
                    let r = rng.random_range(0.05..0.6);
                    let shape = match k % 3 {
                        0 => Shape::Sphere {
                            center: c,
                            radius: r,
                        },
                        1 => Shape::Box {
                            min: c - Vector3::repeat(r),
                            max: c + Vector3::new(r, 2.0 * r, 0.5 * r),
                        },
                        _ => Shape::Cylinder {
                            center: c,
                            radius: r,
                            height: 3.0 * r,
                        },
                    };
                    (shape, rng.random_range(0.0..0.2))
                })
                .collect();
            let space = Space::new(&world, &tree, 0.0).with_keep_out(shapes.clone());
            let (a, b) = (point(&mut rng), point(&mut rng));
            let n = ((b - a).norm() / (tree.resolution / 4.0)).ceil().max(1.0) as usize;
            let brute = tree.segment_is_free(&a, &b)
                && (0..=n).all(|i| {
                    let p = a + (b - a) * (i as f64 / n as f64);
                    shapes.iter().all(|(s, m)| s.signed_distance(&p) > *m)
                });
            assert_eq!(
                space.valid_edge(&a, &b),
                brute,
                "{a:?} → {b:?} past {shapes:?}"
            );
            if brute {
                valid += 1;
            } else {
                invalid += 1;
            }
        }
        assert!(
            valid > 30 && invalid > 30,
            "{valid} valid, {invalid} invalid"
        );
    }
}
