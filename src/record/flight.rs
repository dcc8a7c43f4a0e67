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

/// Rows buffered before they are written as one chunk per entity (0.5 s at 50 Hz).
const BATCH: usize = 25;
/// Simulated time between points of the trail, s.
const TRAIL_SPACING: f64 = 0.1;

/// Streams one vehicle's flight into a recording (samples should arrive at ≥ 50 Hz of simulated
/// time). Rows are buffered and written in batches; call [`FlightRecorder::flush`] at the end.
pub struct FlightRecorder {
    agent: String,
    trail: Vec<[f32; 3]>,
    last_trail_point: f64,
    rows: Vec<(Sample, Vector3<f64>)>,
}

impl FlightRecorder {
    /// Logs the static parts: the reference path (sampled) and the series styles.
    pub fn new<W: std::io::Write>(
        rec: &mut RrdWriter<W>,
        agent: &str,
        reference_path: &[Vector3<f64>],
        color: [u8; 4],
    ) -> Result<Self, RecordError> {
        if !reference_path.is_empty() {
            rec.log_static(
                format!("agents/{agent}/reference_path"),
                &LineStrips3D::new([reference_path.iter().map(v3).collect::<Vec<_>>()])
                    .with_colors([rgba([120, 120, 120, 255])])
                    .with_radii([0.01]),
            )?;
        }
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
        rec.log_static(
            format!("agents/{agent}/altitude"),
            &SeriesLines::new()
                .with_names([format!("{agent} altitude (m)")])
                .with_colors([rgba(color)]),
        )?;
        Ok(Self {
            agent: agent.to_string(),
            trail: Vec::new(),
            last_trail_point: f64::NEG_INFINITY,
            rows: Vec::with_capacity(BATCH),
        })
    }

    /// Records one sample with the reference position at that time.
    pub fn record<W: std::io::Write>(
        &mut self,
        rec: &mut RrdWriter<W>,
        sample: &Sample,
        reference: &Vector3<f64>,
    ) -> Result<(), RecordError> {
        self.rows.push((*sample, *reference));
        if self.rows.len() >= BATCH {
            self.flush(rec)?;
        }
        Ok(())
    }

    /// Writes the buffered rows.
    pub fn flush<W: std::io::Write>(&mut self, rec: &mut RrdWriter<W>) -> Result<(), RecordError> {
        if self.rows.is_empty() {
            return Ok(());
        }
        let a = self.agent.clone();
        let rows = std::mem::take(&mut self.rows);
        let bodies: Vec<Transform3D> = rows
            .iter()
            .map(|(sample, _)| {
                let s = &sample.state;
                let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                    s.world_from_body,
                ));
                Transform3D::from_translation_rotation(
                    v3(&s.position),
                    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
                )
            })
            .collect();
        let times: Vec<f64> = rows.iter().map(|(s, _)| s.time).collect();
        fn batch<'v>(
            times: &[f64],
            values: &[&'v dyn rerun::AsComponents],
        ) -> Vec<(f64, &'v dyn rerun::AsComponents)> {
            times.iter().copied().zip(values.iter().copied()).collect()
        }
        let refs: Vec<&dyn rerun::AsComponents> = bodies.iter().map(|b| b as _).collect();
        rec.log_sim_batch(format!("agents/{a}/body"), &batch(&times, &refs))?;
        let references: Vec<Points3D> = rows
            .iter()
            .map(|(_, r)| {
                Points3D::new([v3(r)])
                    .with_radii([0.03])
                    .with_colors([rgba([250, 250, 250, 255])])
            })
            .collect();
        let refs: Vec<&dyn rerun::AsComponents> = references.iter().map(|b| b as _).collect();
        rec.log_sim_batch(format!("agents/{a}/reference"), &batch(&times, &refs))?;
        for i in 0..4 {
            let speeds: Vec<Scalars> = rows
                .iter()
                .map(|(s, _)| Scalars::single(s.rotor_speeds[i]))
                .collect();
            let refs: Vec<&dyn rerun::AsComponents> = speeds.iter().map(|b| b as _).collect();
            rec.log_sim_batch(
                format!("agents/{a}/rotors/{}", i + 1),
                &batch(&times, &refs),
            )?;
        }
        let errors: Vec<Scalars> = rows
            .iter()
            .map(|(s, r)| Scalars::single((s.state.position - r).norm()))
            .collect();
        let refs: Vec<&dyn rerun::AsComponents> = errors.iter().map(|b| b as _).collect();
        rec.log_sim_batch(format!("agents/{a}/tracking_error"), &batch(&times, &refs))?;
        let altitudes: Vec<Scalars> = rows
            .iter()
            .map(|(s, _)| Scalars::single(s.state.position.z))
            .collect();
        let refs: Vec<&dyn rerun::AsComponents> = altitudes.iter().map(|b| b as _).collect();
        rec.log_sim_batch(format!("agents/{a}/altitude"), &batch(&times, &refs))?;
        for (s, _) in &rows {
            if s.time - self.last_trail_point >= TRAIL_SPACING - 1e-9 {
                self.last_trail_point = s.time;
                self.trail.push(v3(&s.state.position));
            }
        }
        if let Some(last) = times.last() {
            rec.log_sim(
                format!("agents/{a}/trail"),
                *last,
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
