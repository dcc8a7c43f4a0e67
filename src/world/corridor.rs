//! Straight corridors: an axis from `entry` to `exit` at flight height, a floor, two walls `width`
//! apart and `height` tall. A corridor is where a camera-only navigator flies (thesis ch. 5): its
//! floor–wall edges are the guidelines the camera sees, and kestrel can generate its walls.

use nalgebra::Vector3;

use crate::geometry::Shape;

/// Thickness of generated walls, m.
pub const WALL_THICKNESS: f64 = 0.1;

/// A straight corridor, world frame, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Corridor {
    pub name: String,
    /// Where the axis enters, at flight height, m.
    pub entry: Vector3<f64>,
    /// Where it leaves (same height as `entry`), m.
    pub exit: Vector3<f64>,
    /// Distance between the walls, m.
    pub width: f64,
    /// Height of the walls above the floor, m.
    pub height: f64,
    /// Height of the floor, m.
    pub floor: f64,
    /// Whether kestrel generates its walls as obstacles (false: the author's own walls form it).
    pub walls: bool,
}

/// A straight edge in space, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edge3 {
    pub from: Vector3<f64>,
    pub to: Vector3<f64>,
}

/// The corridor's four wall edges: floor–left, floor–right, ceiling–left, ceiling–right ("left" of
/// the axis from entry to exit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorridorEdges {
    pub floor_left: Edge3,
    pub floor_right: Edge3,
    pub ceiling_left: Edge3,
    pub ceiling_right: Edge3,
}

impl Corridor {
    /// Unit direction of the axis (horizontal), from entry to exit.
    pub fn direction(&self) -> Vector3<f64> {
        let d = self.exit - self.entry;
        Vector3::new(d.x, d.y, 0.0).normalize()
    }

    /// Unit vector to the left of the axis (z × direction).
    pub fn left(&self) -> Vector3<f64> {
        let d = self.direction();
        Vector3::new(-d.y, d.x, 0.0)
    }

    /// Heading of the axis about world z, rad.
    pub fn heading(&self) -> f64 {
        let d = self.direction();
        d.y.atan2(d.x)
    }

    /// Length of the axis, m.
    pub fn length(&self) -> f64 {
        let d = self.exit - self.entry;
        (d.x * d.x + d.y * d.y).sqrt()
    }

    /// The same corridor flown the other way (entry and exit swapped).
    pub fn reversed(&self) -> Self {
        Self {
            entry: self.exit,
            exit: self.entry,
            ..self.clone()
        }
    }

    /// True when `p` lies in the corridor's cross-section (between the walls, above the floor and
    /// below the wall tops), at any distance along the axis.
    pub fn in_cross_section(&self, p: &Vector3<f64>) -> bool {
        let l = self.local(p);
        l.y.abs() < self.width / 2.0 && l.z > 0.0 && l.z < self.height
    }

    /// Flight height above the floor, m.
    pub fn flight_height(&self) -> f64 {
        self.entry.z - self.floor
    }

    /// `p` in the corridor's frame: distance along the axis from the entry, lateral offset (positive to
    /// the left), height above the floor, m.
    pub fn local(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let r = p - self.entry;
        Vector3::new(
            r.dot(&self.direction()),
            r.dot(&self.left()),
            p.z - self.floor,
        )
    }

    /// The world point at `along` m on the axis (at flight height) and `lateral` m to its left.
    pub fn point(&self, along: f64, lateral: f64) -> Vector3<f64> {
        self.entry + self.direction() * along + self.left() * lateral
    }

    /// True when `p` is strictly between the walls, above the floor, below the wall tops, and between
    /// the two ends.
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        let l = self.local(p);
        l.x > 0.0
            && l.x < self.length()
            && l.y.abs() < self.width / 2.0
            && l.z > 0.0
            && l.z < self.height
    }

    /// The wall edges the camera sees.
    pub fn edges(&self) -> CorridorEdges {
        let (a, b) = (self.entry, self.exit);
        let half = self.left() * (self.width / 2.0);
        let at = |p: Vector3<f64>, side: Vector3<f64>, z: f64| {
            Vector3::new(p.x + side.x, p.y + side.y, z)
        };
        let edge = |side: Vector3<f64>, z: f64| Edge3 {
            from: at(a, side, z),
            to: at(b, side, z),
        };
        let top = self.floor + self.height;
        CorridorEdges {
            floor_left: edge(half, self.floor),
            floor_right: edge(-half, self.floor),
            ceiling_left: edge(half, top),
            ceiling_right: edge(-half, top),
        }
    }

    /// True when the axis runs along world x or y (generated walls are axis-aligned boxes).
    pub fn is_axis_aligned(&self) -> bool {
        let d = self.direction();
        d.x.abs() < 1e-9 || d.y.abs() < 1e-9
    }

    /// The two generated walls (boxes [`WALL_THICKNESS`] thick outside the corridor's width, from the
    /// floor to the wall tops, entry to exit); empty when `walls` is false or the axis is not along x
    /// or y.
    pub fn wall_shapes(&self) -> Vec<Shape> {
        if !self.walls || !self.is_axis_aligned() {
            return Vec::new();
        }
        let half = self.left() * (self.width / 2.0);
        let thick = self.left() * WALL_THICKNESS;
        let top = self.floor + self.height;
        let wall = |inner: Vector3<f64>, outer: Vector3<f64>| {
            let corners = [
                self.entry + inner,
                self.entry + outer,
                self.exit + inner,
                self.exit + outer,
            ];
            let min = corners
                .iter()
                .fold(Vector3::repeat(f64::INFINITY), |m, c| m.inf(c));
            let max = corners
                .iter()
                .fold(Vector3::repeat(f64::NEG_INFINITY), |m, c| m.sup(c));
            Shape::Box {
                min: Vector3::new(min.x, min.y, self.floor),
                max: Vector3::new(max.x, max.y, top),
            }
        };
        vec![wall(half, half + thick), wall(-half, -half - thick)]
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A 20 m corridor along x, 2 m wide, flown at 1 m: the vision and servo tests' fixture.
    pub(crate) fn straight_20m() -> Corridor {
        Corridor {
            name: "c".into(),
            entry: Vector3::new(0.0, 0.0, 1.0),
            exit: Vector3::new(20.0, 0.0, 1.0),
            width: 2.0,
            height: 2.5,
            floor: 0.0,
            walls: true,
        }
    }

    fn along_y() -> Corridor {
        Corridor {
            name: "c".into(),
            entry: Vector3::new(1.0, 0.0, 1.0),
            exit: Vector3::new(1.0, 10.0, 1.0),
            width: 2.0,
            height: 2.5,
            floor: 0.0,
            walls: true,
        }
    }

    #[test]
    fn the_frame_and_the_walls_follow_the_axis() {
        let c = along_y();
        assert!((c.heading() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let l = c.local(&Vector3::new(0.5, 4.0, 1.2));
        assert!((l - Vector3::new(4.0, 0.5, 1.2)).norm() < 1e-12);
        assert!(c.contains(&Vector3::new(0.5, 4.0, 1.2)));
        assert!(!c.contains(&Vector3::new(-0.1, 4.0, 1.2)));
        let walls = c.wall_shapes();
        assert_eq!(walls.len(), 2);
        // The left wall (x < 0 for a corridor along +y) starts at the corridor's half-width.
        for (w, x) in walls
            .iter()
            .zip([-WALL_THICKNESS / 2.0, 2.0 + WALL_THICKNESS / 2.0])
        {
            let Shape::Box { min, max } = w else {
                panic!("a box")
            };
            assert!(((min.x + max.x) / 2.0 - x).abs() < 1e-12, "{min} {max}");
            assert_eq!((min.y, max.y, min.z, max.z), (0.0, 10.0, 0.0, 2.5));
        }
        let e = c.edges();
        assert!((e.floor_left.from - Vector3::new(0.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((e.ceiling_right.to - Vector3::new(2.0, 10.0, 2.5)).norm() < 1e-12);
    }
}
