//! Space–time separation between agents for prioritized planning: another agent's committed motion is a
//! sequence of timed positions (it holds its first point before and its last point after them, since an
//! agent that stops hovers); a candidate trajectory conflicts with it when the two centres come closer
//! than the sum of the safety radii plus a margin at any checked instant.

use nalgebra::Vector3;

use super::timing::Trajectory;

/// The committed motion of another agent.
#[derive(Debug, Clone, PartialEq)]
pub struct Occupancy {
    /// Index of the agent (its priority: lower is higher).
    pub agent: usize,
    /// Safety radius, m.
    pub radius: f64,
    /// (time s, position m), sorted by time; at least one.
    pub samples: Vec<(f64, Vector3<f64>)>,
}

impl Occupancy {
    /// Position at time `t` (linear between samples, held outside them).
    pub fn position_at(&self, t: f64) -> Vector3<f64> {
        let s = &self.samples;
        let Some(first) = s.first() else {
            return Vector3::zeros();
        };
        if t <= first.0 {
            return first.1;
        }
        let i = s.partition_point(|(ti, _)| *ti <= t);
        if i >= s.len() {
            return s[s.len() - 1].1;
        }
        let (a, b) = (s[i - 1], s[i]);
        let w = if b.0 > a.0 {
            (t - a.0) / (b.0 - a.0)
        } else {
            1.0
        };
        a.1 + (b.1 - a.1) * w
    }

    pub fn end_time(&self) -> f64 {
        self.samples.last().map_or(f64::NEG_INFINITY, |s| s.0)
    }
}

/// Where and when a candidate comes too close to another agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conflict {
    pub agent: usize,
    /// s.
    pub time: f64,
    /// Distance between the centres, m.
    pub distance: f64,
}

/// The first instant (checked every `dt` s, from the candidate's start until both it and every other
/// motion have come to rest) at which `candidate` (radius `radius`) is closer than r + r_other + `margin`
/// to one of `others`.
pub fn first_conflict(
    candidate: &Trajectory,
    radius: f64,
    others: &[Occupancy],
    margin: f64,
    dt: f64,
) -> Option<Conflict> {
    let t0 = candidate.start_time();
    let t_end = others
        .iter()
        .map(Occupancy::end_time)
        .fold(candidate.end_time(), f64::max);
    let steps = ((t_end - t0) / dt).ceil().max(0.0) as usize + 1;
    for i in 0..=steps {
        let t = t0 + i as f64 * dt;
        let p = candidate.at(t).position;
        for o in others {
            let d = (o.position_at(t) - p).norm();
            if d < radius + o.radius + margin {
                return Some(Conflict {
                    agent: o.agent,
                    time: t,
                    distance: d,
                });
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::timing::TimingLimits;

    #[test]
    fn crossing_paths_conflict_unless_one_waits() {
        // Agent 0 crosses x = 2 along y at t ∈ [0, ~3.75]; the candidate crosses along x.
        let other = Trajectory::rest_to_rest(
            &[Vector3::new(2.0, -2.0, 1.0), Vector3::new(2.0, 2.0, 1.0)],
            0.0,
            &TimingLimits::default(),
        );
        let occupancy = Occupancy {
            agent: 0,
            radius: 0.1,
            samples: other.sample(0.05),
        };
        let path = [Vector3::new(0.0, 0.0, 1.0), Vector3::new(4.0, 0.0, 1.0)];
        let now = Trajectory::rest_to_rest(&path, 0.0, &TimingLimits::default());
        let c = first_conflict(&now, 0.1, std::slice::from_ref(&occupancy), 0.05, 0.02)
            .expect("they meet at the crossing");
        assert_eq!(c.agent, 0);
        assert!(c.distance < 0.25);
        let later = Trajectory::rest_to_rest(&path, 4.0, &TimingLimits::default());
        assert_eq!(
            first_conflict(&later, 0.1, std::slice::from_ref(&occupancy), 0.05, 0.02),
            None
        );
        // Ending on the other agent's resting point is a conflict forever after.
        let onto = Trajectory::rest_to_rest(
            &[Vector3::new(0.0, 2.0, 1.0), Vector3::new(1.9, 2.0, 1.0)],
            10.0,
            &TimingLimits::default(),
        );
        assert!(first_conflict(&onto, 0.1, &[occupancy], 0.05, 0.02).is_some());
    }
}
