//! Moving aside for another agent: who yields to whom (priority aging) and where a yielding agent
//! parks — off every region, clear of what the others will fly.

use nalgebra::Vector3;

use super::Others;
use crate::geometry::shapes::Shape;
use crate::path::bitrrt::Space;
use crate::trajectory::Occupancy;
use crate::world::World;
use crate::world::octree::Octree;

/// How far around its hover point an agent looks for a parking spot, m, and the lattice spacing of
/// the candidates, m.
const REACH_M: f64 = 3.0;
const STEP_M: f64 = 0.2;
/// Room kept between a parking spot and every motion the others published or intend, beyond their
/// separation, m.
pub const PARKING_SLACK_M: f64 = 0.15;
/// Blocked times closer than this are a tie, s.
const TIE_S: f64 = 1e-6;

/// A timed position of a motion: s, m.
type Sample = (f64, Vector3<f64>);

/// Whether agent `other`, blocked since `since`, has priority over agent `me`, blocked since
/// `mine` (s): blocked for longer, or as long and earlier in the mission. Priority aging: the
/// longer an agent waits, the more agents move aside for it, so no fixed order keeps one waiting
/// for ever.
pub fn outranks(other: usize, since: Option<f64>, me: usize, mine: Option<f64>) -> bool {
    match (since, mine) {
        (Some(theirs), Some(mine)) if (theirs - mine).abs() > TIE_S => theirs < mine,
        (Some(_), None) => true,
        _ => other < me,
    }
}

/// Beyond the separation, how near an intent may pass an idle (done) agent for it to move aside,
/// m: the others' planners keep slack beyond the separation too (the safe-interval search's
/// sampling slack, the goals' settling slack), so an intent can be blocked by an agent it passes
/// just outside the separation, and an idle agent loses nothing by moving.
pub const IDLE_YIELD_SLACK_M: f64 = 0.05;

/// Whether the motion `intent` passes within `distance` (m) of `p`: the polyline through its
/// samples, each piece at its nearest point (a pass between two samples counts).
pub fn passes_within(intent: &Occupancy, p: &Vector3<f64>, distance: f64) -> bool {
    let near = |a: &Vector3<f64>, b: &Vector3<f64>| {
        let ab = b - a;
        let along = ab.norm_squared();
        let s = if along > 0.0 {
            ((p - a).dot(&ab) / along).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (a + ab * s - p).norm() < distance
    };
    match intent.samples.as_slice() {
        [] => false,
        [(_, only)] => near(only, only),
        samples => samples.windows(2).any(|w| near(&w[0].1, &w[1].1)),
    }
}

/// Where agent `me` (safety radius `radius`, m) parks from `position` at time `now` (s): the
/// nearest point of a lattice around it that is free (off obstacles, the world's faces and every
/// region, each with `keep_out_margin`, m) and `margin` + [`PARKING_SLACK_M`] beyond the
/// separation from everything the others will fly — what they published from now on (where they
/// were is no obstacle; where they stop stays one) and what they intend, whole (it starts when they
/// can).
#[allow(clippy::too_many_arguments)]
pub fn parking_spot(
    world: &World,
    tree: &Octree,
    radius: f64,
    margin: f64,
    keep_out_margin: f64,
    me: usize,
    position: Vector3<f64>,
    now: f64,
    others: &Others,
) -> Option<Vector3<f64>> {
    let regions: Vec<(Shape, f64)> = world
        .regions
        .iter()
        .map(|r| (r.shape, keep_out_margin))
        .collect();
    let space = Space::new(world, tree, radius).with_keep_out(regions);
    let published = others.published().map(|o| {
        let from = o.samples.partition_point(|(t, _)| *t < now);
        (o, &o.samples[from.min(o.samples.len().saturating_sub(1))..])
    });
    let intended = others.intents.iter().flatten().map(|o| (o, &o.samples[..]));
    let motions: Vec<(&Occupancy, &[Sample])> = published
        .chain(intended)
        .filter(|(o, _)| o.agent != me)
        .collect();
    let clear = |p: &Vector3<f64>| {
        motions.iter().all(|(o, samples)| {
            let needed = radius + o.radius + margin + PARKING_SLACK_M;
            samples.iter().all(|(_, q)| (q - p).norm() >= needed)
        })
    };
    let n = (REACH_M / STEP_M).round() as i32;
    let mut candidates: Vec<(f64, Vector3<f64>)> = Vec::new();
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                let offset = Vector3::new(f64::from(i), f64::from(j), f64::from(k)) * STEP_M;
                candidates.push((offset.norm(), position + offset));
            }
        }
    }
    // Stable: equal distances keep the lattice order, so the choice is deterministic.
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    candidates
        .into_iter()
        .map(|(_, p)| p)
        .find(|p| space.free_radius(p) >= 0.05 && clear(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_intent_passes_near_a_point_between_its_samples_too() {
        let intent = Occupancy {
            agent: 1,
            radius: 0.1,
            samples: vec![
                (0.0, Vector3::new(0.0, 0.0, 1.0)),
                (1.0, Vector3::new(2.0, 0.0, 1.0)),
            ],
        };
        // Off the middle of the piece: 0.3 m from it, more than 1 m from either sample.
        let p = Vector3::new(1.0, 0.3, 1.0);
        assert!(passes_within(&intent, &p, 0.31));
        assert!(!passes_within(&intent, &p, 0.29));
        // Beyond its end the nearest point is the end.
        assert!(!passes_within(&intent, &Vector3::new(2.5, 0.0, 1.0), 0.49));
        assert!(passes_within(&intent, &Vector3::new(2.5, 0.0, 1.0), 0.51));
        let resting = Occupancy {
            samples: vec![(0.0, Vector3::new(0.0, 0.0, 1.0))],
            ..intent.clone()
        };
        assert!(passes_within(&resting, &Vector3::new(0.0, 0.2, 1.0), 0.25));
        let none = Occupancy {
            samples: Vec::new(),
            ..intent
        };
        assert!(!passes_within(&none, &Vector3::zeros(), 10.0));
    }

    #[test]
    fn the_longer_blocked_outranks_and_the_mission_order_breaks_ties() {
        // Agent 5 blocked since t = 2 s outranks agent 1 blocked since t = 7 s, whatever the order.
        assert!(outranks(5, Some(2.0), 1, Some(7.0)));
        assert!(!outranks(1, Some(7.0), 5, Some(2.0)));
        // Equal times: the earlier agent.
        assert!(outranks(1, Some(3.0), 5, Some(3.0)));
        assert!(!outranks(5, Some(3.0), 1, Some(3.0)));
        // An agent that says since when it waits outranks one that does not wait.
        assert!(outranks(9, Some(3.0), 0, None));
        // Neither known: the mission order.
        assert!(outranks(0, None, 9, None) && !outranks(9, None, 0, None));
    }
}
