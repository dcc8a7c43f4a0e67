//! Recording a simulated flight: body pose and trail, the reference, rotor speeds and tracking error on
//! `sim_time`, with a blueprint laying out the 3-D scene beside the time series.

use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rerun::{LineStrips3D, Points3D, Scalars, SeriesLines, Transform3D};

use super::blueprint::{Blueprint, Layout, ViewKind};
use super::rrd::{RecordError, RrdWriter};
use super::scene::rgba;
use crate::dynamics::sim::Sample;

fn v3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Streams one vehicle's flight into a recording (samples should arrive at ≥ 50 Hz of simulated time).
pub struct FlightRecorder {
    agent: String,
    trail: Vec<[f32; 3]>,
    last_trail_log: f64,
}

impl FlightRecorder {
    /// Logs the static parts: the reference path (sampled) and the series styles.
    pub fn new<W: std::io::Write>(
        rec: &mut RrdWriter<W>,
        agent: &str,
        reference_path: &[Vector3<f64>],
        color: [u8; 4],
    ) -> Result<Self, RecordError> {
        rec.log_static(
            format!("agents/{agent}/reference_path"),
            &LineStrips3D::new([reference_path.iter().map(v3).collect::<Vec<_>>()])
                .with_colors([rgba([120, 120, 120, 255])])
                .with_radii([0.01]),
        )?;
        for i in 1..=4 {
            rec.log_static(
                format!("agents/{agent}/rotors/{i}"),
                &SeriesLines::new().with_names([format!("rotor {i} (rpm)")]),
            )?;
        }
        rec.log_static(
            format!("agents/{agent}/tracking_error"),
            &SeriesLines::new()
                .with_names(["tracking error (m)"])
                .with_colors([rgba(color)]),
        )?;
        Ok(Self {
            agent: agent.to_string(),
            trail: Vec::new(),
            last_trail_log: f64::NEG_INFINITY,
        })
    }

    /// Logs one sample with the reference position at that time.
    pub fn record<W: std::io::Write>(
        &mut self,
        rec: &mut RrdWriter<W>,
        sample: &Sample,
        reference: &Vector3<f64>,
    ) -> Result<(), RecordError> {
        let a = &self.agent;
        let t = sample.time;
        let s = &sample.state;
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
            s.world_from_body,
        ));
        rec.log_sim(
            format!("agents/{a}/body"),
            t,
            &Transform3D::from_translation_rotation(
                v3(&s.position),
                rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
            ),
        )?;
        rec.log_sim(
            format!("agents/{a}/reference"),
            t,
            &Points3D::new([v3(reference)])
                .with_radii([0.03])
                .with_colors([rgba([250, 250, 250, 255])]),
        )?;
        for (i, w) in sample.rotor_speeds.iter().enumerate() {
            rec.log_sim(
                format!("agents/{a}/rotors/{}", i + 1),
                t,
                &Scalars::single(*w),
            )?;
        }
        rec.log_sim(
            format!("agents/{a}/tracking_error"),
            t,
            &Scalars::single((s.position - reference).norm()),
        )?;
        self.trail.push(v3(&s.position));
        if t - self.last_trail_log >= 0.2 {
            self.last_trail_log = t;
            rec.log_sim(
                format!("agents/{a}/trail"),
                t,
                &LineStrips3D::new([self.trail.clone()])
                    .with_radii([0.008])
                    .with_colors([rgba([40, 110, 230, 255])]),
            )?;
        }
        Ok(())
    }
}

/// The layout of a flight recording: the scene, and the rotor speeds and tracking error over time.
pub fn flight_blueprint(agent: &str) -> Blueprint {
    Blueprint::new(Layout::horizontal(
        "kestrel",
        vec![
            super::scene::world_view(&[]),
            Layout::vertical(
                "Series",
                vec![
                    Layout::view(
                        ViewKind::TimeSeries,
                        "Rotor speeds",
                        &format!("/agents/{agent}/rotors"),
                    ),
                    Layout::view(
                        ViewKind::TimeSeries,
                        "Tracking error",
                        &format!("/agents/{agent}/tracking_error"),
                    ),
                ],
                None,
            ),
        ],
        Some(vec![3.0, 2.0]),
    ))
}
