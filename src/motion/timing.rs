//! Time parametrization of a geometric path: each straight piece of the polyline flown rest to rest with
//! the minimum-jerk profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ (Flash & Hogan 1985), which is C² — position,
//! velocity and acceleration are continuous, so the geometric controller can track it — and stays on the
//! validated polyline exactly (no corner cutting, so BiTRRT's collision guarantee carries over). Holds
//! (hovers) can be appended. This is the executive's trajectory when no DMOC solution is available.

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

/// One piece: from `from` to `to` over [`start`, `start + duration`] (a hold when `from == to`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece {
    pub from: Vector3<f64>,
    pub to: Vector3<f64>,
    /// s.
    pub start: f64,
    /// s.
    pub duration: f64,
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
            let duration = (PEAK_SPEED_FACTOR * length / limits.max_speed)
                .max((PEAK_ACCEL_FACTOR * length / limits.max_acceleration).sqrt());
            pieces.push(Piece {
                from: w[0],
                to: w[1],
                start: t,
                duration,
            });
            t += duration;
        }
        if pieces.is_empty() {
            let p = path.first().copied().unwrap_or_else(Vector3::zeros);
            return Self::hold(p, t0, 0.0);
        }
        Self { pieces }
    }

    /// Appends a hover of `duration` seconds at the end point.
    pub fn then_hold(mut self, duration: f64) -> Self {
        let (end, t) = (self.end_position(), self.end_time());
        self.pieces.push(Piece {
            from: end,
            to: end,
            start: t,
            duration: duration.max(0.0),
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
        self.pieces.iter().map(|p| (p.to - p.from).norm()).sum()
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
        if piece.duration <= 0.0 || piece.from == piece.to {
            return rest(piece.from);
        }
        let tau = ((t - piece.start) / piece.duration).clamp(0.0, 1.0);
        let (tau2, tau3) = (tau * tau, tau * tau * tau);
        let s = tau3 * (10.0 - 15.0 * tau + 6.0 * tau2);
        let ds = 30.0 * tau2 * (1.0 - tau) * (1.0 - tau) / piece.duration;
        let dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (piece.duration * piece.duration);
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
    fn holds_and_degenerate_paths() {
        let p = Vector3::new(1.0, 2.0, 3.0);
        let traj = Trajectory::rest_to_rest(&[p, p], 1.0, &TimingLimits::default()).then_hold(2.0);
        assert_eq!(traj.end_time(), 3.0);
        assert_eq!(traj.at(2.0).position, p);
        assert_eq!(traj.sample(0.5).len(), 5);
    }
}
