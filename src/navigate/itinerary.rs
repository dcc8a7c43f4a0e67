//! From the high-level plan (a lasso over octree leaves) to the goals the low level flies to: one goal
//! each time the plan enters a new labelled set of regions or performs an action. Goals inside regions
//! are moved from the leaf centre (often a leaf on the region's rim) towards the region's centre, as far
//! as the label stays the same and the point stays free, so that tracking errors cannot leave the region.

use nalgebra::Vector3;

use crate::mission::Action;
use crate::scenario::PlanStep;
use crate::world::World;
use crate::world::octree::Octree;

/// Where the low level flies next, and what happens there.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    /// m.
    pub position: Vector3<f64>,
    /// Indices of the regions containing the goal.
    pub regions: Vec<usize>,
    /// Region propositions true at the goal (sorted), without actions.
    pub label: Vec<String>,
    /// Action performed there, with its duration in s.
    pub action: Option<(String, f64)>,
    /// Büchi state of the plan after this goal.
    pub buchi: usize,
}

/// The goals of the prefix, then of one flight of the suffix cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct Itinerary {
    pub prefix: Vec<Goal>,
    pub cycle: Vec<Goal>,
}

/// Regions containing `p` (indices), and their propositions (names and extra propositions, sorted).
pub fn label_at(world: &World, p: &Vector3<f64>) -> (Vec<usize>, Vec<String>) {
    let regions: Vec<usize> = world
        .regions
        .iter()
        .enumerate()
        .filter(|(_, r)| r.shape.contains_point(p))
        .map(|(i, _)| i)
        .collect();
    let label = label_of(world, &regions);
    (regions, label)
}

/// The propositions of a set of regions: their names and extra propositions, sorted.
fn label_of(world: &World, regions: &[usize]) -> Vec<String> {
    let mut label: Vec<String> = regions
        .iter()
        .flat_map(|&i| {
            let r = &world.regions[i];
            std::iter::once(r.name.clone()).chain(r.props.iter().cloned())
        })
        .collect();
    label.sort();
    label.dedup();
    label
}

/// Where in a region an agent stops, so that agents sharing a region do not block each other: agent
/// `index` of `count` takes the point at angle 2π·index/count on a horizontal circle around the
/// region's centre, of the radius that puts neighbouring slots `separation` metres apart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slot {
    pub index: usize,
    pub count: usize,
    /// m.
    pub separation: f64,
}

/// Depth a goal keeps inside its region, m (tracking errors must not take the vehicle out).
const GOAL_DEPTH: f64 = 0.05;

/// Whether `q` can be a goal in exactly `regions`: free, labelled by them and no others, and
/// [`GOAL_DEPTH`] inside each.
fn keeps_goal(world: &World, tree: &Octree, q: &Vector3<f64>, regions: &[usize]) -> bool {
    tree.is_free(q)
        && label_at(world, q).0 == regions
        && regions
            .iter()
            .all(|&r| world.regions[r].shape.signed_distance(q) <= -GOAL_DEPTH)
}

/// Lattice spacing of the points a goal is settled again among, m.
const RESETTLE_STEP_M: f64 = 0.05;

/// Where `goal` moves when it is taken (`clear(goal.position)` is false: another agent rests there)
/// or not free: the nearest point of a lattice over its first region's box that keeps the goal's
/// regions, depth and free space and is `clear`. `None` when the goal is fine where it is, when it
/// lies in no region (a start or a parking spot), or when no such point exists.
pub fn resettle(
    world: &World,
    tree: &Octree,
    goal: &Goal,
    clear: &dyn Fn(&Vector3<f64>) -> bool,
) -> Option<Vector3<f64>> {
    let first = *goal.regions.first()?;
    if keeps_goal(world, tree, &goal.position, &goal.regions) && clear(&goal.position) {
        return None;
    }
    let aabb = world.regions[first].shape.aabb();
    let steps = (aabb.extents() / RESETTLE_STEP_M).map(|e| e.ceil() as i32);
    let mut best: Option<(f64, Vector3<f64>)> = None;
    for i in 0..=steps.x {
        for j in 0..=steps.y {
            for k in 0..=steps.z {
                let q = aabb.min
                    + Vector3::new(f64::from(i), f64::from(j), f64::from(k)) * RESETTLE_STEP_M;
                let d = (q - goal.position).norm();
                // Strictly nearer only: ties keep the lattice order, so the choice is deterministic.
                if best.is_none_or(|(b, _)| d < b)
                    && keeps_goal(world, tree, &q, &goal.regions)
                    && clear(&q)
                {
                    best = Some((d, q));
                }
            }
        }
    }
    best.map(|(_, q)| q)
}

/// The agent's slot in its first region when it is free and keeps the label; otherwise `p` moved
/// towards the region's centre while the label and free space are kept.
fn settle(
    world: &World,
    tree: &Octree,
    p: Vector3<f64>,
    regions: &[usize],
    slot: Slot,
) -> Vector3<f64> {
    let Some(&first) = regions.first() else {
        return p;
    };
    let shape = &world.regions[first].shape;
    let centre = shape.center();
    let keeps = |q: &Vector3<f64>| keeps_goal(world, tree, q, regions);
    if slot.count > 1 {
        let angle = std::f64::consts::TAU * slot.index as f64 / slot.count as f64;
        let radius = slot.separation / (2.0 * (std::f64::consts::PI / slot.count as f64).sin());
        let q = centre + Vector3::new(angle.cos(), angle.sin(), 0.0) * radius;
        if keeps(&q) {
            return q;
        }
    }
    for fraction in [1.0, 0.8, 0.6, 0.4, 0.2] {
        let q = p + (centre - p) * fraction;
        if keeps(&q) && tree.segment_is_free(&p, &q) {
            return q;
        }
    }
    p
}

/// The regions of a plan step, from the plan's label rather than the leaf centre: a region smaller
/// than a leaf labels the leaf holding its centre, whose centre may lie outside it.
fn plan_regions(world: &World, s: &PlanStep) -> Vec<usize> {
    world
        .regions
        .iter()
        .enumerate()
        .filter(|(_, r)| s.props.contains(&r.name))
        .map(|(i, _)| i)
        .collect()
}

fn goals(
    world: &World,
    tree: &Octree,
    steps: &[PlanStep],
    actions: &[Action],
    mut last_label: Vec<String>,
    slot: Slot,
) -> Vec<Goal> {
    let mut out: Vec<Goal> = Vec::new();
    for s in steps {
        let p = Vector3::from(s.position);
        let regions = plan_regions(world, s);
        let label = label_of(world, &regions);
        let action = s.action.as_ref().map(|a| {
            let duration = actions
                .iter()
                .find(|x| &x.name == a)
                .map_or(0.0, |x| x.duration);
            (a.clone(), duration)
        });
        if action.is_none() && (label.is_empty() || label == last_label) {
            // Transit: the low-level path leaves and enters regions as the plan does (the planner keeps
            // out of every region not at either end of a segment), so no stop is needed here.
            if label.is_empty() {
                last_label = label;
            }
            continue;
        }
        let position = match out.last() {
            // An action where the previous goal already is: perform it there.
            Some(g) if action.is_some() && g.label == label => g.position,
            _ => settle(world, tree, p, &regions, slot),
        };
        last_label = label.clone();
        out.push(Goal {
            position,
            regions,
            label,
            action,
            buchi: s.buchi,
        });
    }
    out
}

/// The itinerary of a plan's prefix and suffix; `start` is where the agent is before the prefix.
pub fn itinerary(
    world: &World,
    tree: &Octree,
    start: &Vector3<f64>,
    prefix: &[PlanStep],
    suffix: &[PlanStep],
    actions: &[Action],
    slot: Slot,
) -> Itinerary {
    let prefix_goals = goals(world, tree, prefix, actions, label_at(world, start).1, slot);
    let end_label = prefix_goals
        .last()
        .map_or_else(|| label_at(world, start).1, |g| g.label.clone());
    let mut cycle = goals(world, tree, suffix, actions, end_label, slot);
    // A cycle must move or act; a cycle of pure transit (possible only for tasks without actions or
    // regions in their recurrence) is flown through its last step.
    // Its goal is settled in the plan's regions like any other: the leaf centre of a region smaller
    // than a leaf may lie outside the region, and agents sharing the region need their own slots.
    if cycle.is_empty()
        && let Some(s) = suffix.last()
    {
        let regions = plan_regions(world, s);
        cycle.push(Goal {
            position: settle(world, tree, Vector3::from(s.position), &regions, slot),
            label: label_of(world, &regions),
            regions,
            action: None,
            buchi: s.buchi,
        });
    }
    Itinerary {
        prefix: prefix_goals,
        cycle,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::Mission;
    use crate::scenario::{AgentPlan, plan_agent};

    fn thesis() -> Mission {
        let text = crate::mission::thesis::embedded_thesis_mission();
        Mission::from_text("thesis_two_agents", &text, std::path::Path::new("."))
            .expect("the thesis mission is valid")
    }

    /// Agent `index`'s plan and its itinerary in `slot`.
    fn planned(mission: &Mission, index: usize, slot: Slot) -> (AgentPlan, Itinerary) {
        let agent = &mission.agents[index];
        let plan = plan_agent(mission, agent).expect("plans");
        let (prefix, suffix) = plan.lasso().expect("a lasso");
        let it = itinerary(
            &mission.world,
            &plan.tree,
            &agent.start,
            &prefix,
            &suffix,
            &agent.actions,
            slot,
        );
        (plan, it)
    }

    #[test]
    fn goals_follow_the_plan_inside_their_regions_in_separate_slots() {
        let mission = thesis();
        let mut per_agent = Vec::new();
        for (index, agent) in mission.agents.iter().enumerate() {
            let slot = Slot {
                index,
                count: 2,
                separation: 0.34,
            };
            let (plan, it) = planned(&mission, index, slot);
            let (prefix, _) = plan.lasso().expect("a lasso");
            // The labelled goals of the prefix are the plan's labelled steps, in order, deduplicated.
            let mut planned: Vec<Vec<String>> = Vec::new();
            for s in &prefix {
                let label = label_at(&mission.world, &Vector3::from(s.position)).1;
                if !label.is_empty() && planned.last() != Some(&label) {
                    planned.push(label);
                }
            }
            let flown: Vec<Vec<String>> =
                it.prefix
                    .iter()
                    .map(|g| g.label.clone())
                    .fold(Vec::new(), |mut v, l| {
                        if v.last() != Some(&l) {
                            v.push(l);
                        }
                        v
                    });
            assert_eq!(flown, planned, "{}", agent.name);
            for g in it.prefix.iter().chain(&it.cycle) {
                assert!(plan.tree.is_free(&g.position), "{g:?}");
                assert_eq!(label_at(&mission.world, &g.position).0, g.regions);
                for &r in &g.regions {
                    assert!(
                        mission.world.regions[r].shape.signed_distance(&g.position) <= -GOAL_DEPTH
                    );
                }
            }
            assert!(
                it.cycle.iter().any(|g| g.action.is_some()),
                "the cycle acts"
            );
            per_agent.push(it);
        }
        // Where both agents stop in the same region, they stop apart.
        for a in per_agent[0].prefix.iter().chain(&per_agent[0].cycle) {
            for b in per_agent[1].prefix.iter().chain(&per_agent[1].cycle) {
                if a.regions == b.regions && !a.regions.is_empty() {
                    assert!(
                        (a.position - b.position).norm() >= 0.34 - 1e-9,
                        "{a:?} {b:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_taken_goal_is_settled_again_in_its_region_clear_of_the_agent_there() {
        let text = r#"
schema_version = 1
name = "one_room"

[world]
bounds = { min = [0.0, 0.0, 0.0], max = [4.0, 4.0, 2.0] }
resolution = 0.25

[[world.regions]]
name = "a"
shape = "sphere"
center = [3.0, 2.0, 1.0]
radius = 0.6

[[agents]]
name = "uav1"
start = [0.5, 2.0, 1.0]
vehicle = "crazyflie"
task = 'F a'
safety_radius = 0.1
"#;
        let mission = Mission::from_text("one_room", text, std::path::Path::new("."))
            .expect("a valid mission");
        let slot = Slot {
            index: 0,
            count: 1,
            separation: 0.34,
        };
        let (plan, it) = planned(&mission, 0, slot);
        let goal = it.prefix.first().expect("a goal in a region");
        assert!(!goal.regions.is_empty());
        let free = |_: &Vector3<f64>| true;
        assert_eq!(
            resettle(&mission.world, &plan.tree, goal, &free),
            None,
            "fine"
        );
        // Another agent rests on the goal: the nearest point of the region 0.3 m from it.
        let taken = goal.position;
        let clear = |q: &Vector3<f64>| (q - taken).norm() >= 0.3;
        let moved = resettle(&mission.world, &plan.tree, goal, &clear).expect("room in the region");
        assert!(clear(&moved));
        assert!(keeps_goal(
            &mission.world,
            &plan.tree,
            &moved,
            &goal.regions
        ));
        assert!(
            (moved - taken).norm() < 0.3 + 2.0 * RESETTLE_STEP_M,
            "the nearest: {moved}"
        );
        // Nowhere in the region is clear: it stays (and the agent waits).
        let nowhere = |_: &Vector3<f64>| false;
        assert_eq!(resettle(&mission.world, &plan.tree, goal, &nowhere), None);
        // A goal in no region (a start, a parking spot) is never moved.
        let home = Goal {
            regions: Vec::new(),
            ..goal.clone()
        };
        assert_eq!(resettle(&mission.world, &plan.tree, &home, &clear), None);
    }
}
