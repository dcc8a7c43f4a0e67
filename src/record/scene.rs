//! The world as a Rerun scene: bounds, obstacles (solid), regions (translucent, labelled), a
//! building's cues and passages, and each agent's start as a small quadrotor marker, with a
//! blueprint that opens on a 3-D view.

use rerun::{
    Boxes3D, Color, Cylinders3D, Ellipsoids3D, FillMode, LineStrips3D, Points3D, TextDocument,
    Transform3D,
};

use super::blueprint::{Blueprint, Layout, ViewKind};
use super::rrd::{RecordError, RrdWriter};
use crate::geometry::Shape;
use crate::mission::Mission;

/// Obstacles in the thesis's figures are yellow.
const OBSTACLE_COLOR: [u8; 4] = [230, 190, 40, 255];
/// Regions of interest are red and see-through.
const REGION_COLOR: [u8; 4] = [220, 40, 40, 90];
const BOUNDS_COLOR: [u8; 4] = [160, 160, 170, 255];
/// A building's walls (see-through), slabs (wireframes), cues and passages.
const WALL_COLOR: [u8; 4] = [230, 190, 40, 110];
const SLAB_COLOR: [u8; 4] = [150, 150, 160, 120];
const CUE_COLOR: [u8; 4] = [200, 60, 255, 80];
const PASSAGE_COLOR: [u8; 4] = [60, 140, 255, 255];
/// One colour per agent, cycled.
pub const AGENT_COLORS: [[u8; 4]; 6] = [
    [40, 110, 230, 255],
    [230, 60, 60, 255],
    [40, 170, 80, 255],
    [160, 70, 200, 255],
    [240, 130, 20, 255],
    [20, 170, 190, 255],
];

/// A colour from unmultiplied sRGBA bytes.
pub fn rgba(c: [u8; 4]) -> Color {
    Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3])
}

fn v3(v: &nalgebra::Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Logs `shape` at `entity` with `color`, solid or as a wireframe, with a label (shown or not).
fn log_shape<W: std::io::Write>(
    rec: &mut RrdWriter<W>,
    entity: &str,
    shape: &Shape,
    color: Color,
    fill: FillMode,
    label: &str,
    show_label: bool,
) -> Result<(), RecordError> {
    match *shape {
        Shape::Box { min, max } => rec.log_static(
            entity,
            &Boxes3D::from_centers_and_half_sizes(
                [v3(&((min + max) / 2.0))],
                [v3(&((max - min) / 2.0))],
            )
            .with_colors([color])
            .with_fill_mode(fill)
            .with_labels([label])
            .with_show_labels(show_label),
        ),
        Shape::Sphere { center, radius } => rec.log_static(
            entity,
            &Ellipsoids3D::from_centers_and_radii([v3(&center)], [radius as f32])
                .with_colors([color])
                .with_fill_mode(fill)
                .with_labels([label])
                .with_show_labels(show_label),
        ),
        Shape::Cylinder {
            center,
            radius,
            height,
        } => rec.log_static(
            entity,
            &Cylinders3D::from_lengths_and_radii([height as f32], [radius as f32])
                .with_centers([v3(&center)])
                .with_colors([color])
                .with_fill_mode(fill)
                .with_labels([label])
                .with_show_labels(show_label),
        ),
    }
}

/// Logs the static world of `mission`, and each agent's start pose as a quadrotor marker.
pub fn log_world<W: std::io::Write>(
    rec: &mut RrdWriter<W>,
    mission: &Mission,
) -> Result<(), RecordError> {
    rec.log_static("/", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP())?;
    let world = &mission.world;
    let b = world.bounds;
    rec.log_static(
        "world/bounds",
        &Boxes3D::from_centers_and_half_sizes([v3(&b.center())], [v3(&(b.extents() / 2.0))])
            .with_colors([rgba(BOUNDS_COLOR)])
            .with_fill_mode(FillMode::MajorWireframe),
    )?;
    // Inside a building the walls are see-through and unlabelled and the slabs wireframes, so
    // that every floor shows from outside.
    let building = &world.building;
    let slab = |name: &str| {
        building
            .floors
            .iter()
            .any(|f| name.starts_with(&format!("{}_slab_", f.name)))
    };
    for o in &world.obstacles {
        let (color, fill) = match (building.floors.is_empty(), slab(&o.name)) {
            (true, _) => (rgba(OBSTACLE_COLOR), FillMode::Solid),
            (false, true) => (rgba(SLAB_COLOR), FillMode::MajorWireframe),
            (false, false) => (rgba(WALL_COLOR), FillMode::Solid),
        };
        log_shape(
            rec,
            &format!("world/obstacles/{}", o.name),
            &o.shape,
            color,
            fill,
            &o.name,
            building.floors.is_empty(),
        )?;
    }
    for c in &building.cues {
        rec.log_static(
            format!("world/cues/{}", c.name),
            &Ellipsoids3D::from_centers_and_radii([v3(&c.position)], [c.radius as f32])
                .with_colors([rgba(CUE_COLOR)])
                .with_fill_mode(FillMode::Solid)
                .with_labels([c.name.as_str()])
                .with_show_labels(true),
        )?;
    }
    for p in &building.passages {
        let rings: Vec<Vec<[f32; 3]>> = p
            .floors
            .iter()
            .map(|&f| {
                let z = building.floors[f].level as f32 + 0.02;
                (0..=32)
                    .map(|k| {
                        let a = k as f64 * std::f64::consts::TAU / 32.0;
                        [
                            (p.center.x + p.radius * a.cos()) as f32,
                            (p.center.y + p.radius * a.sin()) as f32,
                            z,
                        ]
                    })
                    .collect()
            })
            .collect();
        rec.log_static(
            format!("world/passages/{}", p.name),
            &LineStrips3D::new(rings)
                .with_colors([rgba(PASSAGE_COLOR)])
                .with_radii([0.03])
                .with_labels([p.name.as_str()])
                .with_show_labels(true),
        )?;
    }
    for r in &world.regions {
        let label = if r.props.len() > 1 {
            format!("{} {{{}}}", r.name, r.props[1..].join(", "))
        } else {
            r.name.clone()
        };
        log_shape(
            rec,
            &format!("world/regions/{}", r.name),
            &r.shape,
            rgba(REGION_COLOR),
            FillMode::Solid,
            &label,
            true,
        )?;
    }
    // A marker at true scale would vanish in a room: draw arms at least 2 % of the world's diagonal.
    let marker_arm = (b.extents().norm() * 0.02) as f32;
    for (i, agent) in mission.agents.iter().enumerate() {
        let color = rgba(AGENT_COLORS[i % AGENT_COLORS.len()]);
        let arm = marker_arm.max(agent.vehicle.arm_length as f32);
        let half_yaw = (agent.yaw / 2.0) as f32;
        rec.log_static(
            format!("agents/{}/body", agent.name),
            &Transform3D::from_translation_rotation(
                v3(&agent.start),
                rerun::Quaternion::from_xyzw([0.0, 0.0, half_yaw.sin(), half_yaw.cos()]),
            ),
        )?;
        log_quadrotor_marker(
            rec,
            &format!("agents/{}/body/marker", agent.name),
            arm,
            color,
        )?;
        rec.log_static(
            format!("agents/{}/start", agent.name),
            &Points3D::new([v3(&agent.start)])
                .with_radii([arm * 0.15])
                .with_colors([color])
                .with_labels([agent.name.as_str()])
                .with_show_labels(true),
        )?;
    }
    rec.log_static(
        "mission",
        &TextDocument::from_markdown(mission_summary(mission)),
    )?;
    Ok(())
}

/// A '+' quadrotor in its body frame: two arms, four rotor discs, the front arm (x) marked.
pub fn log_quadrotor_marker<W: std::io::Write>(
    rec: &mut RrdWriter<W>,
    entity: &str,
    arm: f32,
    color: Color,
) -> Result<(), RecordError> {
    let rotor_radius = arm * 0.45;
    let rotors = [
        [arm, 0.0, 0.0],
        [0.0, arm, 0.0],
        [-arm, 0.0, 0.0],
        [0.0, -arm, 0.0],
    ];
    let circle = |c: [f32; 3]| -> Vec<[f32; 3]> {
        (0..=24)
            .map(|k| {
                let a = k as f32 * std::f32::consts::TAU / 24.0;
                [
                    c[0] + rotor_radius * a.cos(),
                    c[1] + rotor_radius * a.sin(),
                    c[2],
                ]
            })
            .collect()
    };
    let mut strips: Vec<Vec<[f32; 3]>> =
        vec![vec![rotors[0], rotors[2]], vec![rotors[1], rotors[3]]];
    strips.extend(rotors.iter().map(|r| circle(*r)));
    let front = rgba([250, 250, 250, 255]);
    let mut colors = vec![color; strips.len()];
    colors[0] = front;
    rec.log_static(
        entity,
        &LineStrips3D::new(strips)
            .with_colors(colors)
            .with_radii([arm * 0.04]),
    )
}

/// A short Markdown description of the mission for the viewer's document view.
fn mission_summary(mission: &Mission) -> String {
    let mut s = format!("# {}\n\n", mission.name);
    if let Some(d) = &mission.description {
        s.push_str(d.trim());
        s.push_str("\n\n");
    }
    s.push_str("| agent | vehicle | task |\n|---|---|---|\n");
    for a in &mission.agents {
        s.push_str(&format!(
            "| {} | {} | `{}` |\n",
            a.name,
            a.vehicle_preset.as_deref().unwrap_or("custom"),
            a.task.formula
        ));
    }
    s
}

/// The 3-D view of the world and the agents, without the entities matching `exclude` (entity queries).
pub fn world_view(exclude: &[&str]) -> Layout {
    let mut contents = vec!["+ /world/**".to_string(), "+ /agents/**".to_string()];
    contents.extend(exclude.iter().map(|e| format!("- {e}")));
    Layout::View {
        kind: ViewKind::Spatial3D,
        name: "World".into(),
        origin: "/".into(),
        contents,
    }
}

/// The layout of a world recording: the 3-D scene, with the mission summary beside it.
pub fn world_blueprint() -> Blueprint {
    Blueprint::new(Layout::horizontal(
        "kestrel",
        vec![
            world_view(&[]),
            Layout::view(ViewKind::TextDocument, "Mission", "/mission"),
        ],
        Some(vec![3.0, 1.0]),
    ))
}
