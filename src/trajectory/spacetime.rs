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

    /// The fastest speed between consecutive samples, m/s (infinite at a jump between two samples
    /// of the same time).
    pub fn max_speed(&self) -> f64 {
        self.samples
            .windows(2)
            .map(|w| {
                let d = (w[1].1 - w[0].1).norm();
                if d == 0.0 {
                    0.0
                } else if w[1].0 > w[0].0 {
                    d / (w[1].0 - w[0].0)
                } else {
                    f64::INFINITY
                }
            })
            .fold(0.0, f64::max)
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
/// to one of `others` — or, for an agent already closer than that at the candidate's start (agents
/// that start side by side), closer than they already are: what is given is no conflict, coming
/// closer is.
///
/// An agent found far away is not looked at again until it could have closed the gap: between two
/// checked instants the candidate moves at most its speed bound times `dt` and the other at most its
/// fastest sampled speed times `dt`, so by the triangle inequality the instants skipped cannot
/// conflict, and the answer is the one of checking every agent at every instant.
pub fn first_conflict(
    candidate: &Trajectory,
    radius: f64,
    others: &[Occupancy],
    margin: f64,
    dt: f64,
) -> Option<Conflict> {
    /// Room left for rounding in the skip.
    const SLACK_M: f64 = 1e-9;
    let t0 = candidate.start_time();
    let t_end = others
        .iter()
        .map(Occupancy::end_time)
        .fold(candidate.end_time(), f64::max);
    let steps = ((t_end - t0) / dt).ceil().max(0.0) as usize + 1;
    let own_speed = candidate.speed_bound();
    let closing: Vec<f64> = others
        .iter()
        .map(|o| (own_speed + o.max_speed()) * dt)
        .collect();
    let start = candidate.at(t0).position;
    let need: Vec<f64> = others
        .iter()
        .map(|o| (radius + o.radius + margin).min((o.position_at(t0) - start).norm() - SLACK_M))
        .collect();
    let mut due = vec![0usize; others.len()];
    for i in 0..=steps {
        if due.iter().all(|&d| d > i) {
            continue;
        }
        let t = t0 + i as f64 * dt;
        let p = candidate.at(t).position;
        for (k, o) in others.iter().enumerate() {
            if due[k] > i {
                continue;
            }
            let d = (o.position_at(t) - p).norm();
            let gap = d - need[k];
            if gap < 0.0 {
                return Some(Conflict {
                    agent: o.agent,
                    time: t,
                    distance: d,
                });
            }
            // Instants i + 1 … i + n are clear when n · closing ≤ gap.
            let n = if closing[k] > 0.0 {
                ((gap - SLACK_M).max(0.0) / closing[k])
                    .floor()
                    .min(steps as f64) as usize
            } else {
                steps
            };
            due[k] = i + 1 + n;
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::trajectory::timing::{NodeMotion, TimingLimits};

    /// Every agent at every instant: what `first_conflict` must answer.
    fn brute_force(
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
        let start = candidate.at(t0).position;
        (0..=steps).find_map(|i| {
            let t = t0 + i as f64 * dt;
            let p = candidate.at(t).position;
            others.iter().find_map(|o| {
                let d = (o.position_at(t) - p).norm();
                let given = (o.position_at(t0) - start).norm() - 1e-9;
                (d < (radius + o.radius + margin).min(given)).then_some(Conflict {
                    agent: o.agent,
                    time: t,
                    distance: d,
                })
            })
        })
    }

    #[test]
    fn skipping_far_agents_answers_as_checking_every_instant() {
        use rand::{RngExt, SeedableRng};
        use rand_chacha::ChaCha8Rng;
        let mut rng = ChaCha8Rng::seed_from_u64(29);
        let limits = TimingLimits::default();
        let point = |rng: &mut ChaCha8Rng| {
            Vector3::new(
                rng.random_range(0.0..6.0),
                rng.random_range(0.0..6.0),
                rng.random_range(0.5..2.5),
            )
        };
        let mut conflicts = 0;
        for case in 0..300 {
            let corners: Vec<_> = (0..rng.random_range(2..5))
                .map(|_| point(&mut rng))
                .collect();
            let start = rng.random_range(0.0..5.0);
            let candidate = if case % 2 == 0 {
                Trajectory::rest_to_rest(&corners, start, &limits)
            } else {
                let nodes = (0..=rng.random_range(8..40))
                    .map(|k| {
                        corners[0]
                            + (point(&mut rng) - corners[0]) * 0.1
                            + Vector3::x() * k as f64 * 0.1
                    })
                    .collect();
                Trajectory::along(Arc::new(NodeMotion::new(0.1, nodes)), start)
            }
            .then_hold(rng.random_range(0.0..3.0));
            let others: Vec<Occupancy> = (0..rng.random_range(1..6))
                .map(|agent| {
                    let path: Vec<_> = (0..3).map(|_| point(&mut rng)).collect();
                    let t0 = rng.random_range(0.0..8.0);
                    Occupancy {
                        agent,
                        radius: 0.1,
                        samples: Trajectory::rest_to_rest(&path, t0, &limits).sample(0.05),
                    }
                })
                .collect();
            let margin = rng.random_range(0.0..0.6);
            let expected = brute_force(&candidate, 0.1, &others, margin, 0.02);
            conflicts += usize::from(expected.is_some());
            assert_eq!(
                first_conflict(&candidate, 0.1, &others, margin, 0.02),
                expected,
                "case {case}"
            );
        }
        // Both answers occur often enough for the comparison to mean something.
        assert!(
            (60..=240).contains(&conflicts),
            "{conflicts} of 300 conflict"
        );
    }

    #[test]
    fn agents_starting_closer_than_the_margin_may_hover_and_part_but_not_close_in() {
        // 0.27 m apart where 0.1 + 0.1 + 0.08 = 0.28 is asked for.
        let other = Occupancy {
            agent: 1,
            radius: 0.1,
            samples: vec![(0.0, Vector3::new(0.27, 0.0, 1.0))],
        };
        let others = std::slice::from_ref(&other);
        let here = Vector3::new(0.0, 0.0, 1.0);
        let limits = TimingLimits::default();
        let hover = Trajectory::hold(here, 0.0, 5.0);
        assert_eq!(first_conflict(&hover, 0.1, others, 0.08, 0.02), None);
        let away = Trajectory::rest_to_rest(&[here, Vector3::new(-2.0, 0.0, 1.0)], 0.0, &limits);
        assert_eq!(first_conflict(&away, 0.1, others, 0.08, 0.02), None);
        let up = Trajectory::rest_to_rest(&[here, Vector3::new(0.0, 0.0, 2.0)], 0.0, &limits);
        assert_eq!(first_conflict(&up, 0.1, others, 0.08, 0.02), None);
        let closer = Trajectory::rest_to_rest(&[here, Vector3::new(0.1, 0.0, 1.0)], 0.0, &limits);
        let c = first_conflict(&closer, 0.1, others, 0.08, 0.02).expect("closing in");
        assert!(c.distance < 0.27 && c.time > 0.0, "{c:?}");
    }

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
