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

/// The reference `agent` tracked, one sample per recorded row, with the heading flown at that
/// row (the body's yaw; 0 where the body was not recorded), in increasing time.
pub fn flown_reference(path: &Path, agent: &str) -> Result<Vec<FlightSample>, FlownError> {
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
    let timeline = super::SIM_TIME.into();
    // Keyed by simulated time in ns: the rows of both entities share their times.
    let mut points: BTreeMap<i64, Vector3<f64>> = BTreeMap::new();
    let mut yaws: BTreeMap<i64, f64> = BTreeMap::new();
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
            for (t, q) in times
                .times_raw()
                .iter()
                .zip(chunk.iter_slices::<[f32; 4]>(quaternions))
            {
                if let Some(&[x, y, z, w]) = q.first() {
                    let (x, y, z, w) = (x as f64, y as f64, z as f64, w as f64);
                    yaws.insert(
                        *t,
                        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z)),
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
    Ok(points
        .into_iter()
        .map(|(t, position)| FlightSample {
            time: t as f64 * 1e-9,
            position,
            yaw: yaws.get(&t).copied().unwrap_or(0.0),
        })
        .collect())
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
        let read = flown_reference(&path, "uav1").expect("a flight");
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
