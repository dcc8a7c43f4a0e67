//! Multi-floor buildings (thesis ch. 4): floors at their levels, the passages between them
//! (stairwells, shafts) and the cues a searching agent may detect. kestrel generates each floor's
//! slab as obstacle geometry with the passages cut out, so a mission's author writes only walls.

use nalgebra::{Vector2, Vector3};

use crate::geometry::{Aabb, Shape};

/// Slab thickness when a floor does not give one, m.
pub const DEFAULT_SLAB_THICKNESS: f64 = 0.2;

/// One floor: its walkable surface at `level`; unless it is the ground (at the bottom of the world
/// bounds), a slab `thickness` thick below that surface, over the whole footprint.
#[derive(Debug, Clone, PartialEq)]
pub struct Floor {
    pub name: String,
    /// Height of the floor's surface, m.
    pub level: f64,
    /// Of its slab, m.
    pub thickness: f64,
}

/// A vertical opening between floors: a circle of free space of `radius` around `center` on every
/// floor it connects; the slabs from just above its lowest floor up to its highest are cut open
/// there (a square hole of half-side `radius`, which holds the circle).
#[derive(Debug, Clone, PartialEq)]
pub struct Passage {
    pub name: String,
    /// Centre in the horizontal plane, m.
    pub center: Vector2<f64>,
    pub radius: f64,
    /// Indices into the building's floors, in level order.
    pub floors: Vec<usize>,
}

/// Something a cue sensor detects within `radius` of `position` (a gas leak, a radio source).
#[derive(Debug, Clone, PartialEq)]
pub struct Cue {
    pub name: String,
    pub position: Vector3<f64>,
    /// Detection radius, m.
    pub radius: f64,
}

/// The floors (sorted by level), passages and cues of a world; empty for a world with no building.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Building {
    pub floors: Vec<Floor>,
    pub passages: Vec<Passage>,
    pub cues: Vec<Cue>,
}

impl Building {
    /// The floor a point at height `z` is on: the highest whose level is at or below `z`.
    pub fn floor_at(&self, z: f64) -> Option<usize> {
        self.floors.iter().rposition(|f| f.level <= z + 1e-9)
    }

    pub fn floor_index(&self, name: &str) -> Option<usize> {
        self.floors.iter().position(|f| f.name == name)
    }

    pub fn cue(&self, name: &str) -> Option<&Cue> {
        self.cues.iter().find(|c| c.name == name)
    }

    /// Whether passage `p` opens the slab of floor `floor` (it does for every floor above its lowest
    /// one, up to its highest).
    pub fn cuts(&self, p: &Passage, floor: usize) -> bool {
        let lo = p.floors.iter().min().copied().unwrap_or(0);
        let hi = p.floors.iter().max().copied().unwrap_or(0);
        floor > lo && floor <= hi
    }

    /// The slab of every floor but the ground as axis-aligned boxes over `bounds`' footprint, with
    /// the holes of the passages that cross it left open: (floor index, box).
    pub fn slabs(&self, bounds: &Aabb) -> Vec<(usize, Shape)> {
        let mut out = Vec::new();
        for (i, f) in self.floors.iter().enumerate() {
            if f.level <= bounds.min.z + 1e-9 || f.thickness <= 0.0 {
                continue;
            }
            let holes: Vec<[f64; 4]> = self
                .passages
                .iter()
                .filter(|p| self.cuts(p, i))
                .map(|p| {
                    [
                        p.center.x - p.radius,
                        p.center.x + p.radius,
                        p.center.y - p.radius,
                        p.center.y + p.radius,
                    ]
                })
                .collect();
            let footprint = [bounds.min.x, bounds.max.x, bounds.min.y, bounds.max.y];
            for [x0, x1, y0, y1] in rectangle_minus_holes(footprint, &holes) {
                out.push((
                    i,
                    Shape::Box {
                        min: Vector3::new(x0, y0, f.level - f.thickness),
                        max: Vector3::new(x1, y1, f.level),
                    },
                ));
            }
        }
        out
    }
}

/// The rectangle `[x0, x1, y0, y1]` without the (possibly overlapping) rectangles `holes`, as
/// disjoint rectangles: strips between the holes' x edges, each cut along y around the holes that
/// span it.
fn rectangle_minus_holes(outer: [f64; 4], holes: &[[f64; 4]]) -> Vec<[f64; 4]> {
    let [x0, x1, y0, y1] = outer;
    let mut xs: Vec<f64> = vec![x0, x1];
    for h in holes {
        xs.extend([h[0].clamp(x0, x1), h[1].clamp(x0, x1)]);
    }
    xs.sort_by(f64::total_cmp);
    xs.dedup_by(|a, b| (*a - *b).abs() < 1e-12);
    let mut out: Vec<[f64; 4]> = Vec::new();
    for w in xs.windows(2) {
        let (a, b) = (w[0], w[1]);
        let mid = 0.5 * (a + b);
        let mut cuts: Vec<(f64, f64)> = holes
            .iter()
            .filter(|h| h[0] < mid && mid < h[1])
            .map(|h| (h[2].clamp(y0, y1), h[3].clamp(y0, y1)))
            .collect();
        cuts.sort_by(|p, q| p.0.total_cmp(&q.0));
        let mut y = y0;
        for (c0, c1) in cuts {
            if c0 > y + 1e-12 {
                out.push([a, b, y, c0]);
            }
            y = y.max(c1);
        }
        if y1 > y + 1e-12 {
            out.push([a, b, y, y1]);
        }
    }
    // Merge strips that continue each other along x with the same y extent (fewer boxes).
    let mut merged: Vec<[f64; 4]> = Vec::new();
    for r in out {
        if let Some(m) = merged.iter_mut().find(|m| {
            (m[1] - r[0]).abs() < 1e-12
                && (m[2] - r[2]).abs() < 1e-12
                && (m[3] - r[3]).abs() < 1e-12
        }) {
            m[1] = r[1];
        } else {
            merged.push(r);
        }
    }
    merged
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Two floors 3 m apart, one passage at (2, 2) of radius 0.6.
    pub(crate) fn two_floors() -> Building {
        Building {
            floors: vec![
                Floor {
                    name: "ground".into(),
                    level: 0.0,
                    thickness: DEFAULT_SLAB_THICKNESS,
                },
                Floor {
                    name: "first".into(),
                    level: 3.0,
                    thickness: DEFAULT_SLAB_THICKNESS,
                },
            ],
            passages: vec![Passage {
                name: "stairs".into(),
                center: Vector2::new(2.0, 2.0),
                radius: 0.6,
                floors: vec![0, 1],
            }],
            cues: Vec::new(),
        }
    }

    #[test]
    fn the_slab_covers_the_footprint_but_the_hole() {
        let b = two_floors();
        let bounds = Aabb::new(Vector3::zeros(), Vector3::new(10.0, 8.0, 6.0));
        let slabs = b.slabs(&bounds);
        assert!(slabs.iter().all(|(f, _)| *f == 1));
        let area: f64 = slabs
            .iter()
            .map(|(_, s)| {
                let a = s.aabb();
                (a.max.x - a.min.x) * (a.max.y - a.min.y)
            })
            .sum();
        assert!((area - (80.0 - 1.2 * 1.2)).abs() < 1e-9, "area {area}");
        let inside = |p: Vector3<f64>| slabs.iter().any(|(_, s)| s.contains_point(&p));
        assert!(!inside(Vector3::new(2.0, 2.0, 2.9)));
        assert!(!inside(Vector3::new(2.55, 1.45, 2.9)));
        assert!(inside(Vector3::new(2.7, 2.0, 2.9)));
        assert!(inside(Vector3::new(9.0, 7.0, 2.9)));
        assert!(!inside(Vector3::new(9.0, 7.0, 3.1)));
        assert_eq!(b.floor_at(1.0), Some(0));
        assert_eq!(b.floor_at(3.5), Some(1));
    }

    #[test]
    fn overlapping_and_edge_holes_leave_disjoint_boxes() {
        let holes = [
            [1.0, 3.0, 1.0, 3.0],
            [2.0, 4.0, 2.0, 5.0],
            [-1.0, 0.5, 4.0, 6.0],
        ];
        let parts = rectangle_minus_holes([0.0, 6.0, 0.0, 6.0], &holes);
        // Monte Carlo on a grid: a point is covered by exactly one part iff it is in no hole.
        for i in 0..60 {
            for j in 0..60 {
                let (x, y) = (0.05 + 0.1 * i as f64, 0.05 + 0.1 * j as f64);
                let covered = parts
                    .iter()
                    .filter(|r| r[0] < x && x < r[1] && r[2] < y && y < r[3])
                    .count();
                let holed = holes
                    .iter()
                    .any(|h| h[0] < x && x < h[1] && h[2] < y && y < h[3]);
                assert_eq!(covered, usize::from(!holed), "at ({x}, {y})");
            }
        }
    }
}
