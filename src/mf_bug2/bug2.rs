//! BUG2, the lower layer of the MF-BUG2 navigator (thesis ch. 4; Lumelsky and Stepanov 1987), in
//! the horizontal plane of one floor, from a laser scan and a position fix only — no map:
//!
//! - **motion to goal** along the m-line, the segment from where the floor's search began to the
//!   goal, until the laser sees an obstacle in the swept corridor ahead (`hit_distance` long,
//!   `body_clearance` to each side): the *hit point* H;
//! - **boundary following** by an artificial potential field: with n̂ the mean direction away from
//!   the returns within the field's reach on the wall's side (weighted by how close they are) and d̂ the wall's
//!   distance (the second-smallest range: one noisy or spurious beam aside, and biased towards the
//!   wall under noise, the safe side), the velocity v t̂ + k (d̂ − d₀)(−n̂) keeps the distance d₀ while t̂, n̂ turned
//!   by ∓90°, makes tangential progress. `turn = "left"` keeps the wall on the right (the robot turns
//!   left at a hit), `"right"` the reverse;
//! - **leave** where it meets the m-line again closer to the goal than H by `leave_margin` and can
//!   move towards the goal (the corridor free for d₀: an obstacle beyond is hit and followed in its
//!   turn);
//! - **goal unreachable**: back within `return_radius` of H after having left its
//!   neighbourhood, no closer to the goal than H (not just across a thin wall from it), without
//!   having left the boundary — twice, the second time round the other way (noisy ranges can
//!   make the field take a neighbouring obstacle's boundary for this one's): the obstacle
//!   encloses the goal.
//!
//! Memory is O(1) in the building's size: the m-line, H and its distance, the mode and the last
//! wall normal — no map, no occupancy grid ([`Bug2::MEMORY_BYTES`]).

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::sensing::{LaserSettings, Scan};
use crate::settings::{SettingsProblem, positive};

/// Which way boundary following turns at a hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Turn {
    /// Turn left: the wall stays on the right.
    Left,
    /// Turn right: the wall stays on the left.
    Right,
    /// At each hit, towards the end of the blocking boundary in the scan that TangentBug's
    /// heuristic |p − T| + |T − goal| prefers; kept until the leave point.
    Auto,
}

/// `[planner.bug2]`: the MF-BUG2 navigator's own parameters (the thesis's are lost; these are
/// kestrel's, chosen for a 0.2–0.35 m vehicle in rooms with 1 m doors).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Bug2Settings {
    /// Cruise speed, m/s. Default 0.6.
    pub speed: f64,
    /// d₀, the distance kept from the wall while following it, m. Default 0.45.
    pub wall_distance: f64,
    /// k, the gain on the wall-distance error, 1/s. Default 1.5.
    pub wall_gain: f64,
    /// Reach of the potential field beyond d₀, m. Default 0.35.
    pub field_reach: f64,
    /// Length of the swept corridor ahead that must be free in motion to goal, m. Default 0.8.
    pub hit_distance: f64,
    /// Half-width of that corridor, m. Default 0.3.
    pub body_clearance: f64,
    /// Anything closer than this pushes the vehicle away in every mode, m. Default 0.3.
    pub keep_out: f64,
    /// The goal counts as reached within this distance, m — or within `wall_distance` more when an
    /// obstacle lies between (a goal estimate in a wall is reached as near as it can be). Default
    /// 0.3.
    pub goal_tolerance: f64,
    /// On the m-line within this distance, m. Default 0.15.
    pub mline_tolerance: f64,
    /// A leave point must be this much closer to the goal than the hit point, m. Default 0.3.
    pub leave_margin: f64,
    /// Back at the hit point within this distance: the goal is unreachable, m. Default 0.8.
    pub return_radius: f64,
    /// Default auto.
    pub turn: Turn,
    /// Vertical speed through a passage, m/s. Default 0.4.
    pub climb_speed: f64,
    /// Acceleration limit of the commanded velocity, m/s². Default 1.5.
    pub max_accel: f64,
}

impl Default for Bug2Settings {
    fn default() -> Self {
        Self {
            speed: 0.6,
            wall_distance: 0.45,
            wall_gain: 1.5,
            field_reach: 0.35,
            hit_distance: 0.8,
            body_clearance: 0.3,
            keep_out: 0.3,
            goal_tolerance: 0.3,
            mline_tolerance: 0.15,
            leave_margin: 0.3,
            return_radius: 0.8,
            turn: Turn::Auto,
            climb_speed: 0.4,
            max_accel: 1.5,
        }
    }
}

impl Bug2Settings {
    pub fn validate(&self) -> Vec<SettingsProblem> {
        let mut out = Vec::new();
        for (key, v, unit) in [
            ("speed", self.speed, "metres per second"),
            ("wall_distance", self.wall_distance, "metres"),
            ("wall_gain", self.wall_gain, "per second"),
            ("field_reach", self.field_reach, "metres"),
            ("hit_distance", self.hit_distance, "metres"),
            ("body_clearance", self.body_clearance, "metres"),
            ("keep_out", self.keep_out, "metres"),
            ("goal_tolerance", self.goal_tolerance, "metres"),
            ("mline_tolerance", self.mline_tolerance, "metres"),
            ("leave_margin", self.leave_margin, "metres"),
            ("return_radius", self.return_radius, "metres"),
            ("climb_speed", self.climb_speed, "metres per second"),
            ("max_accel", self.max_accel, "metres per second squared"),
        ] {
            positive(&mut out, key, v, unit);
        }
        if self.speed > 3.0 {
            out.push(("speed", "must be at most 3 m/s".into()));
        }
        if self.keep_out >= self.wall_distance {
            out.push((
                "keep_out",
                format!(
                    "must be below wall_distance ({} m), or following would fight it",
                    self.wall_distance
                ),
            ));
        }
        if self.hit_distance <= self.wall_distance {
            out.push((
                "hit_distance",
                format!("must exceed wall_distance ({} m)", self.wall_distance),
            ));
        }
        out
    }
}

/// What BUG2 is doing on its floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    MotionToGoal,
    /// Following the boundary met at `hit`, `hit_distance` from the goal, turning `turn` (left or
    /// right); `departed` once it has been `2 × return_radius` away from `hit`; `side` the last
    /// signed distance to the m-line; `second` once it came back to `hit` and follows the other way.
    Following {
        hit: Vector2<f64>,
        hit_distance: f64,
        departed: bool,
        side: f64,
        turn: Turn,
        second: bool,
    },
}

/// The outcome of one BUG2 update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Fly this horizontal velocity until the next update, m/s.
    Move(Vector2<f64>),
    /// Within `goal_tolerance` of the goal.
    Reached,
    /// Back at the hit point without a leave point: the obstacle encloses the goal.
    Unreachable { hit: Vector2<f64> },
}

/// A point where BUG2 changed mode, for the recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Transition {
    Hit(Vector2<f64>),
    Leave(Vector2<f64>),
}

/// BUG2 towards one goal on one floor.
#[derive(Debug, Clone, PartialEq)]
pub struct Bug2 {
    /// The m-line, from where the search on this floor began to the goal, m.
    pub start: Vector2<f64>,
    pub goal: Vector2<f64>,
    pub mode: Mode,
    /// The last wall normal (pointing away from the wall), to find the wall again round a corner.
    normal: Vector2<f64>,
}

impl Bug2 {
    /// What BUG2 keeps between updates, bytes: the same in any building.
    pub const MEMORY_BYTES: usize = std::mem::size_of::<Bug2>();

    pub fn new(start: Vector2<f64>, goal: Vector2<f64>) -> Self {
        Self {
            start,
            goal,
            mode: Mode::MotionToGoal,
            normal: Vector2::zeros(),
        }
    }

    /// Signed distance of `p` to the m-line's line (positive to its left), m.
    pub fn mline_offset(&self, p: &Vector2<f64>) -> f64 {
        let d = self.goal - self.start;
        let n = d.norm();
        if n < 1e-9 {
            return 0.0;
        }
        (d.x * (p.y - self.start.y) - d.y * (p.x - self.start.x)) / n
    }

    /// One update from the position fix `p` and `scan`: the velocity to fly until the next one,
    /// and the mode change it made, if any.
    pub fn update(
        &mut self,
        s: &Bug2Settings,
        laser: &LaserSettings,
        p: &Vector2<f64>,
        scan: &Scan,
    ) -> (Step, Option<Transition>) {
        let to_goal = self.goal - p;
        let distance = to_goal.norm();
        if distance < s.goal_tolerance {
            return (Step::Reached, None);
        }
        let returns: Vec<(Vector2<f64>, f64)> = scan.returns(laser).collect();
        let heading = to_goal / distance;
        // A goal estimate in or just behind a wall is reached as near as the wall lets it be.
        if distance < s.wall_distance + s.goal_tolerance
            && !free(&returns, &heading, distance, s.body_clearance)
        {
            return (Step::Reached, None);
        }
        let ahead = distance.min(s.hit_distance);
        let mut transition = None;
        if let Mode::Following {
            hit,
            hit_distance,
            departed,
            side,
            turn,
            second,
        } = self.mode
        {
            let offset = self.mline_offset(p);
            let on_line = offset.abs() < s.mline_tolerance || offset * side < 0.0;
            let departed = departed || (p - hit).norm() > 2.0 * s.return_radius;
            // BUG2 leaves where it can move towards the goal: the corridor free for d₀ (another
            // obstacle beyond is hit, and followed, in its turn).
            let can_move = free(
                &returns,
                &heading,
                distance.min(s.wall_distance),
                s.body_clearance,
            );
            if on_line && distance < hit_distance - s.leave_margin && can_move {
                self.mode = Mode::MotionToGoal;
                transition = Some(Transition::Leave(*p));
            } else if departed
                && (p - hit).norm() < s.return_radius
                && distance > hit_distance - s.leave_margin
            {
                if second {
                    return (Step::Unreachable { hit }, None);
                }
                // Round once more the other way before giving up: with noisy ranges the field can
                // take the boundary of a neighbouring obstacle for this one's.
                self.mode = Mode::Following {
                    hit,
                    hit_distance,
                    departed: false,
                    side: offset,
                    turn: if turn == Turn::Right {
                        Turn::Left
                    } else {
                        Turn::Right
                    },
                    second: true,
                };
                self.normal = -self.normal;
            } else {
                self.mode = Mode::Following {
                    hit,
                    hit_distance,
                    departed,
                    side: if offset.abs() > 1e-9 { offset } else { side },
                    turn,
                    second,
                };
            }
        }
        if self.mode == Mode::MotionToGoal {
            if free(&returns, &heading, ahead, s.body_clearance) {
                let speed = s.speed * (distance / 0.8).clamp(0.25, 1.0);
                let v = heading * speed + keep_out(&returns, s);
                return (Step::Move(clamp_norm(v, s.speed * 1.2)), transition);
            }
            let turn = match s.turn {
                Turn::Auto => blocking_beam(scan, laser, &heading, ahead, s.body_clearance)
                    .map_or(Turn::Left, |b| {
                        open_side(scan, laser, p, &self.goal, b, 0.6)
                    }),
                fixed => fixed,
            };
            self.mode = Mode::Following {
                hit: *p,
                hit_distance: distance,
                departed: false,
                side: self.mline_offset(p),
                turn,
                second: false,
            };
            // Until the field finds the wall, it is ahead.
            self.normal = -heading;
            transition = Some(Transition::Hit(*p));
        }
        (Step::Move(self.follow(s, &returns)), transition)
    }

    /// The potential field's velocity along the boundary.
    fn follow(&mut self, s: &Bug2Settings, returns: &[(Vector2<f64>, f64)]) -> Vector2<f64> {
        let reach = s.wall_distance + s.field_reach;
        // Only the wall side counts (within about 100° of the last direction to the wall), so that
        // in a narrow passage the field keeps to the boundary it follows, not the one opposite.
        let towards_wall = -self.normal;
        let mut push = Vector2::zeros();
        for (u, r) in returns {
            if *r < reach && u.dot(&towards_wall) > -0.2 {
                push -= u * (reach - r).powi(2);
            }
        }
        let wall_seen = push.norm() > 1e-9;
        if wall_seen {
            self.normal = push.normalize();
        }
        let n = self.normal;
        let left = !matches!(
            self.mode,
            Mode::Following {
                turn: Turn::Right,
                ..
            }
        );
        // Tangent: n turned by −90° keeps the wall on the right, by +90° on the left.
        let t = if left {
            Vector2::new(n.y, -n.x)
        } else {
            Vector2::new(-n.y, n.x)
        };
        if !wall_seen {
            // Lost the wall (round a convex corner, or a gap): move on while turning towards it.
            self.normal = rotate(&n, if left { -0.35 } else { 0.35 });
            return (t - n) * (0.5 * s.speed);
        }
        // The wall's distance: the second-smallest range (one outlier or noisy beam aside).
        let mut ranges: Vec<f64> = returns
            .iter()
            .map(|(_, r)| *r)
            .filter(|r| *r < reach)
            .collect();
        ranges.sort_by(f64::total_cmp);
        let d = ranges.get(1).or(ranges.first()).copied().unwrap_or(reach);
        // Slow down when the way along the wall closes (a concave corner): the field turns first.
        let front = returns
            .iter()
            .filter(|(u, _)| u.dot(&t) > 30f64.to_radians().cos())
            .map(|(_, r)| *r)
            .fold(f64::INFINITY, f64::min);
        let forward = s.speed * (front / s.wall_distance - 0.5).clamp(0.15, 1.0);
        let v = t * forward - n * (s.wall_gain * (d - s.wall_distance)) + keep_out(returns, s);
        clamp_norm(v, s.speed * 1.2)
    }
}

/// The side to turn to at a hit, the way TangentBug chooses (Kamon, Rivlin and Rimon 1998): the
/// boundary seen in the scan is followed from the blocking return both ways, beam by beam, to its
/// two ends T — where the next return jumps by more than `jump` m (unless the surface through the
/// last two returns explains the jump: a wall seen at a grazing angle) or gives way to two or more
/// beams without a return (one alone is taken for a dropout) — and the robot turns towards the end
/// that minimizes |p − T| + |T − goal|: left for the end at larger bearings (the obstacle then on
/// its right), right for the other.
pub fn open_side(
    scan: &Scan,
    laser: &LaserSettings,
    p: &Vector2<f64>,
    goal: &Vector2<f64>,
    blocking: usize,
    jump: f64,
) -> Turn {
    let n = scan.ranges.len();
    let full = laser.fov_deg >= 359.0;
    let dir = |i: usize| {
        let a = scan.yaw + laser.bearing(i);
        Vector2::new(a.cos(), a.sin())
    };
    let point = |i: usize| dir(i) * scan.ranges[i].unwrap_or(0.0);
    // Whether the surface through the returns of `c` and `a` reaches beam `b`'s return.
    let grazing = |c: usize, a: usize, b: usize| {
        let (qc, qa) = (point(c), point(a));
        let along = qa - qc;
        let u = dir(b);
        let det = u.x * -along.y + along.x * u.y;
        if det.abs() < 1e-12 {
            return false;
        }
        let t = (qc.x * -along.y + along.x * qc.y) / det;
        let ra = scan.ranges[a].unwrap_or(0.0);
        t > ra && scan.ranges[b].is_some_and(|rb| (t - rb).abs() < 0.1 + 0.03 * t)
    };
    // The end of the boundary from `blocking` stepping by `step` (±1), if it has one in view.
    let walk = |step: isize| -> Option<usize> {
        let at = |i: usize, k: isize| -> Option<usize> {
            let j = i as isize + k;
            if full {
                Some(j.rem_euclid(n as isize) as usize)
            } else {
                (0..n as isize).contains(&j).then_some(j as usize)
            }
        };
        let (mut prev, mut cur) = (None::<usize>, blocking);
        for _ in 0..n {
            let next = match at(cur, step) {
                Some(j) if scan.ranges[j].is_some() => j,
                Some(j) => match at(j, step) {
                    Some(k) if scan.ranges[k].is_some() => k,
                    _ => return Some(cur),
                },
                None => return Some(cur),
            };
            if next == blocking {
                return None;
            }
            let (rc, rn) = (
                scan.ranges[cur].unwrap_or(0.0),
                scan.ranges[next].unwrap_or(0.0),
            );
            if (rc - rn).abs() > jump && !prev.is_some_and(|c| grazing(c, cur, next)) {
                return Some(cur);
            }
            (prev, cur) = (Some(cur), next);
        }
        None
    };
    let cost = |end: Option<usize>| {
        end.map_or(f64::INFINITY, |e| {
            let t = p + point(e);
            (t - p).norm() + (goal - t).norm()
        })
    };
    if cost(walk(-1)) < cost(walk(1)) {
        Turn::Right
    } else {
        Turn::Left
    }
}

/// The return in the corridor `half_width` to each side of `heading`, `length` ahead, nearest
/// along it (by beam index).
fn blocking_beam(
    scan: &Scan,
    laser: &LaserSettings,
    heading: &Vector2<f64>,
    length: f64,
    half_width: f64,
) -> Option<usize> {
    scan.ranges
        .iter()
        .enumerate()
        .filter_map(|(i, r)| {
            let a = scan.yaw + laser.bearing(i);
            let q = Vector2::new(a.cos(), a.sin()) * (*r)?;
            ahead_in_corridor(&q, heading, length, half_width).map(|along| (i, along))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// Whether no return lies in the corridor `half_width` to each side of `heading`, `length` ahead.
pub fn free(
    returns: &[(Vector2<f64>, f64)],
    heading: &Vector2<f64>,
    length: f64,
    half_width: f64,
) -> bool {
    !returns
        .iter()
        .any(|(u, r)| ahead_in_corridor(&(u * *r), heading, length, half_width).is_some())
}

/// How far along `heading` the point `q` (relative to the vehicle) lies, if it is inside the
/// corridor `half_width` to each side of `heading` and `length` ahead.
fn ahead_in_corridor(
    q: &Vector2<f64>,
    heading: &Vector2<f64>,
    length: f64,
    half_width: f64,
) -> Option<f64> {
    let along = q.dot(heading);
    let across = (q.x * heading.y - q.y * heading.x).abs();
    (along > 0.0 && along < length && across < half_width).then_some(along)
}

/// `v` without its components towards returns closer than `within` m: it slides along walls
/// instead of flying into them.
pub(crate) fn slide(
    mut v: Vector2<f64>,
    returns: &[(Vector2<f64>, f64)],
    within: f64,
) -> Vector2<f64> {
    for (u, r) in returns {
        let towards = v.dot(u);
        if *r < within && towards > 0.0 {
            v -= u * towards;
        }
    }
    v
}

/// The push away from returns closer than `keep_out`.
pub(crate) fn keep_out(returns: &[(Vector2<f64>, f64)], s: &Bug2Settings) -> Vector2<f64> {
    let mut v = Vector2::zeros();
    for (u, r) in returns {
        if *r < s.keep_out {
            v -= u * (2.0 * s.wall_gain * (s.keep_out - r));
        }
    }
    v
}

fn rotate(v: &Vector2<f64>, angle: f64) -> Vector2<f64> {
    let (sn, c) = angle.sin_cos();
    Vector2::new(c * v.x - sn * v.y, sn * v.x + c * v.y)
}

fn clamp_norm(v: Vector2<f64>, max: f64) -> Vector2<f64> {
    let n = v.norm();
    if n > max { v * (max / n) } else { v }
}

#[cfg(test)]
pub(crate) mod tests {
    use nalgebra::Vector3;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::geometry::Shape;
    use crate::sensing::Section;

    /// What a kinematic BUG2 run did.
    #[derive(Debug)]
    pub(crate) struct Run {
        pub end: Step,
        pub path: f64,
        pub hits: usize,
        pub min_clearance: f64,
        pub position: Vector2<f64>,
    }

    /// BUG2 on a point that flies the commanded velocity exactly (10 Hz updates), from `start` to
    /// `goal` among `shapes` at z = 1.
    pub(crate) fn fly_kinematic(
        shapes: &[Shape],
        start: Vector2<f64>,
        goal: Vector2<f64>,
        laser: &LaserSettings,
        seed: u64,
    ) -> Run {
        let s = Bug2Settings::default();
        let section = Section::at(shapes, 1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut bug = Bug2::new(start, goal);
        let mut p = start;
        let mut run = Run {
            end: Step::Move(Vector2::zeros()),
            path: 0.0,
            hits: 0,
            min_clearance: f64::INFINITY,
            position: p,
        };
        for _ in 0..20_000 {
            let scan = laser.scan(&mut rng, &section, &p, 0.0, &[]);
            let (step, transition) = bug.update(&s, laser, &p, &scan);
            if matches!(transition, Some(Transition::Hit(_))) {
                run.hits += 1;
            }
            match step {
                Step::Move(v) => {
                    let q = p + v * 0.1;
                    run.path += (q - p).norm();
                    p = q;
                    run.min_clearance = run.min_clearance.min(section.clearance(&p));
                }
                end => {
                    run.end = end;
                    break;
                }
            }
        }
        run.position = p;
        run
    }

    pub(crate) fn wall(x0: f64, y0: f64, x1: f64, y1: f64) -> Shape {
        Shape::Box {
            min: Vector3::new(x0, y0, 0.0),
            max: Vector3::new(x1, y1, 3.0),
        }
    }

    /// A U open towards −x, its cup around (0, 0): the m-line from (−3, 0) to (4, 0) runs into it.
    pub(crate) fn u_trap() -> Vec<Shape> {
        vec![
            wall(0.8, -1.5, 1.0, 1.5),
            wall(-1.5, 1.3, 1.0, 1.5),
            wall(-1.5, -1.5, 1.0, -1.3),
        ]
    }

    #[test]
    fn at_a_door_jamb_the_turn_goes_through_the_door() {
        // A wall along y with a door from y = 0.97 to 2.27; the line to the goal clips the upper jamb.
        for mirror in [1.0, -1.0] {
            let (lo, hi) = if mirror > 0.0 {
                (0.97, 2.27)
            } else {
                (-2.27, -0.97)
            };
            let shapes = [wall(7.3, -8.0, 7.45, lo), wall(7.3, hi, 7.45, 8.0)];
            let section = Section::at(&shapes, 1.0);
            let laser = LaserSettings::default();
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            let p = Vector2::new(7.05, 1.85 * mirror);
            let goal = Vector2::new(11.7, 4.4 * mirror);
            let scan = laser.scan(&mut rng, &section, &p, 0.0, &[]);
            let heading = (goal - p).normalize();
            let blocking =
                blocking_beam(&scan, &laser, &heading, 0.8, 0.3).expect("the jamb blocks");
            let turn = open_side(&scan, &laser, &p, &goal, blocking, 0.6);
            // Up through the door, the jamb on the robot's left: it turns right; mirrored, left.
            assert_eq!(
                turn,
                if mirror > 0.0 {
                    Turn::Right
                } else {
                    Turn::Left
                }
            );
        }
    }

    #[test]
    fn a_free_line_is_flown_straight() {
        let run = fly_kinematic(
            &[],
            Vector2::zeros(),
            Vector2::new(5.0, 3.0),
            &LaserSettings::default(),
            1,
        );
        assert_eq!(run.end, Step::Reached);
        assert!(run.hits == 0 && run.path < 34f64.sqrt() + 0.01, "{run:?}");
    }

    #[test]
    fn a_convex_obstacle_is_followed_round_and_left_at_the_m_line() {
        let block = [wall(1.0, -1.0, 3.0, 1.5)];
        for turn_seed in 0..3 {
            let run = fly_kinematic(
                &block,
                Vector2::zeros(),
                Vector2::new(5.0, 0.0),
                &LaserSettings::default(),
                turn_seed,
            );
            assert_eq!(run.end, Step::Reached, "{run:?}");
            assert_eq!(run.hits, 1);
            assert!(run.min_clearance > 0.3, "{run:?}");
            // Round the 2 m × 2.5 m block: longer than the line, far shorter than its perimeter twice.
            assert!(run.path > 6.0 && run.path < 12.0, "{run:?}");
        }
    }

    #[test]
    fn the_u_trap_is_escaped() {
        let run = fly_kinematic(
            &u_trap(),
            Vector2::new(-0.5, 0.0),
            Vector2::new(4.0, 0.0),
            &LaserSettings::default(),
            3,
        );
        assert_eq!(run.end, Step::Reached, "{run:?}");
        assert!(run.min_clearance > 0.3, "{run:?}");
    }

    #[test]
    fn an_enclosed_goal_is_reported_unreachable() {
        let room = [
            wall(2.0, -2.0, 2.2, 2.0),
            wall(5.8, -2.0, 6.0, 2.0),
            wall(2.0, -2.0, 6.0, -1.8),
            wall(2.0, 1.8, 6.0, 2.0),
        ];
        let run = fly_kinematic(
            &room,
            Vector2::zeros(),
            Vector2::new(4.0, 0.0),
            &LaserSettings::default(),
            5,
        );
        assert!(matches!(run.end, Step::Unreachable { .. }), "{run:?}");
        assert!(run.min_clearance > 0.3, "{run:?}");
        // Round the room (about 4.4 m a side at d₀ out) once each way, not more.
        assert!(run.path < 45.0, "{run:?}");
    }

    #[test]
    fn noise_and_dropouts_leave_the_trap_escapable() {
        let laser = LaserSettings {
            sigma: 0.05,
            dropout: 0.05,
            ..LaserSettings::default()
        };
        for seed in 0..10 {
            let run = fly_kinematic(
                &u_trap(),
                Vector2::new(-0.5, 0.0),
                Vector2::new(4.0, 0.0),
                &laser,
                seed,
            );
            assert_eq!(run.end, Step::Reached, "seed {seed}: {run:?}");
            assert!(run.min_clearance > 0.2, "seed {seed}: {run:?}");
        }
    }

    #[test]
    fn memory_does_not_grow_with_the_building() {
        const { assert!(Bug2::MEMORY_BYTES <= 128) };
    }
}
