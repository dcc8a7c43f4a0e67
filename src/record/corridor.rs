//! Recording a corridor flown by the camera (thesis ch. 5): the synthetic image as a 2-D view on
//! `sim_time` (the visible wall edges, the noisy edge pixels with their outliers, the fitted
//! guidelines, V and Mp), the features and the commands over time (the thesis's Figs 5.2), and the
//! lateral offset and heading relative to the corridor measured by the simulator (Figs 5.3–5.4); the
//! x–y path (Fig 5.5) is the flight's trail.

use nalgebra::Vector2;
use rerun::{Boxes2D, LineStrips2D, Points2D, Scalars, SeriesLines};

use super::blueprint::{Blueprint, Layout, ViewKind};
use super::rrd::{RecordError, RrdWriter};
use super::scene::rgba;
use crate::servo::Controls;
use crate::vision::camera::clip_to_rect;
use crate::vision::{CameraSettings, EdgePoint, Frame, Guideline};

fn p2(v: &Vector2<f64>) -> [f32; 2] {
    [v.x as f32, v.y as f32]
}

/// Series under `agents/<agent>/servo/`: (entity, legend).
const SERIES: [(&str, &str); 6] = [
    ("features/x_v", "x_v (normalized)"),
    ("features/x_m", "x_m (normalized)"),
    ("controls/yaw_rate", "yaw rate ω (rad/s)"),
    ("controls/lateral", "lateral velocity ν (m/s)"),
    ("truth/lateral", "lateral offset y (m)"),
    ("truth/heading", "heading error ψ (deg)"),
];

/// Writes one agent's camera and servo entities; images are decimated to `image_rate` Hz.
pub struct CorridorRecorder {
    agent: String,
    image_period: f64,
    last_image: f64,
    size: (f64, f64),
}

impl CorridorRecorder {
    /// Logs the static parts: the image frame and the series' names.
    pub fn new<W: std::io::Write>(
        rec: &mut RrdWriter<W>,
        agent: &str,
        camera: &CameraSettings,
        image_rate: f64,
    ) -> Result<Self, RecordError> {
        let (w, h) = (camera.width as f32, camera.height as f32);
        rec.log_static(
            format!("agents/{agent}/camera/image/border"),
            &Boxes2D::from_mins_and_sizes([[0.0, 0.0]], [[w, h]])
                .with_colors([rgba([90, 90, 90, 255])]),
        )?;
        for (entity, name) in SERIES {
            rec.log_static(
                format!("agents/{agent}/servo/{entity}"),
                &SeriesLines::new().with_names([name]),
            )?;
        }
        Ok(Self {
            agent: agent.to_string(),
            image_period: 1.0 / image_rate,
            last_image: f64::NEG_INFINITY,
            size: (f64::from(camera.width), f64::from(camera.height)),
        })
    }

    /// Records a frame taken at `t` with the commands it produced, and the true offset (m) and
    /// heading error (rad) relative to the corridor.
    pub fn record<W: std::io::Write>(
        &mut self,
        rec: &mut RrdWriter<W>,
        t: f64,
        frame: &Frame,
        controls: &Controls,
        truth: (f64, f64),
    ) -> Result<(), RecordError> {
        let a = &self.agent;
        let mut values = vec![
            ("controls/yaw_rate", controls.yaw_rate),
            ("controls/lateral", controls.lateral),
            ("truth/lateral", truth.0),
            ("truth/heading", truth.1.to_degrees()),
        ];
        if let Ok(f) = &frame.features {
            values.push(("features/x_v", f.x_v));
            values.push(("features/x_m", f.x_m));
        }
        for (entity, v) in values {
            rec.log_sim(format!("agents/{a}/servo/{entity}"), t, &Scalars::single(v))?;
        }
        if t - self.last_image < self.image_period - 1e-9 {
            return Ok(());
        }
        self.last_image = t;
        let image = format!("agents/{a}/camera/image");
        let edges: Vec<[[f32; 2]; 2]> = frame
            .segments
            .iter()
            .map(|(_, s)| [p2(&s.from), p2(&s.to)])
            .collect();
        rec.log_sim(
            format!("{image}/edges"),
            t,
            &LineStrips2D::new(edges)
                .with_colors([rgba([150, 150, 150, 255])])
                .with_radii([0.5]),
        )?;
        let (inliers, outliers): (Vec<&EdgePoint>, Vec<&EdgePoint>) =
            frame.points.iter().partition(|p| !p.outlier);
        for (name, points, color) in [
            ("edge_pixels", inliers, [60, 200, 255, 255]),
            ("outliers", outliers, [255, 80, 80, 255]),
        ] {
            rec.log_sim(
                format!("{image}/{name}"),
                t,
                &Points2D::new(points.iter().map(|p| p2(&p.pixel)))
                    .with_radii([1.5])
                    .with_colors([rgba(color)]),
            )?;
        }
        // The fitted guidelines (in the level, derotated image the features come from): floor ones
        // yellow from V down, ceiling ones grey from V up; without V, across the image.
        let (w, h) = self.size;
        let horizon = frame.features.as_ref().ok().map(|f| f.vanishing_point.y);
        let mut floor = Vec::new();
        let mut ceiling = Vec::new();
        for (g, line) in &frame.lines {
            let is_floor = matches!(g, Guideline::FloorLeft | Guideline::FloorRight);
            let (top, bottom) = match (horizon, is_floor) {
                (Some(v), true) => (v, 2.0 * h),
                (Some(v), false) => (-h, v),
                (None, _) => (-h, 2.0 * h),
            };
            let (Some(u0), Some(u1)) = (line.u_at_row(top), line.u_at_row(bottom)) else {
                continue;
            };
            let Some(s) = clip_to_rect(Vector2::new(u0, top), Vector2::new(u1, bottom), w, h)
            else {
                continue;
            };
            let strip = [p2(&s.from), p2(&s.to)];
            if is_floor {
                floor.push(strip);
            } else {
                ceiling.push(strip);
            }
        }
        for (name, strips, color) in [
            ("guidelines/floor", floor, [255, 210, 40, 255]),
            ("guidelines/ceiling", ceiling, [200, 200, 200, 255]),
        ] {
            rec.log_sim(
                format!("{image}/{name}"),
                t,
                &LineStrips2D::new(strips)
                    .with_colors([rgba(color)])
                    .with_radii([1.0]),
            )?;
        }
        let (points, labels): (Vec<[f32; 2]>, Vec<&str>) = match &frame.features {
            Ok(f) => (
                vec![p2(&f.vanishing_point), p2(&f.middle_point)],
                vec!["V", "Mp"],
            ),
            Err(_) => (Vec::new(), Vec::new()),
        };
        rec.log_sim(
            format!("{image}/features"),
            t,
            &Points2D::new(points)
                .with_labels(labels)
                .with_radii([5.0])
                .with_colors([rgba([255, 60, 200, 255])]),
        )?;
        Ok(())
    }
}

/// The layout of a corridor flight: the scene beside the camera image, the features and commands,
/// and the offset and heading over time.
pub fn corridor_blueprint(agent: &str) -> Blueprint {
    let servo = format!("/agents/{agent}/servo");
    Blueprint::new(Layout::horizontal(
        "kestrel",
        vec![
            super::scene::world_view(&[]),
            Layout::vertical(
                "Camera",
                vec![
                    Layout::view(
                        ViewKind::Spatial2D,
                        "Camera image",
                        &format!("/agents/{agent}/camera/image"),
                    ),
                    Layout::view(
                        ViewKind::TimeSeries,
                        "Features",
                        &format!("{servo}/features"),
                    ),
                    Layout::view(
                        ViewKind::TimeSeries,
                        "Commands",
                        &format!("{servo}/controls"),
                    ),
                    Layout::view(
                        ViewKind::TimeSeries,
                        "Offset and heading (simulator)",
                        &format!("{servo}/truth"),
                    ),
                ],
                Some(vec![3.0, 1.0, 1.0, 1.0]),
            ),
        ],
        Some(vec![3.0, 2.0]),
    ))
}
