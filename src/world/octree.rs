//! Octree space partition of a mission's world (thesis §6.2.2, Fig. 6.1): adaptive cells, subdivided
//! down to the resolution where an obstacle (inflated by a safety radius) or a region boundary crosses
//! them, each leaf tagged free or occupied and with the regions containing it.
//!
//! Classification uses parry's exact distances: a cell farther than the inflation radius from an
//! obstacle is clear of it; a cell whose corners are all within the radius is inside it (the inflated
//! shapes are convex). At the resolution the rule is conservative: a cell that touches an inflated
//! obstacle, or leaves the world bounds, is occupied; a finest cell crossed by a region boundary carries
//! the region when its centre lies inside the region, or when it holds the region's centre (so a
//! region smaller than a cell still labels one leaf).
//!
//! Storage: nodes are one `u32` each (first child, or leaf index); leaves are 16 bytes.

use nalgebra::Vector3;

use super::World;
use crate::geometry::{Aabb, Shape};

/// Finest integer coordinates use 21 bits per axis in [`Leaf::code`].
/// Most regions an octree tags its leaves with (a 32-bit set); a world may have any number, and
/// each agent's octree holds only the regions its task reads.
pub const MAX_REGIONS: usize = 32;

const AXIS_BITS: u32 = 21;
const LEAF_FLAG: u32 = 1 << 31;

/// One leaf: its minimum corner in finest-cell units, its size 2^level finest cells, and its tags.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(C)]
pub struct Leaf {
    /// x | y << 21 | z << 42, finest-cell units from the octree origin.
    pub code: u64,
    /// Regions containing the leaf (bit i = region i of the world).
    pub regions: u32,
    /// The leaf's edge is 2^level finest cells.
    pub level: u8,
    pub occupied: bool,
    _pad: [u8; 2],
}

impl Leaf {
    pub fn coords(&self) -> [u32; 3] {
        let mask = (1u64 << AXIS_BITS) - 1;
        [
            (self.code & mask) as u32,
            (self.code >> AXIS_BITS & mask) as u32,
            (self.code >> (2 * AXIS_BITS) & mask) as u32,
        ]
    }
}

/// The octree of one configuration space (obstacles inflated by one radius).
#[derive(Debug, Clone)]
pub struct Octree {
    pub bounds: Aabb,
    /// Minimum corner of the root cube.
    pub origin: Vector3<f64>,
    /// Edge of a finest cell, m.
    pub resolution: f64,
    /// Levels below the root: the root is 2^depth finest cells wide.
    pub depth: u8,
    /// The radius obstacles were inflated by, m.
    pub inflation: f64,
    nodes: Vec<u32>,
    pub leaves: Vec<Leaf>,
}

struct Builder<'a> {
    tree: Octree,
    obstacles: Vec<&'a Shape>,
    regions: Vec<&'a Shape>,
}

impl Octree {
    /// Builds the partition of `world` with obstacles inflated by `inflation` metres.
    pub fn build(world: &World, inflation: f64) -> Octree {
        let res = world.resolution;
        let longest = world.bounds.extents().max();
        let depth = (longest / res).log2().ceil().clamp(0.0, 20.0) as u8;
        let tree = Octree {
            bounds: world.bounds,
            origin: world.bounds.min,
            resolution: res,
            depth,
            inflation,
            nodes: vec![0],
            leaves: Vec::new(),
        };
        let mut b = Builder {
            tree,
            obstacles: world.obstacles.iter().map(|o| &o.shape).collect(),
            regions: world.regions.iter().map(|r| &r.shape).collect(),
        };
        let all_obstacles: Vec<usize> = (0..b.obstacles.len()).collect();
        let all_regions: Vec<usize> = (0..b.regions.len().min(MAX_REGIONS)).collect();
        b.build_node(0, [0, 0, 0], depth, &all_obstacles, &all_regions, 0);
        b.tree
    }

    /// The box of a cell given by its minimum corner (finest units) and level.
    pub fn cell_box(&self, c: [u32; 3], level: u8) -> Aabb {
        let size = self.resolution * f64::from(1u32 << level);
        let min = self.origin
            + Vector3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2])) * self.resolution;
        Aabb::new(min, min + Vector3::repeat(size))
    }

    pub fn leaf_box(&self, leaf: &Leaf) -> Aabb {
        self.cell_box(leaf.coords(), leaf.level)
    }

    pub fn leaf_center(&self, leaf: &Leaf) -> Vector3<f64> {
        self.leaf_box(leaf).center()
    }

    /// Tolerance on cell edges, which are multiples of the resolution: rounding (30 × 0.1 > 3.0) must
    /// not make the cells along the bounds look partly outside.
    fn bounds_tolerance(&self) -> f64 {
        self.resolution * 1e-6
    }

    /// True when the box `b` has no volume inside the world bounds.
    pub fn outside_bounds(&self, b: &Aabb) -> bool {
        let tol = self.bounds_tolerance();
        (0..3).any(|i| b.min[i] >= self.bounds.max[i] - tol || b.max[i] <= self.bounds.min[i] + tol)
    }

    /// True when the box `b` lies inside the world bounds.
    pub fn inside_bounds(&self, b: &Aabb) -> bool {
        let tol = self.bounds_tolerance();
        Aabb::new(
            self.bounds.min.add_scalar(-tol),
            self.bounds.max.add_scalar(tol),
        )
        .contains_aabb(b)
    }

    /// Bytes used by nodes and leaves.
    pub fn memory_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<u32>()
            + self.leaves.len() * std::mem::size_of::<Leaf>()
    }

    /// The leaf containing `p`, or `None` outside the root cube.
    pub fn leaf_at(&self, p: &Vector3<f64>) -> Option<usize> {
        let rel = (p - self.origin) / self.resolution;
        let width = f64::from(1u32 << self.depth);
        if !(0..3).all(|i| rel[i] >= 0.0 && rel[i] < width) {
            return None;
        }
        let c = [rel.x as u32, rel.y as u32, rel.z as u32];
        let mut node = 0usize;
        let mut level = self.depth;
        loop {
            let v = self.nodes[node];
            if v & LEAF_FLAG != 0 {
                return Some((v & !LEAF_FLAG) as usize);
            }
            level -= 1;
            let child =
                ((c[0] >> level) & 1) | ((c[1] >> level) & 1) << 1 | ((c[2] >> level) & 1) << 2;
            node = v as usize + child as usize;
        }
    }

    /// True when `p` lies in a free leaf.
    pub fn is_free(&self, p: &Vector3<f64>) -> bool {
        self.leaf_at(p).is_some_and(|l| !self.leaves[l].occupied)
    }

    /// True when the segment a→b stays in free leaves. Exact: it walks the leaves the segment crosses
    /// (entering each at the parameter where it left the previous box), so no cell, however thin a
    /// slice of it the segment cuts, is jumped over; big free leaves are crossed in one step.
    pub fn segment_is_free(&self, a: &Vector3<f64>, b: &Vector3<f64>) -> bool {
        let d = b - a;
        let len = d.norm();
        // Past a box's face by a billionth of the resolution, to land in the next leaf.
        let nudge = if len > 0.0 {
            1e-9 * self.resolution / len
        } else {
            0.0
        };
        let mut t = 0.0;
        loop {
            let Some(l) = self.leaf_at(&(a + d * t)) else {
                return false;
            };
            let leaf = &self.leaves[l];
            if leaf.occupied {
                return false;
            }
            let cell = self.leaf_box(leaf);
            let exit = (0..3)
                .map(|i| {
                    if d[i] > 0.0 {
                        (cell.max[i] - a[i]) / d[i]
                    } else if d[i] < 0.0 {
                        (cell.min[i] - a[i]) / d[i]
                    } else {
                        f64::INFINITY
                    }
                })
                .fold(f64::INFINITY, f64::min);
            if exit >= 1.0 {
                return true;
            }
            t = exit.max(t) + nudge;
        }
    }

    /// The free leaf nearest to `p` (by distance to its box).
    pub fn nearest_free_leaf(&self, p: &Vector3<f64>) -> Option<usize> {
        self.leaves
            .iter()
            .enumerate()
            .filter(|(_, l)| !l.occupied)
            .map(|(i, l)| {
                let b = self.leaf_box(l);
                let q = Vector3::new(
                    p.x.clamp(b.min.x, b.max.x),
                    p.y.clamp(b.min.y, b.max.y),
                    p.z.clamp(b.min.z, b.max.z),
                );
                (i, (q - p).norm())
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }

    /// Every leaf whose box overlaps the open box `query`.
    pub fn leaves_overlapping(&self, query: &Aabb) -> Vec<usize> {
        let mut out = Vec::new();
        let mut stack = vec![(0usize, [0u32; 3], self.depth)];
        while let Some((node, c, level)) = stack.pop() {
            let b = self.cell_box(c, level);
            if !(0..3).all(|i| b.min[i] < query.max[i] && b.max[i] > query.min[i]) {
                continue;
            }
            let v = self.nodes[node];
            if v & LEAF_FLAG != 0 {
                out.push((v & !LEAF_FLAG) as usize);
                continue;
            }
            let half = 1u32 << (level - 1);
            for k in 0..8u32 {
                let cc = child_corner(c, half, k);
                stack.push((v as usize + k as usize, cc, level - 1));
            }
        }
        out
    }
}

/// Minimum corner of child `k` (bits x, y, z) of the cell at `c` whose children are `half` cells wide.
fn child_corner(c: [u32; 3], half: u32, k: u32) -> [u32; 3] {
    [
        c[0] + (k & 1) * half,
        c[1] + (k >> 1 & 1) * half,
        c[2] + (k >> 2 & 1) * half,
    ]
}

impl Builder<'_> {
    fn leaf(&mut self, node: usize, c: [u32; 3], level: u8, occupied: bool, regions: u32) {
        let code =
            u64::from(c[0]) | u64::from(c[1]) << AXIS_BITS | u64::from(c[2]) << (2 * AXIS_BITS);
        self.tree.nodes[node] = LEAF_FLAG | self.tree.leaves.len() as u32;
        self.tree.leaves.push(Leaf {
            code,
            regions: if occupied { 0 } else { regions },
            level,
            occupied,
            _pad: [0; 2],
        });
    }

    fn build_node(
        &mut self,
        node: usize,
        c: [u32; 3],
        level: u8,
        obstacles: &[usize],
        regions: &[usize],
        full: u32,
    ) {
        let b = self.tree.cell_box(c, level);
        if self.tree.outside_bounds(&b) {
            return self.leaf(node, c, level, true, 0);
        }
        let inside_bounds = self.tree.inside_bounds(&b);
        let r = self.tree.inflation;
        let corners = b.corners();
        let mut near = Vec::new();
        for &o in obstacles {
            let shape = self.obstacles[o];
            if shape.distance_to_box(&b) > r {
                continue;
            }
            if corners.iter().all(|p| shape.signed_distance(p) <= r) {
                return self.leaf(node, c, level, true, 0);
            }
            near.push(o);
        }
        let mut full = full;
        let mut crossing = Vec::new();
        for &g in regions {
            let shape = self.regions[g];
            if shape.distance_to_box(&b) > 0.0 {
                continue;
            }
            if corners.iter().all(|p| shape.contains_point(p)) {
                full |= 1 << g;
            } else {
                crossing.push(g);
            }
        }
        if near.is_empty() && crossing.is_empty() && inside_bounds {
            return self.leaf(node, c, level, false, full);
        }
        if level == 0 {
            let center = b.center();
            let mut label = full;
            for &g in &crossing {
                // The centre rule, plus the cell holding the region's own centre, so that a region
                // smaller than a cell still labels one leaf.
                let region = self.regions[g];
                if region.contains_point(&center) || b.contains_point(&region.center()) {
                    label |= 1 << g;
                }
            }
            return self.leaf(node, c, level, !near.is_empty() || !inside_bounds, label);
        }
        let first = self.tree.nodes.len();
        self.tree.nodes[node] = first as u32;
        self.tree.nodes.extend(std::iter::repeat_n(0, 8));
        let half = 1u32 << (level - 1);
        for k in 0..8u32 {
            let cc = child_corner(c, half, k);
            self.build_node(first + k as usize, cc, level - 1, &near, &crossing, full);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{Obstacle, Region};

    fn world() -> World {
        World {
            bounds: Aabb::new(Vector3::zeros(), Vector3::new(4.0, 4.0, 2.0)),
            resolution: 0.125,
            obstacles: vec![Obstacle {
                name: "block".into(),
                shape: Shape::Box {
                    min: Vector3::new(1.0, 1.0, 0.0),
                    max: Vector3::new(2.0, 3.0, 2.0),
                },
            }],
            regions: vec![Region {
                name: "goal".into(),
                shape: Shape::Sphere {
                    center: Vector3::new(3.2, 3.2, 1.0),
                    radius: 0.4,
                },
                props: vec!["goal".into()],
            }],
            corridors: Vec::new(),
            building: Default::default(),
        }
    }

    #[test]
    fn leaves_tile_the_bounds_and_are_tagged_exactly() {
        let w = world();
        let t = Octree::build(&w, 0.0);
        assert_eq!(
            std::mem::size_of::<Leaf>(),
            16,
            "OctoMap's 16 bytes per leaf"
        );
        // Every point of a fine grid lies in exactly the leaf the lookup returns, tagged consistently.
        for i in 0..40 {
            for j in 0..40 {
                for k in 0..20 {
                    let p = Vector3::new(
                        0.05 + i as f64 * 0.1,
                        0.05 + j as f64 * 0.1,
                        0.05 + k as f64 * 0.1,
                    );
                    let leaf = &t.leaves[t.leaf_at(&p).expect("inside")];
                    assert!(t.leaf_box(leaf).contains_point(&p));
                    let in_obstacle = w.obstacles[0].shape.signed_distance(&p) < 0.0;
                    if in_obstacle {
                        assert!(leaf.occupied, "{p} is in the block");
                    }
                    if !leaf.occupied {
                        // A free leaf carries the region iff the region holds its centre (whole leaves
                        // inside it, or finest leaves on its boundary by the centre rule), or the leaf
                        // holds the region's centre.
                        let expected = w.regions[0].shape.contains_point(&t.leaf_center(leaf))
                            || t.leaf_box(leaf)
                                .contains_point(&w.regions[0].shape.center());
                        assert_eq!(leaf.regions & 1 == 1, expected);
                    }
                }
            }
        }
        // Adaptive: far fewer leaves than finest cells.
        assert!(
            t.leaves.len() < 32 * 32 * 16 / 4,
            "{} leaves",
            t.leaves.len()
        );
    }

    #[test]
    fn inflation_grows_the_occupied_space_and_segments_cannot_jump_walls() {
        let w = world();
        let t0 = Octree::build(&w, 0.0);
        let t1 = Octree::build(&w, 0.3);
        let p = Vector3::new(0.85, 2.0, 1.0);
        assert!(t0.is_free(&p));
        assert!(
            !t1.is_free(&p),
            "0.15 m from the block, inside the 0.3 m inflation"
        );
        assert!(!t0.segment_is_free(&Vector3::new(0.5, 2.0, 1.0), &Vector3::new(2.5, 2.0, 1.0)));
        assert!(t0.segment_is_free(&Vector3::new(0.5, 0.5, 1.0), &Vector3::new(3.5, 0.5, 1.0)));
        // The leaf walk against sampling every 1/1000 of the resolution on random segments: it never
        // calls a segment free that crosses an occupied point, and disagrees the other way only where
        // a segment clips a cell by less than the sampling step.
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (lo, hi) = (w.bounds.min, w.bounds.max);
        let mut point = || {
            Vector3::new(
                rng.random_range(lo.x..hi.x),
                rng.random_range(lo.y..hi.y),
                rng.random_range(lo.z..hi.z),
            )
        };
        let (mut blocked, mut unseen) = (0, 0);
        for _ in 0..2000 {
            let (a, b) = (point(), point());
            let b = a + (b - a) * 0.3;
            let n = ((b - a).norm() / (t1.resolution / 1000.0)).ceil().max(1.0) as usize;
            let sampled_free = (0..=n).all(|i| t1.is_free(&(a + (b - a) * (i as f64 / n as f64))));
            let walked_free = t1.segment_is_free(&a, &b);
            assert!(!walked_free || sampled_free, "{a:?} → {b:?}");
            if !walked_free {
                blocked += 1;
                unseen += usize::from(sampled_free);
            }
        }
        assert!(
            blocked > 200 && unseen * 100 <= blocked,
            "{unseen} of {blocked}"
        );
        let n = t1
            .nearest_free_leaf(&Vector3::new(1.5, 2.0, 1.0))
            .expect("some free leaf");
        assert!(!t1.leaves[n].occupied);
    }
}
