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

/// Rows buffered before they are written as one chunk per entity (2 s at 50 Hz). A chunk's cost is
/// mostly fixed (schema, encoding, the footer's manifest): with 25 rows the recording took about a
/// third of a 32-agent run's CPU, with 100 the run is 1.4× faster.
const BATCH: usize = 100;
/// Rows between two states of the trail (0.5 s at 50 Hz): the viewer shows it growing at that pace.
const TRAIL_EVERY: usize = 25;
/// Simulated time between points of the trail, s.
const TRAIL_SPACING: f64 = 0.1;

/// Streams one vehicle's flight into a recording (samples should arrive at ≥ 50 Hz of simulated
/// time). Rows are buffered and written in batches; call [`FlightRecorder::flush`] at the end.
pub struct FlightRecorder {
    agent: String,
    trail: Vec<[f32; 3]>,
    last_trail_point: f64,
    rows: Vec<Row>,
    /// Rows recorded before the buffered ones.
    written: usize,
    /// Whether rows carry rotor speeds (a simulated vehicle's) or not (a measured one's).
    rotors: bool,
}

/// One recorded pose with the reference position at its time.
#[derive(Debug, Clone, Copy)]
struct Row {
    time: f64,
    position: Vector3<f64>,
    world_from_body: nalgebra::Matrix3<f64>,
    rotor_speeds: nalgebra::Vector4<f64>,
    reference: Vector3<f64>,
}

impl FlightRecorder {
    /// Logs the static parts: the reference path (sampled) and the series styles.
    pub fn new<W: std::io::Write>(
        rec: &mut RrdWriter<W>,
        agent: &str,
        reference_path: &[Vector3<f64>],
        color: [u8; 4],
    ) -> Result<Self, RecordError> {
        Self::with_rotors(rec, agent, reference_path, color, true)
    }

    /// As [`FlightRecorder::new`] for a vehicle whose poses are measured (a real flight): no
    /// rotor speeds, rows given by [`FlightRecorder::record_pose`].
    pub fn measured<W: std::io::Write>(
        rec: &mut RrdWriter<W>,
        agent: &str,
        reference_path: &[Vector3<f64>],
        color: [u8; 4],
    ) -> Result<Self, RecordError> {
        Self::with_rotors(rec, agent, reference_path, color, false)
    }

    fn with_rotors<W: std::io::Write>(
        rec: &mut RrdWriter<W>,
        agent: &str,
        reference_path: &[Vector3<f64>],
        color: [u8; 4],
        rotors: bool,
    ) -> Result<Self, RecordError> {
        if !reference_path.is_empty() {
            rec.log_static(
                format!("agents/{agent}/reference_path"),
                &LineStrips3D::new([reference_path.iter().map(v3).collect::<Vec<_>>()])
                    .with_colors([rgba([120, 120, 120, 255])])
                    .with_radii([0.01]),
            )?;
        }
        for i in (1..=4).filter(|_| rotors) {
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
            written: 0,
            rotors,
        })
    }

    /// Records one sample with the reference position at that time.
    pub fn record<W: std::io::Write>(
        &mut self,
        rec: &mut RrdWriter<W>,
        sample: &Sample,
        reference: &Vector3<f64>,
    ) -> Result<(), RecordError> {
        self.push(
            rec,
            Row {
                time: sample.time,
                position: sample.state.position,
                world_from_body: sample.state.world_from_body,
                rotor_speeds: sample.rotor_speeds,
                reference: *reference,
            },
        )
    }

    /// Records one measured pose at `time` s with the reference position at that time.
    pub fn record_pose<W: std::io::Write>(
        &mut self,
        rec: &mut RrdWriter<W>,
        time: f64,
        position: &Vector3<f64>,
        world_from_body: &nalgebra::Matrix3<f64>,
        reference: &Vector3<f64>,
    ) -> Result<(), RecordError> {
        self.push(
            rec,
            Row {
                time,
                position: *position,
                world_from_body: *world_from_body,
                rotor_speeds: nalgebra::Vector4::zeros(),
                reference: *reference,
            },
        )
    }

    fn push<W: std::io::Write>(
        &mut self,
        rec: &mut RrdWriter<W>,
        row: Row,
    ) -> Result<(), RecordError> {
        self.rows.push(row);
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
            .map(|s| {
                let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(
                    s.world_from_body,
                ));
                Transform3D::from_translation_rotation(
                    v3(&s.position),
                    rerun::Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32]),
                )
            })
            .collect();
        let times: Vec<f64> = rows.iter().map(|s| s.time).collect();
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
            .map(|r| {
                Points3D::new([v3(&r.reference)])
                    .with_radii([0.03])
                    .with_colors([rgba([250, 250, 250, 255])])
            })
            .collect();
        let refs: Vec<&dyn rerun::AsComponents> = references.iter().map(|b| b as _).collect();
        rec.log_sim_batch(format!("agents/{a}/reference"), &batch(&times, &refs))?;
        for i in (0..4).filter(|_| self.rotors) {
            let speeds: Vec<Scalars> = rows
                .iter()
                .map(|s| Scalars::single(s.rotor_speeds[i]))
                .collect();
            let refs: Vec<&dyn rerun::AsComponents> = speeds.iter().map(|b| b as _).collect();
            rec.log_sim_batch(
                format!("agents/{a}/rotors/{}", i + 1),
                &batch(&times, &refs),
            )?;
        }
        let errors: Vec<Scalars> = rows
            .iter()
            .map(|s| Scalars::single((s.position - s.reference).norm()))
            .collect();
        let refs: Vec<&dyn rerun::AsComponents> = errors.iter().map(|b| b as _).collect();
        rec.log_sim_batch(format!("agents/{a}/tracking_error"), &batch(&times, &refs))?;
        let altitudes: Vec<Scalars> = rows.iter().map(|s| Scalars::single(s.position.z)).collect();
        let refs: Vec<&dyn rerun::AsComponents> = altitudes.iter().map(|b| b as _).collect();
        rec.log_sim_batch(format!("agents/{a}/altitude"), &batch(&times, &refs))?;
        // The trail as it stands every TRAIL_EVERY rows and at the last row, in one chunk.
        let mut trails = Vec::new();
        for (k, s) in rows.iter().enumerate() {
            if s.time - self.last_trail_point >= TRAIL_SPACING - 1e-9 {
                self.last_trail_point = s.time;
                self.trail.push(v3(&s.position));
            }
            if (self.written + k + 1).is_multiple_of(TRAIL_EVERY) || k + 1 == rows.len() {
                trails.push((
                    s.time,
                    LineStrips3D::new([self.trail.clone()])
                        .with_radii([0.008])
                        .with_colors([rgba([40, 110, 230, 255])]),
                ));
            }
        }
        self.written += rows.len();
        let refs: Vec<(f64, &dyn rerun::AsComponents)> =
            trails.iter().map(|(t, strip)| (*t, strip as _)).collect();
        rec.log_sim_batch(format!("agents/{a}/trail"), &refs)?;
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

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::dynamics::quadrotor::QuadrotorParams;
    use crate::dynamics::sim::{SimSettings, Vehicle};
    use rerun::external::arrow::array::AsArray;
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::external::re_log_types::LogMsg;
    use rerun::log::Chunk;

    /// Per entity of a recording: the simulated times of its rows (ns), and for the trail the
    /// number of points of each row's strip.
    fn rows_of(bytes: &[u8]) -> (BTreeMap<String, Vec<i64>>, Vec<usize>) {
        let mut times: BTreeMap<String, Vec<i64>> = BTreeMap::new();
        let mut trail_points = Vec::new();
        let decoder = DecoderApp::decode_eager(bytes).expect("an rrd stream");
        for msg in decoder {
            let LogMsg::ArrowMsg(_, arrow) = msg.expect("every message decodes") else {
                continue;
            };
            let chunk = Chunk::from_arrow_msg(&arrow).expect("a chunk");
            let entity = chunk.entity_path().to_string();
            if let Some(column) = chunk.timelines().get(&super::super::SIM_TIME.into()) {
                times
                    .entry(entity.clone())
                    .or_default()
                    .extend(column.times_raw());
            }
            if entity.ends_with("/trail") {
                let strips = LineStrips3D::descriptor_strips().component;
                let rows = chunk.components().get_array(strips).expect("strips");
                let per_strip = rows.values().as_list::<i32>();
                trail_points.extend(per_strip.offsets().lengths());
            }
        }
        (times, trail_points)
    }

    #[test]
    fn rows_are_written_in_batches_and_the_trail_grows_every_half_second() {
        let hovering = Vehicle::hovering(
            QuadrotorParams::crazyflie(),
            SimSettings::default(),
            Vector3::new(0.0, 0.0, 1.0),
            0.0,
        )
        .sample();
        let mut rec = RrdWriter::new(Vec::new(), "flight-test", "uav1").expect("writer");
        let mut flight =
            FlightRecorder::new(&mut rec, "uav1", &[], [0, 0, 255, 255]).expect("recorder");
        // 230 rows at 50 Hz along x: two full batches and a partial one, flushed at the end.
        let rows = 230;
        for k in 0..rows {
            let mut sample = hovering;
            sample.time = (k + 1) as f64 * 0.02;
            sample.state.position.x = sample.time;
            let reference = sample.state.position;
            flight
                .record(&mut rec, &sample, &reference)
                .expect("record");
        }
        flight.flush(&mut rec).expect("flush");
        let bytes = rec.finish().expect("finish");
        let (times, trail_points) = rows_of(&bytes);
        let ns = |row: usize| ((row + 1) as f64 * 0.02 * 1e9).round() as i64;
        for entity in [
            "body",
            "reference",
            "rotors/1",
            "rotors/4",
            "tracking_error",
            "altitude",
        ] {
            let t = &times[&format!("/agents/uav1/{entity}")];
            assert_eq!(t.len(), rows, "{entity}");
            assert_eq!(t.first(), Some(&ns(0)), "{entity}");
        }
        // The trail as it stood every 25 rows, and at the last row.
        let expected: Vec<i64> = (0..rows)
            .filter(|k| (k + 1) % TRAIL_EVERY == 0 || k + 1 == rows)
            .map(ns)
            .collect();
        assert_eq!(times["/agents/uav1/trail"], expected);
        // A point every 0.1 s (5 rows), from the first row on.
        let points: Vec<usize> = (0..rows)
            .filter(|k| (k + 1) % TRAIL_EVERY == 0 || k + 1 == rows)
            .map(|k| k / 5 + 1)
            .collect();
        assert_eq!(trail_points, points);
    }
}
