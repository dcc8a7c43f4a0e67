//! Safe-interval path planning (Phillips & Likhachev, "SIPP: Safe Interval Path Planning for Dynamic
//! Environments", ICRA 2011) over a graph of free space against the other agents' committed motions:
//! each vertex's time splits into safe intervals (no other agent within separation), and A* searches
//! (vertex, safe interval) states for the earliest arrival, waiting at vertices where waiting is safe.
//! So an agent plans around moving agents — a detour, or a wait part-way — instead of only delaying
//! its start. Edges are flown rest to rest by the minimum-jerk profile, exactly as the plan times them.

use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use nalgebra::Vector3;

use super::spacetime::Occupancy;
use super::timing::{Piece, TimingLimits, Trajectory, min_jerk_duration};

/// A graph of free space: vertex positions and directed edges (compressed rows).
#[derive(Debug, Clone, Default)]
pub struct SpaceGraph {
    positions: Vec<Vector3<f64>>,
    offsets: Vec<u32>,
    targets: Vec<u32>,
}

impl SpaceGraph {
    /// The graph over `positions` with `edges` (a, b): a → b; edges naming no vertex are dropped.
    pub fn new(positions: Vec<Vector3<f64>>, edges: &[(usize, usize)]) -> Self {
        let n = positions.len();
        let mut sorted: Vec<(usize, usize)> = edges
            .iter()
            .copied()
            .filter(|&(a, b)| a < n && b < n && a != b)
            .collect();
        sorted.sort_unstable();
        sorted.dedup();
        let mut offsets = vec![0u32; n + 1];
        for &(a, _) in &sorted {
            offsets[a + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        let targets = sorted.iter().map(|&(_, b)| b as u32).collect();
        Self {
            positions,
            offsets,
            targets,
        }
    }

    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    pub fn position(&self, v: usize) -> Vector3<f64> {
        self.positions[v]
    }

    /// The vertices an edge from `v` leads to.
    pub fn neighbours(&self, v: usize) -> impl Iterator<Item = usize> + '_ {
        let (a, b) = (self.offsets[v] as usize, self.offsets[v + 1] as usize);
        self.targets[a..b].iter().map(|&t| t as usize)
    }
}

/// One search: from `start` (hovering there from `t0`, joined to the graph by edges to
/// `start_vertices`) to `goal` (joined from `goal_vertices`), where the agent then stays.
pub struct SippQuery<'a> {
    /// m.
    pub start: Vector3<f64>,
    pub start_vertices: &'a [usize],
    /// m.
    pub goal: Vector3<f64>,
    pub goal_vertices: &'a [usize],
    /// s.
    pub t0: f64,
    /// The agent's safety radius and the separation margin, m.
    pub radius: f64,
    pub margin: f64,
    pub limits: TimingLimits,
    /// Resolution of the safety checks along time, s.
    pub dt: f64,
    /// Departure times tried on an edge, every `wait_step` s.
    pub wait_step: f64,
    /// Latest arrival considered, s after `t0`.
    pub horizon: f64,
    /// Whether the straight edge a → b may be flown (free space, keep-outs).
    pub edge_ok: &'a dyn Fn(&Vector3<f64>, &Vector3<f64>) -> bool,
    /// States expanded before giving up.
    pub max_expansions: usize,
}

/// How a search ended.
#[derive(Debug, Clone, PartialEq)]
pub enum SippOutcome {
    /// The trajectory (holds and rest-to-rest edges from `t0`, ending at the goal) and the vertices
    /// it passes (start and goal included).
    Found {
        trajectory: Trajectory,
        waypoints: Vec<Vector3<f64>>,
    },
    /// No arrival at the goal that stays safe for ever within the horizon and the expansion budget.
    NoPlan { expansions: usize },
}

/// Room for the sampling of the safety checks, m, added to every separation.
const SAMPLING_SLACK_M: f64 = 0.02;

/// A search state: a vertex and the index of one of its safe intervals.
type State = (usize, usize);

/// Vertex ids of the search: the graph's, then the start and the goal.
#[derive(Debug, Clone, Copy)]
struct Ends {
    start: usize,
    goal: usize,
}

/// A search state: vertex and safe interval index, with its earliest arrival.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    f: f64,
    g: f64,
    vertex: usize,
    interval: usize,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // A max-heap: the smallest f first, then the smallest g, then the vertex (determinism).
        other
            .f
            .total_cmp(&self.f)
            .then(other.g.total_cmp(&self.g))
            .then(other.vertex.cmp(&self.vertex))
            .then(other.interval.cmp(&self.interval))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// The others that can come near a point or a segment: an axis-aligned box of each one's motion
/// from `t0` on, and its fastest speed.
struct Obstacles<'a> {
    others: &'a [Occupancy],
    boxes: Vec<(Vector3<f64>, Vector3<f64>)>,
    speeds: Vec<f64>,
    /// The separation kept from each: the agents' radii, the margin and the sampling's slack, or
    /// less for one already nearer at the start (as [`super::first_conflict`] counts it).
    needs: Vec<f64>,
    /// When every other motion has come to rest, s.
    settled: f64,
}

impl<'a> Obstacles<'a> {
    fn new(others: &'a [Occupancy], q: &SippQuery) -> Self {
        let t0 = q.t0;
        let boxes = others
            .iter()
            .map(|o| {
                let from = o
                    .samples
                    .partition_point(|(t, _)| *t < t0)
                    .saturating_sub(1);
                o.samples[from..].iter().fold(
                    (
                        Vector3::repeat(f64::INFINITY),
                        Vector3::repeat(f64::NEG_INFINITY),
                    ),
                    |(lo, hi), (_, p)| (lo.inf(p), hi.sup(p)),
                )
            })
            .collect();
        let settled = others.iter().map(Occupancy::end_time).fold(t0, f64::max);
        Self {
            others,
            boxes,
            speeds: others.iter().map(Occupancy::max_speed).collect(),
            needs: others
                .iter()
                .map(|o| {
                    let nominal = q.radius + o.radius + q.margin + SAMPLING_SLACK_M;
                    nominal.min((o.position_at(t0) - q.start).norm() - 1e-6)
                })
                .collect(),
            settled,
        }
    }

    /// The others whose box comes within their separation of the box `lo`–`hi`.
    fn near(&self, lo: Vector3<f64>, hi: Vector3<f64>) -> Vec<usize> {
        (0..self.others.len())
            .filter(|&k| {
                let need = self.needs[k];
                let (blo, bhi) = self.boxes[k];
                (0..3).all(|i| blo[i] - need <= hi[i] && lo[i] <= bhi[i] + need)
            })
            .collect()
    }

    /// The checked instants `first..=last` (instant i at `time(i)`) at which `path(t)` comes within
    /// separation of other `k`, as runs of instants. An instant found clear by a gap skips the next
    /// ones the gap rules out: between two instants `path` moves at most `own_speed`·dt and the other
    /// at most its fastest speed times dt (the skip `first_conflict` makes).
    #[allow(clippy::too_many_arguments)]
    fn too_close(
        &self,
        k: usize,
        path: &dyn Fn(f64) -> Vector3<f64>,
        own_speed: f64,
        steps: usize,
        time: &dyn Fn(usize) -> f64,
        q: &SippQuery,
        out: &mut Vec<(usize, usize)>,
    ) {
        let o = &self.others[k];
        let need = self.needs[k];
        let closing = (own_speed + self.speeds[k]) * q.dt;
        let mut i = 0;
        while i <= steps {
            let t = time(i);
            let gap = (o.position_at(t) - path(t)).norm() - need;
            if gap < 0.0 {
                match out.last_mut() {
                    Some((_, b)) if *b + 1 == i => *b = i,
                    _ => out.push((i, i)),
                }
                i += 1;
            } else if closing > 0.0 {
                i += 1 + (gap / closing).floor().min(steps as f64) as usize;
            } else {
                break;
            }
        }
    }
}

/// Runs of instants merged into disjoint sorted runs.
fn merged(mut runs: Vec<(usize, usize)>) -> Vec<(usize, usize)> {
    runs.sort_unstable();
    let mut out: Vec<(usize, usize)> = Vec::with_capacity(runs.len());
    for (a, b) in runs {
        match out.last_mut() {
            Some((_, e)) if a <= *e + 1 => *e = (*e).max(b),
            _ => out.push((a, b)),
        }
    }
    out
}

/// The safe intervals of a point from `t0` to the horizon: maximal runs of safe checked instants;
/// the last is open (`f64::INFINITY`) when the point stays safe once everyone has come to rest.
fn safe_intervals(
    p: &Vector3<f64>,
    obstacles: &Obstacles,
    q: &SippQuery,
    horizon_end: f64,
) -> Vec<(f64, f64)> {
    let near = obstacles.near(*p, *p);
    let last_checked = obstacles.settled.min(horizon_end);
    let steps = ((last_checked - q.t0) / q.dt).ceil().max(0.0) as usize;
    let time = |i: usize| (q.t0 + i as f64 * q.dt).min(last_checked);
    let mut runs = Vec::new();
    for &k in &near {
        let mut own = Vec::new();
        obstacles.too_close(k, &|_| *p, 0.0, steps, &time, q, &mut own);
        runs.extend(own);
    }
    let mut out = Vec::new();
    let mut from = 0usize;
    for (a, b) in merged(runs) {
        if a > from {
            out.push((time(from), time(a - 1)));
        }
        from = b + 1;
    }
    if from <= steps {
        // Past `settled` nothing moves: safe at rest means safe for ever (within the horizon's
        // knowledge when it cuts the motions short).
        let end = if obstacles.settled <= horizon_end {
            f64::INFINITY
        } else {
            horizon_end
        };
        out.push((time(from), end));
    }
    out
}

/// The edge a → b flown rest to rest from `depart` is clear of the others while it is flown.
fn edge_clear(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    depart: f64,
    duration: f64,
    near: &[usize],
    obstacles: &Obstacles,
    q: &SippQuery,
) -> bool {
    if near.is_empty() {
        return true;
    }
    let piece = Trajectory {
        pieces: vec![Piece {
            from: *a,
            to: *b,
            start: depart,
            duration,
            nodes: None,
        }],
    };
    let steps = (duration / q.dt).ceil() as usize;
    let time = |i: usize| (depart + i as f64 * q.dt).min(depart + duration);
    let own_speed = piece.speed_bound();
    let path = |t: f64| piece.at(t).position;
    let mut runs = Vec::new();
    near.iter().all(|&k| {
        obstacles.too_close(k, &path, own_speed, steps, &time, q, &mut runs);
        runs.is_empty()
    })
}

/// The earliest arrival at `goal` that stays safe for ever, searching (vertex, safe interval) states.
pub fn plan(graph: &SpaceGraph, q: &SippQuery, others: &[Occupancy]) -> SippOutcome {
    let n = graph.len();
    let ends = Ends {
        start: n,
        goal: n + 1,
    };
    let position = |v: usize| match v {
        v if v == ends.start => q.start,
        v if v == ends.goal => q.goal,
        v => graph.position(v),
    };
    let successors = |v: usize| -> Vec<usize> {
        let mut out: Vec<usize> = if v == ends.start {
            q.start_vertices.to_vec()
        } else if v == ends.goal {
            Vec::new()
        } else {
            graph.neighbours(v).collect()
        };
        let joined = |v: usize| q.goal_vertices.contains(&v);
        if joined(v) || v == ends.start && q.start_vertices.iter().any(|&s| joined(s)) {
            out.push(ends.goal);
        }
        out
    };
    let obstacles = Obstacles::new(others, q);
    let horizon_end = q.t0 + q.horizon;
    let speed = q.limits.max_speed.max(1e-9);
    let h = |v: usize| (position(v) - q.goal).norm() / speed;
    let mut intervals: HashMap<usize, Vec<(f64, f64)>> = HashMap::new();
    let mut intervals_of = |v: usize| -> Vec<(f64, f64)> {
        intervals
            .entry(v)
            .or_insert_with(|| safe_intervals(&position(v), &obstacles, q, horizon_end))
            .clone()
    };
    // A goal never free for good (someone rests there) has no plan: say so before searching.
    if intervals_of(ends.goal)
        .last()
        .is_none_or(|(_, b)| b.is_finite())
    {
        return SippOutcome::NoPlan { expansions: 0 };
    }
    let start_intervals = intervals_of(ends.start);
    let Some(&(a, _)) = start_intervals.first().filter(|(a, _)| *a <= q.t0 + 1e-9) else {
        return SippOutcome::NoPlan { expansions: 0 };
    };
    let mut best: HashMap<(usize, usize), f64> = HashMap::new();
    // (vertex, interval) → (parent state, departure from the parent, arrival here).
    let mut parent: HashMap<State, (State, f64)> = HashMap::new();
    let mut open = BinaryHeap::new();
    best.insert((ends.start, 0), a.max(q.t0));
    open.push(Open {
        f: q.t0 + h(ends.start),
        g: q.t0,
        vertex: ends.start,
        interval: 0,
    });
    let mut expansions = 0;
    while let Some(state) = open.pop() {
        let key = (state.vertex, state.interval);
        if best.get(&key).is_some_and(|&g| g < state.g - 1e-12) {
            continue;
        }
        if state.vertex == ends.goal {
            return found(ends, key, &parent, &position, q, state.g);
        }
        expansions += 1;
        if expansions > q.max_expansions {
            break;
        }
        let here_end = intervals_of(state.vertex)[state.interval].1;
        let from = position(state.vertex);
        for v in successors(state.vertex) {
            let to = position(v);
            let length = (to - from).norm();
            // The start's and the goal's attachments may coincide with their vertex.
            if length > 1e-9 && !(q.edge_ok)(&from, &to) {
                continue;
            }
            let duration = if length > 1e-9 {
                min_jerk_duration(length, &q.limits)
            } else {
                0.0
            };
            let lo_box = from.inf(&to);
            let hi_box = from.sup(&to);
            let near = obstacles.near(lo_box, hi_box);
            for (k, &(ia, ib)) in intervals_of(v).iter().enumerate() {
                // The agent stays at its goal: only an arrival safe for ever ends the search.
                if v == ends.goal && ib.is_finite() {
                    continue;
                }
                // Departures from here while here is safe, arriving while there is safe.
                let earliest = state.g.max(ia - duration);
                let latest = here_end.min(ib - duration).min(horizon_end);
                if earliest > latest + 1e-9 {
                    continue;
                }
                let mut depart = earliest;
                let arrival = loop {
                    if depart > latest + 1e-9 {
                        break None;
                    }
                    if edge_clear(&from, &to, depart, duration, &near, &obstacles, q) {
                        break Some(depart + duration);
                    }
                    depart += q.wait_step;
                };
                let Some(arrival) = arrival else { continue };
                let next = (v, k);
                if best.get(&next).is_none_or(|&g| arrival < g - 1e-12) {
                    best.insert(next, arrival);
                    parent.insert(next, (key, depart));
                    open.push(Open {
                        f: arrival + h(v),
                        g: arrival,
                        vertex: v,
                        interval: k,
                    });
                }
            }
        }
    }
    SippOutcome::NoPlan { expansions }
}

/// The trajectory of the state `at` (the goal), from the parents' departures.
fn found(
    ends: Ends,
    at: State,
    parent: &HashMap<State, (State, f64)>,
    position: &dyn Fn(usize) -> Vector3<f64>,
    q: &SippQuery,
    arrival: f64,
) -> SippOutcome {
    // (vertex, departure from it), back to front.
    let mut legs: Vec<(usize, f64)> = Vec::new();
    let mut key = at;
    while let Some(&(prev, depart)) = parent.get(&key) {
        legs.push((prev.0, depart));
        key = prev;
        if prev.0 == ends.start {
            break;
        }
    }
    legs.reverse();
    let mut pieces = Vec::new();
    let mut t = q.t0;
    let mut waypoints = Vec::new();
    for (i, &(v, depart)) in legs.iter().enumerate() {
        let from = position(v);
        let to = position(legs.get(i + 1).map_or(ends.goal, |l| l.0));
        if waypoints.last() != Some(&from) {
            waypoints.push(from);
        }
        if depart > t + 1e-12 {
            pieces.push(Piece {
                from,
                to: from,
                start: t,
                duration: depart - t,
                nodes: None,
            });
        }
        let length = (to - from).norm();
        if length <= 1e-9 {
            t = t.max(depart);
            continue;
        }
        let duration = min_jerk_duration(length, &q.limits);
        pieces.push(Piece {
            from,
            to,
            start: depart,
            duration,
            nodes: None,
        });
        t = depart + duration;
    }
    if waypoints.last() != Some(&q.goal) {
        waypoints.push(q.goal);
    }
    debug_assert!((t - arrival).abs() < 1e-6, "{t} {arrival}");
    if pieces.is_empty() {
        return SippOutcome::Found {
            trajectory: Trajectory::hold(q.goal, q.t0, 0.0),
            waypoints,
        };
    }
    SippOutcome::Found {
        trajectory: Trajectory { pieces },
        waypoints,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::first_conflict;

    /// A grid of `w` × `h` vertices 1 m apart at z = 1, 4-connected.
    fn grid(w: usize, h: usize) -> SpaceGraph {
        let at = |i: usize, j: usize| j * w + i;
        let positions = (0..h)
            .flat_map(|j| (0..w).map(move |i| Vector3::new(i as f64, j as f64, 1.0)))
            .collect();
        let mut edges = Vec::new();
        for j in 0..h {
            for i in 0..w {
                if i + 1 < w {
                    edges.push((at(i, j), at(i + 1, j)));
                    edges.push((at(i + 1, j), at(i, j)));
                }
                if j + 1 < h {
                    edges.push((at(i, j), at(i, j + 1)));
                    edges.push((at(i, j + 1), at(i, j)));
                }
            }
        }
        SpaceGraph::new(positions, &edges)
    }

    /// From vertex `from[0]` to vertex `to[0]`.
    fn query<'a>(
        g: &SpaceGraph,
        from: &'a [usize],
        to: &'a [usize],
        edge_ok: &'a dyn Fn(&Vector3<f64>, &Vector3<f64>) -> bool,
    ) -> SippQuery<'a> {
        SippQuery {
            start: g.position(from[0]),
            start_vertices: from,
            goal: g.position(to[0]),
            goal_vertices: to,
            t0: 0.0,
            radius: 0.1,
            margin: 0.05,
            limits: TimingLimits {
                max_speed: 1.0,
                max_acceleration: 2.0,
            },
            dt: 0.05,
            wait_step: 0.1,
            horizon: 60.0,
            edge_ok,
            max_expansions: 10_000,
        }
    }

    fn parked(agent: usize, at: Vector3<f64>) -> Occupancy {
        Occupancy {
            agent,
            radius: 0.1,
            samples: vec![(0.0, at)],
        }
    }

    fn found(outcome: SippOutcome) -> (Trajectory, Vec<Vector3<f64>>) {
        match outcome {
            SippOutcome::Found {
                trajectory,
                waypoints,
            } => (trajectory, waypoints),
            other => panic!("expected a plan, got {other:?}"),
        }
    }

    #[test]
    fn with_nobody_around_it_flies_a_shortest_path_at_once() {
        let g = grid(5, 3);
        let ok = |_: &Vector3<f64>, _: &Vector3<f64>| true;
        let (t, waypoints) = found(plan(&g, &query(&g, &[0], &[4], &ok), &[]));
        assert_eq!(waypoints.first(), Some(&g.position(0)));
        assert_eq!(waypoints.last(), Some(&g.position(4)));
        // Four unit edges rest to rest, no wait.
        let unit = min_jerk_duration(1.0, &query(&g, &[0], &[4], &ok).limits);
        assert!((t.end_time() - 4.0 * unit).abs() < 1e-9, "{}", t.end_time());
        assert!(t.pieces.iter().all(|p| p.from != p.to));
    }

    #[test]
    fn an_agent_parked_on_the_straight_way_is_flown_around() {
        let g = grid(5, 3);
        let ok = |_: &Vector3<f64>, _: &Vector3<f64>| true;
        let blocker = parked(1, g.position(2));
        let q = query(&g, &[0], &[4], &ok);
        let (t, waypoints) = found(plan(&g, &q, std::slice::from_ref(&blocker)));
        assert!(!waypoints.contains(&g.position(2)));
        assert!(first_conflict(&t, 0.1, &[blocker], 0.05, 0.01).is_none());
    }

    #[test]
    fn a_crossing_agent_is_waited_for_part_way_or_flown_around() {
        // Another agent flies down the column x = 2, through the row when the agent would reach
        // it, then leaves for good: on a single row the only way is to wait part-way.
        let g = grid(5, 1);
        let ok = |_: &Vector3<f64>, _: &Vector3<f64>| true;
        let q = query(&g, &[0], &[4], &ok);
        let at_middle = 2.0 * min_jerk_duration(1.0, &q.limits);
        let crossing = Occupancy {
            agent: 1,
            radius: 0.1,
            samples: (0..=40)
                .map(|k| {
                    let t = f64::from(k) * 0.1;
                    (at_middle - 2.0 + t, Vector3::new(2.0, 2.0 - t, 1.0))
                })
                .collect(),
        };
        let others = std::slice::from_ref(&crossing);
        let edge_by_edge = Trajectory::rest_to_rest(
            &(0..5).map(|v| g.position(v)).collect::<Vec<_>>(),
            0.0,
            &q.limits,
        );
        assert!(first_conflict(&edge_by_edge, 0.1, others, 0.05, 0.01).is_some());
        let (t, _) = found(plan(&g, &q, others));
        assert!(first_conflict(&t, 0.1, others, 0.05, 0.01).is_none());
        assert!(
            t.pieces.iter().any(|p| p.from == p.to && p.duration > 0.0),
            "a wait"
        );
        assert!(t.end_time() > edge_by_edge.end_time());
    }

    #[test]
    fn a_goal_taken_for_ever_has_no_plan() {
        let g = grid(3, 3);
        let ok = |_: &Vector3<f64>, _: &Vector3<f64>| true;
        let q = query(&g, &[0], &[8], &ok);
        assert!(matches!(
            plan(&g, &q, &[parked(1, g.position(8))]),
            SippOutcome::NoPlan { .. }
        ));
    }

    #[test]
    fn edges_refused_by_the_caller_are_never_flown() {
        let g = grid(3, 2);
        // The edge 1 → 2 (along y = 0) is a wall: the way goes over the second row.
        let ok =
            |a: &Vector3<f64>, b: &Vector3<f64>| !(a.y == 0.0 && b.y == 0.0 && a.x.max(b.x) == 2.0);
        let (_, waypoints) = found(plan(&g, &query(&g, &[0], &[2], &ok), &[]));
        assert!(waypoints.contains(&g.position(5)), "{waypoints:?}");
    }

    /// Random crowds on a grid, fixed seeds: whatever is found is conflict-free by the independent
    /// checker, and found whenever the goal is free for ever and nobody ever moves (brute force:
    /// then a path exists iff the static graph connects start and goal).
    #[test]
    fn plans_are_conflict_free_and_found_when_a_static_path_exists() {
        use rand::{RngExt, SeedableRng};
        let g = grid(6, 6);
        let ok = |_: &Vector3<f64>, _: &Vector3<f64>| true;
        let (mut planned, mut refused) = (0, 0);
        for seed in 0..40u64 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let (from, to) = (rng.random_range(0..36usize), rng.random_range(0..36usize));
            let moving = seed % 2 == 0;
            let others: Vec<Occupancy> = (0..6)
                .map(|k| {
                    let a = g.position(rng.random_range(0..36usize));
                    let b = g.position(rng.random_range(0..36usize));
                    let samples = if moving {
                        (0..=50)
                            .map(|s| {
                                let w = f64::from(s) / 50.0;
                                (w * 8.0, a + (b - a) * w)
                            })
                            .collect()
                    } else {
                        vec![(0.0, a)]
                    };
                    Occupancy {
                        agent: k + 1,
                        radius: 0.1,
                        samples,
                    }
                })
                .filter(|o| {
                    let p = o.samples[0].1;
                    (p - g.position(from)).norm() > 0.5
                })
                .collect();
            let (from_at, to_at) = ([from], [to]);
            let q = query(&g, &from_at, &to_at, &ok);
            match plan(&g, &q, &others) {
                SippOutcome::Found { trajectory, .. } => {
                    planned += 1;
                    assert!(
                        first_conflict(&trajectory, 0.1, &others, 0.05, 0.01).is_none(),
                        "seed {seed}"
                    );
                    assert!((trajectory.end_position() - g.position(to)).norm() < 1e-9);
                }
                SippOutcome::NoPlan { .. } if !moving => {
                    refused += 1;
                    // Brute force: breadth-first search over the vertices no one sits on.
                    let taken = |v: usize| {
                        others
                            .iter()
                            .any(|o| (o.samples[0].1 - g.position(v)).norm() < 0.5)
                    };
                    let mut seen = [false; 36];
                    let mut queue = vec![from];
                    seen[from] = true;
                    while let Some(v) = queue.pop() {
                        for w in g.neighbours(v) {
                            if !seen[w] && !taken(w) {
                                seen[w] = true;
                                queue.push(w);
                            }
                        }
                    }
                    assert!(!seen[to] || taken(to), "seed {seed}: a static path exists");
                }
                SippOutcome::NoPlan { .. } => refused += 1,
            }
        }
        // Both answers occur, so the checks above mean something.
        assert!(
            planned >= 20 && refused >= 2,
            "{planned} planned, {refused} refused"
        );
    }
}
