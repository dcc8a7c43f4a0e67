//! Reading a flight back from an agent's recording: the reference it tracked at every recorded
//! sample (`agents/<name>/reference`) and the heading it flew (`agents/<name>/body`), on simulated
//! time — what an export to a real vehicle fits.

use std::collections::BTreeMap;
use std::io::BufReader;
use std::path::Path;

use nalgebra::Vector3;
use rerun::external::re_log_encoding::DecoderApp;
use rerun::external::re_log_types::LogMsg;
use rerun::log::Chunk;
use rerun::{Points3D, Transform3D};

use crate::trajectory::polynomial::FlightSample;

/// Failure to read a flight from a recording.
#[derive(Debug, thiserror::Error)]
pub enum FlownError {
    #[error("cannot open {path}: {source}")]
    Open {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} is not a Rerun recording: {message}")]
    Decode { path: String, message: String },
    #[error(
        "{path} has no flight of agent `{agent}` (no agents/{agent}/reference rows on sim_time)"
    )]
    NoFlight { path: String, agent: String },
}

/// The body's pose at one recorded row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    /// Simulated time, s.
    pub time: f64,
    /// m.
    pub position: Vector3<f64>,
    /// world_from_body as a unit quaternion [x, y, z, w].
    pub rotation: [f64; 4],
}

/// The reference `agent` tracked, one sample per recorded row, with the heading flown at that
/// row (the body's yaw; 0 where the body was not recorded), in increasing time.
pub fn flown_reference(path: &Path, agent: &str) -> Result<Vec<FlightSample>, FlownError> {
    read_flight(path, agent).map(|(reference, _)| reference)
}

/// The reference `agent` tracked (as [`flown_reference`]) and the poses its body flew, in
/// increasing time.
pub fn read_flight(
    path: &Path,
    agent: &str,
) -> Result<(Vec<FlightSample>, Vec<BodyPose>), FlownError> {
    let shown = path.display().to_string();
    let file = std::fs::File::open(path).map_err(|source| FlownError::Open {
        path: shown.clone(),
        source,
    })?;
    let decode = |message: String| FlownError::Decode {
        path: shown.clone(),
        message,
    };
    let decoder =
        DecoderApp::decode_eager(BufReader::new(file)).map_err(|e| decode(e.to_string()))?;
    let (reference, body) = (
        format!("/agents/{agent}/reference"),
        format!("/agents/{agent}/body"),
    );
    let positions = Points3D::descriptor_positions().component;
    let quaternions = Transform3D::descriptor_quaternion().component;
    let translations = Transform3D::descriptor_translation().component;
    let timeline = super::SIM_TIME.into();
    // Keyed by simulated time in ns: the rows of both entities share their times.
    let mut points: BTreeMap<i64, Vector3<f64>> = BTreeMap::new();
    let mut poses: BTreeMap<i64, BodyPose> = BTreeMap::new();
    for msg in decoder {
        let msg = msg.map_err(|e| decode(e.to_string()))?;
        let LogMsg::ArrowMsg(_, arrow) = msg else {
            continue;
        };
        let chunk = Chunk::from_arrow_msg(&arrow).map_err(|e| decode(e.to_string()))?;
        let entity = chunk.entity_path().to_string();
        let Some(times) = chunk.timelines().get(&timeline) else {
            continue;
        };
        if entity == reference {
            for (t, p) in times
                .times_raw()
                .iter()
                .zip(chunk.iter_slices::<[f32; 3]>(positions))
            {
                if let Some(p) = p.first() {
                    points.insert(*t, Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64));
                }
            }
        } else if entity == body {
            let rows = chunk
                .iter_slices::<[f32; 4]>(quaternions)
                .zip(chunk.iter_slices::<[f32; 3]>(translations));
            for (t, (q, p)) in times.times_raw().iter().zip(rows) {
                if let (Some(&[x, y, z, w]), Some(&[px, py, pz])) = (q.first(), p.first()) {
                    poses.insert(
                        *t,
                        BodyPose {
                            time: *t as f64 * 1e-9,
                            position: Vector3::new(px as f64, py as f64, pz as f64),
                            rotation: [x as f64, y as f64, z as f64, w as f64],
                        },
                    );
                }
            }
        }
    }
    if points.is_empty() {
        return Err(FlownError::NoFlight {
            path: shown,
            agent: agent.to_string(),
        });
    }
    let yaw = |p: &BodyPose| {
        let [x, y, z, w] = p.rotation;
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    };
    let reference = points
        .into_iter()
        .map(|(t, position)| FlightSample {
            time: t as f64 * 1e-9,
            position,
            yaw: poses.get(&t).map_or(0.0, yaw),
        })
        .collect();
    Ok((reference, poses.into_values().collect()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::quadrotor::QuadrotorParams;
    use crate::dynamics::sim::{SimSettings, Vehicle};
    use crate::record::RrdWriter;
    use crate::record::flight::FlightRecorder;
    use nalgebra::{Matrix3, Rotation3};

    #[test]
    fn a_recorded_flight_reads_back_as_it_was_recorded() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("uav1.rrd");
        let hovering = Vehicle::hovering(
            QuadrotorParams::crazyflie(),
            SimSettings::default(),
            Vector3::new(0.0, 0.0, 1.0),
            0.0,
        )
        .sample();
        let mut expected = Vec::new();
        {
            let mut rec = RrdWriter::create(&path, "flown-test", "uav1").expect("writer");
            let mut flight =
                FlightRecorder::new(&mut rec, "uav1", &[], [0, 0, 255, 255]).expect("recorder");
            for k in 0..157 {
                let mut sample = hovering;
                sample.time = (k + 1) as f64 * 0.02;
                let yaw = 0.01 * k as f64 - 0.5;
                sample.state.world_from_body =
                    Matrix3::from(Rotation3::from_axis_angle(&Vector3::z_axis(), yaw));
                let reference = Vector3::new(sample.time, 2.0 - sample.time, 1.0);
                flight
                    .record(&mut rec, &sample, &reference)
                    .expect("record");
                expected.push((sample.time, reference, yaw));
            }
            flight.flush(&mut rec).expect("flush");
        }
        let (read, body) = read_flight(&path, "uav1").expect("a flight");
        assert_eq!(body.len(), expected.len());
        for (b, (t, _, yaw)) in body.iter().zip(&expected) {
            assert!(
                (b.time - t).abs() < 1e-9 && (b.position - hovering.state.position).norm() < 1e-6
            );
            let [_, _, z, w] = b.rotation;
            assert!((2.0 * z.atan2(w) - yaw).abs() < 1e-5);
        }
        assert_eq!(read.len(), expected.len());
        for (s, (t, p, yaw)) in read.iter().zip(&expected) {
            assert!((s.time - t).abs() < 1e-9);
            assert!((s.position - p).norm() < 1e-5);
            assert!((s.yaw - yaw).abs() < 1e-5, "{} against {yaw}", s.yaw);
        }
        assert!(matches!(
            flown_reference(&path, "uav2"),
            Err(FlownError::NoFlight { .. })
        ));
    }
}
