//! Time parametrization of a geometric path: each straight piece of the polyline flown rest to rest with
//! the minimum-jerk profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (Flash & Hogan 1985), which is C² — position,
//! velocity and acceleration are continuous, so the geometric controller can track it — and stays on the
//! validated polyline exactly (no corner cutting, so BiTRRT's collision guarantee carries over). Holds
//! (hovers) can be appended. This is the executive's trajectory when no DMOC solution is available; a
//! DMOC solution is a piece that follows its nodes ([`NodeMotion`]).

use std::sync::Arc;

use nalgebra::Vector3;

/// Peak speed of the minimum-jerk profile over length L and duration T is 1.875 L / T.
const PEAK_SPEED_FACTOR: f64 = 1.875;
/// Peak acceleration of the profile is 10/√3 · L / T² ≈ 5.7735 L / T².
const PEAK_ACCEL_FACTOR: f64 = 5.773_502_691_896_258;

/// Limits used to allot time to each piece.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingLimits {
    /// Peak speed along a piece, m/s. Default 1.
    pub max_speed: f64,
    /// Peak acceleration along a piece, m/s². Default 2.
    pub max_acceleration: f64,
}

impl Default for TimingLimits {
    fn default() -> Self {
        Self {
            max_speed: 1.0,
            max_acceleration: 2.0,
        }
    }
}

/// Total duration of one minimum-jerk piece of `length` m within `limits`, s.
pub fn min_jerk_duration(length: f64, limits: &TimingLimits) -> f64 {
    (PEAK_SPEED_FACTOR * length / limits.max_speed)
        .max((PEAK_ACCEL_FACTOR * length / limits.max_acceleration).sqrt())
}

/// The minimum-jerk profile s(τ) on [0, 1] and its first two derivatives in τ.
pub fn min_jerk_profile(tau: f64) -> (f64, f64, f64) {
    let tau = tau.clamp(0.0, 1.0);
    let (tau2, tau3) = (tau * tau, tau * tau * tau);
    (
        tau3 * (10.0 - 15.0 * tau + 6.0 * tau2),
        30.0 * tau2 * (1.0 - tau) * (1.0 - tau),
        60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau),
    )
}

/// A motion through nodes p_0…p_N spaced `step` seconds apart (a DMOC solution), interpolated by
/// cubic Hermite splines with Catmull–Rom tangents (p_{k+1} − p_{k−1}) / 2h and zero tangents at both
/// ends, so it starts and ends at rest: C¹ position, bounded acceleration.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeMotion {
    /// s.
    pub step: f64,
    pub positions: Vec<Vector3<f64>>,
    tangents: Vec<Vector3<f64>>,
}

impl NodeMotion {
    /// The motion through `positions` (at least two), `step` seconds apart.
    pub fn new(step: f64, positions: Vec<Vector3<f64>>) -> Self {
        let n = positions.len();
        let tangents = (0..n)
            .map(|k| {
                if k == 0 || k + 1 >= n {
                    Vector3::zeros()
                } else {
                    (positions[k + 1] - positions[k - 1]) / (2.0 * step)
                }
            })
            .collect();
        Self {
            step,
            positions,
            tangents,
        }
    }

    pub fn duration(&self) -> f64 {
        self.step * self.positions.len().saturating_sub(1) as f64
    }

    /// The flat state `t` seconds after the start (clamped to the motion).
    pub fn at(&self, t: f64) -> FlatState {
        let n = self.positions.len();
        if n < 2 || t <= 0.0 || t >= self.duration() {
            let p = if t <= 0.0 || n == 0 {
                self.positions.first()
            } else {
                self.positions.last()
            };
            return FlatState {
                position: p.copied().unwrap_or_else(Vector3::zeros),
                velocity: Vector3::zeros(),
                acceleration: Vector3::zeros(),
            };
        }
        let h = self.step;
        let k = ((t / h).floor() as usize).min(n - 2);
        let tau = (t - k as f64 * h) / h;
        let (p0, p1) = (self.positions[k], self.positions[k + 1]);
        let (m0, m1) = (self.tangents[k] * h, self.tangents[k + 1] * h);
        let (t2, t3) = (tau * tau, tau * tau * tau);
        let position = p0 * (2.0 * t3 - 3.0 * t2 + 1.0)
            + m0 * (t3 - 2.0 * t2 + tau)
            + p1 * (-2.0 * t3 + 3.0 * t2)
            + m1 * (t3 - t2);
        let velocity = (p0 * (6.0 * t2 - 6.0 * tau)
            + m0 * (3.0 * t2 - 4.0 * tau + 1.0)
            + p1 * (-6.0 * t2 + 6.0 * tau)
            + m1 * (3.0 * t2 - 2.0 * tau))
            / h;
        let acceleration = (p0 * (12.0 * tau - 6.0)
            + m0 * (6.0 * tau - 4.0)
            + p1 * (6.0 - 12.0 * tau)
            + m1 * (6.0 * tau - 2.0))
            / (h * h);
        FlatState {
            position,
            velocity,
            acceleration,
        }
    }

    /// An upper bound on the speed anywhere on the motion, m/s: on each interval the velocity is a
    /// quadratic Bézier curve with control points T_k, 3(p_{k+1} − p_k)/h − T_k − T_{k+1}, T_{k+1}
    /// (T the tangents), so it lies in their convex hull.
    pub fn speed_bound(&self) -> f64 {
        (0..self.positions.len().saturating_sub(1))
            .map(|k| {
                let (t0, t1) = (self.tangents[k], self.tangents[k + 1]);
                let middle =
                    (self.positions[k + 1] - self.positions[k]) * (3.0 / self.step) - t0 - t1;
                t0.norm().max(middle.norm()).max(t1.norm())
            })
            .fold(0.0, f64::max)
    }

    /// Length of the node polyline, m.
    pub fn length(&self) -> f64 {
        self.positions
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .sum()
    }
}

/// One piece: from `from` to `to` over [`start`, `start + duration`] (a hold when `from == to`), by
/// the minimum-jerk profile along the straight line, or along `nodes` when it has them.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    pub from: Vector3<f64>,
    pub to: Vector3<f64>,
    /// s.
    pub start: f64,
    /// s.
    pub duration: f64,
    pub nodes: Option<Arc<NodeMotion>>,
}

/// Position, velocity and acceleration at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatState {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub acceleration: Vector3<f64>,
}

/// A time-parametrized path; before its start and after its end it holds its first and last point.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub pieces: Vec<Piece>,
}

impl Trajectory {
    /// A hover at `p` starting at `t`, lasting `duration` seconds.
    pub fn hold(p: Vector3<f64>, t: f64, duration: f64) -> Self {
        Self {
            pieces: vec![Piece {
                from: p,
                to: p,
                start: t,
                duration: duration.max(0.0),
                nodes: None,
            }],
        }
    }

    /// `path` (at least one point) flown rest to rest piece by piece from time `t0`.
    pub fn rest_to_rest(path: &[Vector3<f64>], t0: f64, limits: &TimingLimits) -> Self {
        let mut pieces = Vec::with_capacity(path.len());
        let mut t = t0;
        for w in path.windows(2) {
            let length = (w[1] - w[0]).norm();
            if length < 1e-9 {
                continue;
            }
            let duration = min_jerk_duration(length, limits);
            pieces.push(Piece {
                from: w[0],
                to: w[1],
                start: t,
                duration,
                nodes: None,
            });
            t += duration;
        }
        if pieces.is_empty() {
            let p = path.first().copied().unwrap_or_else(Vector3::zeros);
            return Self::hold(p, t0, 0.0);
        }
        Self { pieces }
    }

    /// `motion` flown from time `t0`.
    pub fn along(motion: Arc<NodeMotion>, t0: f64) -> Self {
        let from = motion
            .positions
            .first()
            .copied()
            .unwrap_or_else(Vector3::zeros);
        let to = motion.positions.last().copied().unwrap_or(from);
        Self {
            pieces: vec![Piece {
                from,
                to,
                start: t0,
                duration: motion.duration(),
                nodes: Some(motion),
            }],
        }
    }

    /// Appends a hover of `duration` seconds at the end point.
    pub fn then_hold(mut self, duration: f64) -> Self {
        let (end, t) = (self.end_position(), self.end_time());
        self.pieces.push(Piece {
            from: end,
            to: end,
            start: t,
            duration: duration.max(0.0),
            nodes: None,
        });
        self
    }

    pub fn start_time(&self) -> f64 {
        self.pieces.first().map_or(0.0, |p| p.start)
    }

    pub fn end_time(&self) -> f64 {
        self.pieces.last().map_or(0.0, |p| p.start + p.duration)
    }

    pub fn start_position(&self) -> Vector3<f64> {
        self.pieces.first().map_or_else(Vector3::zeros, |p| p.from)
    }

    pub fn end_position(&self) -> Vector3<f64> {
        self.pieces.last().map_or_else(Vector3::zeros, |p| p.to)
    }

    /// Length of the path, m.
    pub fn length(&self) -> f64 {
        self.pieces
            .iter()
            .map(|p| {
                p.nodes
                    .as_ref()
                    .map_or((p.to - p.from).norm(), |m| m.length())
            })
            .sum()
    }

    /// An upper bound on the speed at any instant, m/s: a minimum-jerk piece peaks at 1.875 L / T;
    /// infinite if consecutive pieces do not meet.
    pub fn speed_bound(&self) -> f64 {
        let jump = self.pieces.windows(2).any(|w| w[0].to != w[1].from);
        if jump {
            return f64::INFINITY;
        }
        self.pieces
            .iter()
            .map(|p| match &p.nodes {
                Some(m) => m.speed_bound(),
                None if p.duration > 0.0 && p.from != p.to => {
                    PEAK_SPEED_FACTOR * (p.to - p.from).norm() / p.duration
                }
                None => 0.0,
            })
            .fold(0.0, f64::max)
    }

    /// The flat state at time `t`.
    pub fn at(&self, t: f64) -> FlatState {
        let rest = |p: Vector3<f64>| FlatState {
            position: p,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        };
        if t <= self.start_time() {
            return rest(self.start_position());
        }
        // Pieces are few (a smoothed BiTRRT path has a handful of corners): a linear scan is enough.
        let Some(piece) = self.pieces.iter().find(|p| t < p.start + p.duration) else {
            return rest(self.end_position());
        };
        if let Some(m) = &piece.nodes {
            return m.at(t - piece.start);
        }
        if piece.duration <= 0.0 || piece.from == piece.to {
            return rest(piece.from);
        }
        let (s, ds, dds) = min_jerk_profile((t - piece.start) / piece.duration);
        let (ds, dds) = (ds / piece.duration, dds / (piece.duration * piece.duration));
        let d = piece.to - piece.from;
        FlatState {
            position: piece.from + d * s,
            velocity: d * ds,
            acceleration: d * dds,
        }
    }

    /// Positions every `dt` seconds from the start to the end (both included).
    pub fn sample(&self, dt: f64) -> Vec<(f64, Vector3<f64>)> {
        let (t0, t1) = (self.start_time(), self.end_time());
        let n = ((t1 - t0) / dt).ceil().max(0.0) as usize;
        (0..=n)
            .map(|i| {
                let t = (t0 + i as f64 * dt).min(t1);
                (t, self.at(t).position)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> Vec<Vector3<f64>> {
        vec![
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(2.0, 0.0, 1.0),
            Vector3::new(2.0, 1.5, 2.0),
        ]
    }

    #[test]
    fn no_sampled_speed_exceeds_the_speed_bound() {
        let wiggle: Vec<_> = (0..30)
            .map(|k| {
                let k = k as f64;
                Vector3::new(0.2 * k, (1.3 * k).sin(), 1.0 + 0.3 * (0.7 * k).cos())
            })
            .collect();
        let trajectories = [
            Trajectory::rest_to_rest(&path(), 1.0, &TimingLimits::default()).then_hold(2.0),
            Trajectory::along(Arc::new(NodeMotion::new(0.1, wiggle)), 0.5).then_hold(1.0),
        ];
        for traj in trajectories {
            let bound = traj.speed_bound();
            let mut fastest = 0.0f64;
            let mut t = 0.0;
            while t < traj.end_time() + 0.5 {
                fastest = fastest.max(traj.at(t).velocity.norm());
                t += 1e-3;
            }
            assert!(fastest <= bound + 1e-9, "{fastest} > {bound}");
            // A bound, but not a loose one.
            assert!(fastest >= 0.5 * bound, "{fastest} ≪ {bound}");
        }
    }

    #[test]
    fn respects_the_limits_and_ends_at_rest_on_the_path() {
        let limits = TimingLimits::default();
        let traj = Trajectory::rest_to_rest(&path(), 3.0, &limits);
        assert_eq!(traj.start_time(), 3.0);
        let mut t = 3.0;
        let (mut vmax, mut amax) = (0.0f64, 0.0f64);
        while t < traj.end_time() + 0.5 {
            let s = traj.at(t);
            vmax = vmax.max(s.velocity.norm());
            amax = amax.max(s.acceleration.norm());
            t += 1e-3;
        }
        assert!(vmax <= limits.max_speed + 1e-9 && vmax > 0.9 * limits.max_speed);
        assert!(amax <= limits.max_acceleration + 1e-6);
        assert_eq!(traj.at(traj.end_time()).position, path()[2]);
        assert_eq!(traj.at(traj.end_time() + 1.0).velocity, Vector3::zeros());
        // The corner is passed at rest.
        let corner = traj.pieces[1].start;
        assert!((traj.at(corner).position - path()[1]).norm() < 1e-12);
        assert!(traj.at(corner).velocity.norm() < 1e-12);
    }

    #[test]
    fn velocity_and_acceleration_are_the_derivatives() {
        let traj = Trajectory::rest_to_rest(&path(), 0.0, &TimingLimits::default());
        let h = 1e-5;
        for i in 1..60 {
            let t = i as f64 * traj.end_time() / 60.0;
            let (a, b, c) = (traj.at(t - h), traj.at(t), traj.at(t + h));
            let v_fd = (c.position - a.position) / (2.0 * h);
            let a_fd = (c.velocity - a.velocity) / (2.0 * h);
            assert!((v_fd - b.velocity).norm() < 1e-6, "t = {t}");
            assert!((a_fd - b.acceleration).norm() < 1e-4, "t = {t}");
        }
    }

    #[test]
    fn node_motions_interpolate_their_nodes_and_rest_at_both_ends() {
        let nodes: Vec<Vector3<f64>> = (0..=20)
            .map(|k| {
                let t = k as f64 * 0.1;
                Vector3::new(t.sin(), t * t, 1.0 - t)
            })
            .collect();
        let m = Arc::new(NodeMotion::new(0.1, nodes.clone()));
        let traj = Trajectory::along(m.clone(), 5.0).then_hold(1.0);
        assert!((traj.end_time() - 8.0).abs() < 1e-12);
        for (k, p) in nodes.iter().enumerate() {
            assert!((traj.at(5.0 + k as f64 * 0.1).position - p).norm() < 1e-12);
        }
        assert_eq!(traj.at(5.0).velocity, Vector3::zeros());
        assert!(traj.at(7.0 - 1e-12).velocity.norm() < 1e-6);
        let h = 1e-6;
        for i in 1..40 {
            let t = 5.0 + i as f64 * 0.0503;
            let (a, b, c) = (traj.at(t - h), traj.at(t), traj.at(t + h));
            assert!(((c.position - a.position) / (2.0 * h) - b.velocity).norm() < 1e-5);
            assert!(((c.velocity - a.velocity) / (2.0 * h) - b.acceleration).norm() < 1e-3);
        }
    }

    #[test]
    fn holds_and_degenerate_paths() {
        let p = Vector3::new(1.0, 2.0, 3.0);
        let traj = Trajectory::rest_to_rest(&[p, p], 1.0, &TimingLimits::default()).then_hold(2.0);
        assert_eq!(traj.end_time(), 3.0);
        assert_eq!(traj.at(2.0).position, p);
        assert_eq!(traj.sample(0.5).len(), 5);
    }
}
