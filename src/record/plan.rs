//! Recording plans: the octree (leaves coloured by tag; free leaves in their own entity so they can be
//! hidden), each agent's transition graph, Büchi automaton (graph view) and prefix and suffix paths.

use rerun::{Boxes3D, FillMode, GraphEdges, GraphNodes, LineStrips3D, Points3D};

use super::blueprint::{Blueprint, Layout, ViewKind};
use super::rrd::{RecordError, RrdWriter};
use super::scene::{AGENT_COLORS, rgba};
use crate::ltl::BuchiAutomaton;
use crate::scenario::{AgentPlan, PlanStep, waypoints};
use crate::world::octree::Octree;

fn f32x3(v: &nalgebra::Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Logs the leaves of `tree` under `entity`: occupied (inside the bounds) and free, free ones red where
/// a region holds.
pub fn log_octree<W: std::io::Write>(
    rec: &mut RrdWriter<W>,
    entity: &str,
    tree: &Octree,
) -> Result<(), RecordError> {
    let (mut occ_c, mut occ_h, mut free_c, mut free_h, mut free_col) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for leaf in &tree.leaves {
        let b = tree.leaf_box(leaf);
        if tree.outside_bounds(&b) {
            continue;
        }
        let (c, h) = (f32x3(&b.center()), f32x3(&(b.extents() / 2.0)));
        if leaf.occupied {
            occ_c.push(c);
            occ_h.push(h);
        } else {
            free_c.push(c);
            free_h.push(h);
            free_col.push(if leaf.regions != 0 {
                rgba([220, 60, 60, 160])
            } else {
                rgba([150, 150, 160, 25])
            });
        }
    }
    rec.log_static(
        format!("{entity}/occupied"),
        &Boxes3D::from_centers_and_half_sizes(occ_c, occ_h)
            .with_colors([rgba([230, 190, 40, 70])])
            .with_fill_mode(FillMode::Solid),
    )?;
    rec.log_static(
        format!("{entity}/free"),
        &Boxes3D::from_centers_and_half_sizes(free_c, free_h)
            .with_colors(free_col)
            .with_fill_mode(FillMode::MajorWireframe),
    )
}

/// Logs `automaton` as a directed graph at `entity`.
pub fn log_automaton<W: std::io::Write>(
    rec: &mut RrdWriter<W>,
    entity: &str,
    a: &BuchiAutomaton,
) -> Result<(), RecordError> {
    let ids: Vec<String> = (0..a.states.len()).map(|q| format!("q{q}")).collect();
    let labels: Vec<String> = a
        .states
        .iter()
        .enumerate()
        .map(|(q, s)| {
            let mut l = format!("q{q}");
            if q == a.initial {
                l.push_str(" (init)");
            }
            if s.accepting {
                l.push_str(" ✓");
            }
            l
        })
        .collect();
    rec.log_static(entity, &GraphNodes::new(ids.clone()).with_labels(labels))?;
    let edges: Vec<(String, String)> = a
        .states
        .iter()
        .enumerate()
        .flat_map(|(q, s)| {
            s.edges
                .iter()
                .map(move |e| (format!("q{q}"), format!("q{}", e.target)))
        })
        .collect();
    rec.log_static(entity, &GraphEdges::new(edges).with_directed_edges())
}

fn strip(steps: &[PlanStep]) -> Vec<[f32; 3]> {
    steps
        .iter()
        .map(|s| {
            [
                s.position[0] as f32,
                s.position[1] as f32,
                s.position[2] as f32,
            ]
        })
        .collect()
}

/// Logs everything planning produced for one agent.
pub fn log_agent_plan<W: std::io::Write>(
    rec: &mut RrdWriter<W>,
    index: usize,
    plan: &AgentPlan,
) -> Result<(), RecordError> {
    let name = &plan.agent;
    let color = rgba(AGENT_COLORS[index % AGENT_COLORS.len()]);
    log_octree(rec, &format!("world/octree/{name}"), &plan.tree)?;
    let mut segments = Vec::new();
    for n in 0..plan.fts.len() {
        for (t, _) in plan.fts.successors(n) {
            if t > n && plan.fts.nodes[n].action.is_none() && plan.fts.nodes[t].action.is_none() {
                segments.push(vec![
                    f32x3(&plan.fts.positions[n]),
                    f32x3(&plan.fts.positions[t]),
                ]);
            }
        }
    }
    rec.log_static(
        format!("agents/{name}/fts"),
        &LineStrips3D::new(segments)
            .with_colors([rgba([120, 140, 170, 80])])
            .with_radii([0.003]),
    )?;
    log_automaton(rec, &format!("agents/{name}/task/buchi"), &plan.automaton)?;
    if let Some((prefix, suffix)) = plan.lasso() {
        rec.log_static(
            format!("agents/{name}/plan/prefix"),
            &LineStrips3D::new([strip(&prefix)])
                .with_colors([color])
                .with_radii([0.02]),
        )?;
        let mut cycle = vec![prefix.last().map_or([0.0; 3], |s| {
            [
                s.position[0] as f32,
                s.position[1] as f32,
                s.position[2] as f32,
            ]
        })];
        cycle.extend(strip(&suffix));
        rec.log_static(
            format!("agents/{name}/plan/suffix"),
            &LineStrips3D::new([cycle])
                .with_colors([rgba([250, 250, 250, 255])])
                .with_radii([0.015]),
        )?;
        let mut all = prefix.clone();
        all.extend(suffix);
        let wps = waypoints(&all);
        rec.log_static(
            format!("agents/{name}/plan/waypoints"),
            &Points3D::new(strip(&wps))
                .with_radii([0.04])
                .with_colors([color])
                .with_labels(
                    wps.iter()
                        .map(|w| w.action.clone().unwrap_or_else(|| w.props.join("+"))),
                ),
        )?;
    }
    Ok(())
}

/// The layout of a plan recording: the 3-D scene and each agent's automaton.
pub fn plan_blueprint(agents: &[String]) -> Blueprint {
    let graphs: Vec<Layout> = agents
        .iter()
        .map(|a| {
            Layout::view(
                ViewKind::Graph,
                &format!("{a} automaton"),
                &format!("/agents/{a}/task"),
            )
        })
        .collect();
    Blueprint::new(Layout::horizontal(
        "kestrel",
        vec![
            super::scene::world_view(&["/agents/*/task/**"]),
            Layout::vertical("Automata", graphs, None),
        ],
        Some(vec![3.0, 1.0]),
    ))
}

/// Logs a BiTRRT query at `entity`: both trees (line segments), the raw and smoothed paths, and the
/// waypoints handed to trajectory optimization.
pub fn log_bitrrt<W: std::io::Write>(
    rec: &mut RrdWriter<W>,
    entity: &str,
    path: &crate::path::bitrrt::BitrrtPath,
) -> Result<(), RecordError> {
    let segments = |t: &crate::path::bitrrt::Tree| -> Vec<Vec<[f32; 3]>> {
        t.edges()
            .iter()
            .map(|[a, b]| vec![f32x3(a), f32x3(b)])
            .collect()
    };
    rec.log_static(
        format!("{entity}/start_tree"),
        &LineStrips3D::new(segments(&path.start_tree))
            .with_colors([rgba([60, 140, 255, 120])])
            .with_radii([0.004]),
    )?;
    rec.log_static(
        format!("{entity}/goal_tree"),
        &LineStrips3D::new(segments(&path.goal_tree))
            .with_colors([rgba([255, 120, 60, 120])])
            .with_radii([0.004]),
    )?;
    let strip = |p: &[nalgebra::Vector3<f64>]| p.iter().map(f32x3).collect::<Vec<_>>();
    rec.log_static(
        format!("{entity}/raw_path"),
        &LineStrips3D::new([strip(&path.raw)])
            .with_colors([rgba([200, 200, 200, 255])])
            .with_radii([0.01]),
    )?;
    rec.log_static(
        format!("{entity}/smoothed_path"),
        &LineStrips3D::new([strip(&path.smoothed)])
            .with_colors([rgba([40, 220, 120, 255])])
            .with_radii([0.02]),
    )?;
    rec.log_static(
        format!("{entity}/waypoints"),
        &Points3D::new(strip(&path.waypoints))
            .with_radii([0.03])
            .with_colors([rgba([40, 220, 120, 255])]),
    )
}
