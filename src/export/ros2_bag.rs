//! A run as a ROS 2 bag, without ROS: an MCAP file with ROS 2's message encoding (CDR, schemas
//! in `ros2msg`), which Foxglove and `ros2 bag` read. Per agent its flown poses
//! (`/<agent>/pose`, `geometry_msgs/msg/PoseStamped`, every recorded sample) and the trajectory it
//! tracked (`/<agent>/plan`, `nav_msgs/msg/Path`, once at time 0); the poses as transforms from
//! `world` (`/tf`, `tf2_msgs/msg/TFMessage`); the run's report (`/kestrel/report`,
//! `std_msgs/msg/String`, at the end). Stamps are simulated time from 0.
//!
//! The CDR writer is by hand: the seven fixed layouts below are a few dozen lines, where a
//! serde-based CDR crate would need mirror types for each.

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::Path;

use crate::mission::Mission;
use crate::record::flown::{BodyPose, FlownError, read_flight};
use crate::trajectory::polynomial::FlightSample;

/// Why a run cannot be written as a bag.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{0}")]
    Flown(#[from] FlownError),
    #[error("cannot read {path}: {source}")]
    Report {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot write {path}: {message}")]
    Write { path: String, message: String },
}

/// What the bag holds.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct BagSummary {
    /// Messages per topic.
    pub topics: BTreeMap<String, u64>,
    /// s.
    pub duration_s: f64,
}

/// Little-endian CDR (XCDR1) after its 4-byte encapsulation header; alignment counts from the
/// byte after the header, as ROS 2's rmw does.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new() -> Self {
        Self(vec![0x00, 0x01, 0x00, 0x00])
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn i32(&mut self, v: i32) {
        self.align(4);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.align(8);
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    /// `std_msgs/Header` at simulated time `t` s.
    fn header(&mut self, t: f64, frame: &str) {
        let ns = (t.max(0.0) * 1e9).round() as u64;
        self.i32((ns / 1_000_000_000) as i32);
        self.u32((ns % 1_000_000_000) as u32);
        self.string(frame);
    }
    /// `geometry_msgs/Pose` (or a Transform: the same five doubles' layout of point + quaternion).
    fn pose(&mut self, p: [f64; 3], q: [f64; 4]) {
        for v in p.into_iter().chain(q) {
            self.f64(v);
        }
    }
}

/// The world frame every pose is in.
const WORLD: &str = "world";
/// Rows of the tracked trajectory kept in `/<agent>/plan`: one every this many samples (10 Hz).
const PLAN_EVERY: usize = 5;

const SEPARATOR: &str =
    "================================================================================\n";
const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const HEADER: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";
const POSE: &str = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n";
const POINT: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
const QUATERNION: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
const POSE_STAMPED: &str = "MSG: geometry_msgs/PoseStamped\nstd_msgs/Header header\nPose pose\n";
const TRANSFORM_STAMPED: &str = "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform\n";
const TRANSFORM: &str = "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n";
const VECTOR3: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";

/// A `ros2msg` schema: the top definition, then each dependency after a separator line.
fn schema(top: &str, dependencies: &[&str]) -> String {
    let mut s = top.to_string();
    for d in dependencies {
        s.push_str(SEPARATOR);
        s.push_str(d);
    }
    s
}

fn pose_stamped(pose: &BodyPose) -> Vec<u8> {
    let mut c = Cdr::new();
    c.header(pose.time, WORLD);
    c.pose(pose.position.into(), pose.rotation);
    c.0
}

fn tf_message(agent: &str, pose: &BodyPose) -> Vec<u8> {
    let mut c = Cdr::new();
    c.u32(1);
    c.header(pose.time, WORLD);
    c.string(agent);
    c.pose(pose.position.into(), pose.rotation);
    c.0
}

fn path_message(reference: &[FlightSample]) -> Vec<u8> {
    let kept: Vec<&FlightSample> = reference
        .iter()
        .enumerate()
        .filter(|(k, _)| k % PLAN_EVERY == 0 || *k + 1 == reference.len())
        .map(|(_, s)| s)
        .collect();
    let mut c = Cdr::new();
    c.header(0.0, WORLD);
    c.u32(kept.len() as u32);
    for s in kept {
        c.header(s.time, WORLD);
        let half = s.yaw / 2.0;
        c.pose(s.position.into(), [0.0, 0.0, half.sin(), half.cos()]);
    }
    c.0
}

fn string_message(text: &str) -> Vec<u8> {
    let mut c = Cdr::new();
    c.string(text);
    c.0
}

/// Writes the run in `run_dir` (flown from `mission`) as an MCAP ROS 2 bag at `out`.
pub fn export(mission: &Mission, run_dir: &Path, out: &Path) -> Result<BagSummary, BagError> {
    let shown = out.display().to_string();
    let fail = |e: mcap::McapError| BagError::Write {
        path: shown.clone(),
        message: e.to_string(),
    };
    let report_path = run_dir.join("report.json");
    let report = std::fs::read_to_string(&report_path).map_err(|source| BagError::Report {
        path: report_path.display().to_string(),
        source,
    })?;
    let flights = mission
        .agents
        .iter()
        .map(|a| read_flight(&run_dir.join(format!("{}.rrd", a.name)), &a.name))
        .collect::<Result<Vec<_>, _>>()?;
    let file = std::fs::File::create(out).map_err(|e| BagError::Write {
        path: shown.clone(),
        message: e.to_string(),
    })?;
    let mut bag = mcap::Writer::new(BufWriter::new(file)).map_err(fail)?;
    let pose_schema = bag
        .add_schema(
            "geometry_msgs/msg/PoseStamped",
            "ros2msg",
            schema(
                "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
                &[HEADER, TIME, POSE, POINT, QUATERNION],
            )
            .as_bytes(),
        )
        .map_err(fail)?;
    let path_schema = bag
        .add_schema(
            "nav_msgs/msg/Path",
            "ros2msg",
            schema(
                "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
                &[HEADER, TIME, POSE_STAMPED, POSE, POINT, QUATERNION],
            )
            .as_bytes(),
        )
        .map_err(fail)?;
    let tf_schema = bag
        .add_schema(
            "tf2_msgs/msg/TFMessage",
            "ros2msg",
            schema(
                "geometry_msgs/TransformStamped[] transforms\n",
                &[
                    TRANSFORM_STAMPED,
                    HEADER,
                    TIME,
                    TRANSFORM,
                    VECTOR3,
                    QUATERNION,
                ],
            )
            .as_bytes(),
        )
        .map_err(fail)?;
    let string_schema = bag
        .add_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        .map_err(fail)?;
    let none = BTreeMap::new();
    let tf = bag
        .add_channel(tf_schema, "/tf", "cdr", &none)
        .map_err(fail)?;
    let report_channel = bag
        .add_channel(string_schema, "/kestrel/report", "cdr", &none)
        .map_err(fail)?;
    let mut topics: BTreeMap<String, u64> = BTreeMap::new();
    let mut sequence = 0u32;
    let mut end = 0.0f64;
    let mut write = |bag: &mut mcap::Writer<_>, channel: u16, t: f64, data: &[u8]| {
        sequence += 1;
        let ns = (t.max(0.0) * 1e9).round() as u64;
        bag.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence,
                log_time: ns,
                publish_time: ns,
            },
            data,
        )
    };
    for (agent, (reference, poses)) in mission.agents.iter().zip(&flights) {
        let pose_topic = format!("/{}/pose", agent.name);
        let plan_topic = format!("/{}/plan", agent.name);
        let pose_channel = bag
            .add_channel(pose_schema, &pose_topic, "cdr", &none)
            .map_err(fail)?;
        let plan_channel = bag
            .add_channel(path_schema, &plan_topic, "cdr", &none)
            .map_err(fail)?;
        write(&mut bag, plan_channel, 0.0, &path_message(reference)).map_err(fail)?;
        *topics.entry(plan_topic).or_default() += 1;
        for pose in poses {
            write(&mut bag, pose_channel, pose.time, &pose_stamped(pose)).map_err(fail)?;
            write(&mut bag, tf, pose.time, &tf_message(&agent.name, pose)).map_err(fail)?;
            end = end.max(pose.time);
        }
        *topics.entry(pose_topic).or_default() += poses.len() as u64;
        *topics.entry("/tf".to_string()).or_default() += poses.len() as u64;
    }
    write(&mut bag, report_channel, end, &string_message(&report)).map_err(fail)?;
    *topics.entry("/kestrel/report".to_string()).or_default() += 1;
    bag.finish().map_err(fail)?;
    Ok(BagSummary {
        topics,
        duration_s: end,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_aligns_from_after_its_header_and_ends_strings_with_a_nul() {
        let mut c = Cdr::new();
        c.string("ab");
        c.f64(1.5);
        // Header, length 3, "ab\0" (7 bytes after the header), one byte of padding to 8, the double.
        let mut expected = vec![0, 1, 0, 0, 3, 0, 0, 0, b'a', b'b', 0, 0];
        expected.extend(1.5f64.to_le_bytes());
        assert_eq!(c.0, expected);
    }
}
