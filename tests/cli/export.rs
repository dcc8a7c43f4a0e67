//! `kestrel export`: a flown run's Crazyswarm2 trajectories re-evaluated from the CSVs (as
//! Crazyswarm2 reads them) against the run's recordings, their memory, joints and separations, and
//! `fly.py` run against a stand-in for Crazyswarm2's Python API on virtual time; its ROS 2 bag
//! decoded message by message (CDR read here, independently of the writer) against the run.

use std::path::Path;

use kestrel::record::flown::{flown_reference, read_flight};
use nalgebra::Vector3;
use serde_json::Value;

use crate::support::{run, run_ok};

/// The pieces of a Crazyswarm2 CSV: the header, then duration and 4 × 8 ascending coefficients.
fn read_csv(path: &Path) -> Vec<(f64, [[f64; 8]; 4])> {
    let text = std::fs::read_to_string(path).expect("a CSV");
    let mut lines = text.lines();
    let header = lines.next().expect("a header");
    assert!(header.starts_with("Duration,x^0,x^1"), "{header}");
    assert_eq!(header.split(',').count(), 33);
    lines
        .map(|line| {
            let v: Vec<f64> = line
                .split(',')
                .map(|x| x.parse().expect("a number"))
                .collect();
            assert_eq!(v.len(), 33, "{line}");
            let mut c = [[0.0; 8]; 4];
            for (axis, row) in c.iter_mut().enumerate() {
                row.copy_from_slice(&v[1 + 8 * axis..9 + 8 * axis]);
            }
            (v[0], c)
        })
        .collect()
}

/// The `d`-th derivative of Σ cᵢ sⁱ at s.
fn poly(c: &[f64; 8], s: f64, d: usize) -> f64 {
    (d..8)
        .map(|i| {
            let f: f64 = (i + 1 - d..=i).map(|k| k as f64).product();
            f * c[i] * s.powi((i - d) as i32)
        })
        .sum()
}

/// Position at `t` of a piecewise trajectory (clamped to its end).
fn position(pieces: &[(f64, [[f64; 8]; 4])], t: f64) -> Vector3<f64> {
    let mut start = 0.0;
    for (k, (duration, c)) in pieces.iter().enumerate() {
        if t < start + duration || k + 1 == pieces.len() {
            let s = (t - start).clamp(0.0, *duration);
            return Vector3::new(poly(&c[0], s, 0), poly(&c[1], s, 0), poly(&c[2], s, 0));
        }
        start += duration;
    }
    Vector3::zeros()
}

/// A stand-in for Crazyswarm2's `crazyflie_py`: it loads trajectories as `uav_trajectory.py` does
/// (33 columns after a header), keeps virtual time, and logs every call as a JSON line.
const FAKE_CRAZYFLIE_PY: &str = r#"
import json, os
LOG = open(os.environ["FAKE_LOG"], "w")
NOW = [0.0]

def log(**kw):
    kw["t"] = round(NOW[0], 6)
    LOG.write(json.dumps(kw) + "\n")
    LOG.flush()

class TimeHelper:
    def time(self):
        return NOW[0]
    def sleep(self, s):
        assert s >= 0
        NOW[0] += s

class Crazyflie:
    def __init__(self, name):
        self.prefix = "/" + name
    def uploadTrajectory(self, trajectoryId, pieceOffset, trajectory):
        log(call="upload", cf=self.prefix[1:], id=trajectoryId, offset=pieceOffset,
            pieces=trajectory.n_pieces(), duration=trajectory.duration)
    def startTrajectory(self, trajectoryId, timescale=1.0, reverse=False, relative=True):
        log(call="start", cf=self.prefix[1:], id=trajectoryId, relative=relative, timescale=timescale)
    def goTo(self, goal, yaw, duration, relative=False, groupMask=0):
        log(call="goto", cf=self.prefix[1:], goal=list(goal), yaw=yaw)

class Server:
    def __init__(self, names):
        self.crazyflies = [Crazyflie(n) for n in names]
    def takeoff(self, targetHeight, duration):
        log(call="takeoff")
    def land(self, targetHeight, duration):
        log(call="land")
    def startTrajectory(self, trajectoryId, timescale=1.0, reverse=False, relative=True, groupMask=0):
        log(call="broadcast", id=trajectoryId, relative=relative)

class Crazyswarm:
    def __init__(self):
        self.timeHelper = TimeHelper()
        self.allcfs = Server(os.environ["FAKE_NAMES"].split(","))
"#;

const FAKE_UAV_TRAJECTORY: &str = r#"
import csv

class Trajectory:
    def loadcsv(self, filename):
        with open(filename) as f:
            rows = list(csv.reader(f))[1:]
        assert all(len(r) >= 33 for r in rows)
        self.polynomials = [[float(x) for x in r[:33]] for r in rows]
        self.duration = sum(r[0] for r in self.polynomials)
    def n_pieces(self):
        return len(self.polynomials)
"#;

/// Runs the exported `fly.py` against the stand-in; returns its calls.
fn fly_with_fake_crazyswarm2(out: &Path, names: &[String]) -> Option<Vec<Value>> {
    let python = std::process::Command::new("python3")
        .arg("--version")
        .output()
        .ok()?;
    if !python.status.success() {
        return None;
    }
    let fake = out.join("fake");
    std::fs::create_dir_all(fake.join("crazyflie_py")).expect("fake package");
    std::fs::write(fake.join("crazyflie_py/__init__.py"), FAKE_CRAZYFLIE_PY).expect("write");
    std::fs::write(
        fake.join("crazyflie_py/uav_trajectory.py"),
        FAKE_UAV_TRAJECTORY,
    )
    .expect("write");
    let log = out.join("calls.jsonl");
    let status = std::process::Command::new("python3")
        .arg(out.join("fly.py"))
        .env("PYTHONPATH", &fake)
        .env("FAKE_LOG", &log)
        .env("FAKE_NAMES", names.join(","))
        .status()
        .expect("python3 runs");
    assert!(status.success(), "fly.py failed");
    Some(
        std::fs::read_to_string(&log)
            .expect("the calls")
            .lines()
            .map(|l| serde_json::from_str(l).expect("a JSON call"))
            .collect(),
    )
}

/// Exports the run in `run_dir` (of `mission`, whose report is `report`) and checks everything the
/// export promises against the run itself.
pub fn assert_exports_to_crazyswarm2(mission: &Path, run_dir: &Path, report: &Value) {
    let out = run_dir.join("crazyswarm2");
    let res = run_ok(&[
        "export",
        run_dir.to_str().expect("utf-8"),
        "--format",
        "crazyswarm2",
        "-o",
        out.to_str().expect("utf-8"),
        "--mission",
        mission.to_str().expect("utf-8"),
        "--json",
    ]);
    let export: Value = serde_json::from_slice(&res.stdout).expect("JSON");
    let m = kestrel::mission::load(mission).expect("the mission");
    let sim_time = report["sim_time_s"].as_f64().expect("sim time");
    let mut trajectories = Vec::new();
    for (agent, exported) in m
        .agents
        .iter()
        .zip(export["agents"].as_array().expect("agents"))
    {
        let name = &agent.name;
        assert_eq!(exported["name"], name.as_str());
        let pieces = read_csv(&out.join(format!("{name}.csv")));
        // From the run's time 0 to its end: one broadcast start keeps the run's timing.
        let duration: f64 = pieces.iter().map(|p| p.0).sum();
        assert!(
            (duration - sim_time).abs() < 0.05,
            "{name}: {duration} s against {sim_time} s"
        );
        // Within 2 cm of the reference the agent tracked, at every recorded sample.
        let flown = flown_reference(&run_dir.join(format!("{name}.rrd")), name).expect("flight");
        let worst = flown
            .iter()
            .map(|s| (position(&pieces, s.time) - s.position).norm())
            .fold(0.0, f64::max);
        assert!(worst <= 0.0201, "{name}: {worst} m off the flight");
        assert!(
            (position(&pieces, 0.0) - agent.start).norm() < 0.0201,
            "{name} starts elsewhere"
        );
        // Position, velocity and acceleration continuous at every joint.
        for w in pieces.windows(2) {
            for d in 0..3 {
                for axis in 0..4 {
                    let gap = (poly(&w[0].1[axis], w[0].0, d) - poly(&w[1].1[axis], 0.0, d)).abs();
                    assert!(
                        gap < 1e-5 * 10f64.powi(d as i32),
                        "{name}: a joint jumps by {gap} (d{d})"
                    );
                }
            }
        }
        // Memory: one upload of at most 31 pieces, or parts of at most 15 that make up the whole.
        let parts = exported["parts"].as_array().expect("parts");
        if parts.len() == 1 {
            assert!(
                pieces.len() <= 31,
                "{name}: {} pieces in one upload",
                pieces.len()
            );
        } else {
            let mut joined = Vec::new();
            for (k, part) in parts.iter().enumerate() {
                let file = out.join(format!("{name}.part{}.csv", k + 1));
                assert_eq!(part["file"].as_str(), file.to_str());
                let p = read_csv(&file);
                assert!(p.len() <= 15, "{name} part {k}: {} pieces", p.len());
                let start: f64 = joined.iter().map(|x: &(f64, [[f64; 8]; 4])| x.0).sum();
                let listed = part["start_s"].as_f64().expect("start");
                assert!(
                    (start - listed).abs() < 1e-6,
                    "{name} part {k} starts at {listed}"
                );
                joined.extend(p);
            }
            assert_eq!(joined, pieces, "{name}: the parts are not the whole");
        }
        trajectories.push(pieces);
    }
    // The exported trajectories keep the mission's separations, sampled every 10 ms.
    let mut t = 0.0;
    while t <= sim_time {
        let p: Vec<Vector3<f64>> = trajectories.iter().map(|x| position(x, t)).collect();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let required = m.agents[i].safety_radius + m.agents[j].safety_radius;
                let d = (p[i] - p[j]).norm();
                assert!(
                    d >= required,
                    "{} and {} {d} m apart at {t} s",
                    m.agents[i].name,
                    m.agents[j].name
                );
            }
        }
        t += 0.01;
    }
    // crazyflies.yaml: a robot per agent at its start.
    let yaml = std::fs::read_to_string(out.join("crazyflies.yaml")).expect("yaml");
    for a in &m.agents {
        assert!(
            yaml.contains(&format!("\n  {}:\n", a.name)),
            "{} missing",
            a.name
        );
        assert!(yaml.contains(&format!(
            "initial_position: [{}, {}, 0]",
            a.start.x, a.start.y
        )));
    }
    // fly.py against the stand-in: every part uploaded before it starts, into a half of the memory
    // no running part uses, started at its time, the first ones by one broadcast, absolute.
    let names: Vec<String> = m.agents.iter().map(|a| a.name.clone()).collect();
    let Some(calls) = fly_with_fake_crazyswarm2(&out, &names) else {
        eprintln!("python3 not found: fly.py not run");
        return;
    };
    let broadcast = calls
        .iter()
        .position(|c| c["call"] == "broadcast")
        .expect("one broadcast start");
    assert_eq!(calls[broadcast]["relative"], false);
    let t0 = calls[broadcast]["t"].as_f64().expect("time");
    for (a, exported) in names
        .iter()
        .zip(export["agents"].as_array().expect("agents"))
    {
        let parts = exported["parts"].as_array().expect("parts");
        let mine: Vec<&Value> = calls.iter().filter(|c| c["cf"] == a.as_str()).collect();
        let agent = m.agents.iter().find(|x| &x.name == a).expect("the agent");
        let goto = mine
            .iter()
            .find(|c| c["call"] == "goto")
            .expect("a goTo to the start");
        let goal: Vec<f64> = goto["goal"]
            .as_array()
            .expect("goal")
            .iter()
            .map(|v| v.as_f64().expect("m"))
            .collect();
        assert!(
            (Vector3::new(goal[0], goal[1], goal[2]) - agent.start).norm() < 1e-9,
            "{a}: {goal:?}"
        );
        assert!((goto["yaw"].as_f64().expect("yaw") - agent.yaw).abs() < 1e-9);
        assert!(
            goto["t"].as_f64().expect("t") < t0,
            "{a}: at its start before the broadcast"
        );
        let uploads: Vec<&&Value> = mine.iter().filter(|c| c["call"] == "upload").collect();
        let starts: Vec<&&Value> = mine.iter().filter(|c| c["call"] == "start").collect();
        assert_eq!(uploads.len(), parts.len(), "{a}: {mine:?}");
        assert_eq!(starts.len(), parts.len() - 1, "{a}: {mine:?}");
        for (k, part) in parts.iter().enumerate() {
            let up = uploads[k];
            assert_eq!(up["id"], 1 + k % 2);
            let (offset, n) = (
                up["offset"].as_u64().expect("offset"),
                up["pieces"].as_u64().expect("n"),
            );
            assert!(
                offset + n <= 31,
                "{a} part {k}: pieces {offset}..{}",
                offset + n
            );
            let start = part["start_s"].as_f64().expect("start");
            if k > 0 {
                let s = starts[k - 1];
                assert_eq!(s["id"], 1 + k % 2);
                assert_eq!(s["relative"], false);
                let at = s["t"].as_f64().expect("t") - t0;
                assert!(
                    (at - start).abs() < 1e-6,
                    "{a} part {k} started at {at} s, not {start} s"
                );
                // Uploaded before it starts, after the part that used its half ended.
                assert!(up["t"].as_f64().expect("t") <= s["t"].as_f64().expect("t"));
                if k >= 2 {
                    let freed = parts[k - 1]["start_s"].as_f64().expect("start");
                    assert!(
                        up["t"].as_f64().expect("t") - t0 >= freed - 1e-6,
                        "{a} part {k} overwrote a running part"
                    );
                }
            }
        }
    }
    assert_eq!(calls.last().map(|c| &c["call"]), Some(&Value::from("land")));
}

/// A little-endian CDR reader over one message (after its 4-byte header).
struct CdrReader<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> CdrReader<'a> {
    fn new(data: &'a [u8]) -> Self {
        assert_eq!(&data[..4], &[0, 1, 0, 0], "CDR little-endian encapsulation");
        Self { data, at: 4 }
    }
    fn take(&mut self, n: usize) -> &'a [u8] {
        while !(self.at - 4).is_multiple_of(n) {
            self.at += 1;
        }
        let s = &self.data[self.at..self.at + n];
        self.at += n;
        s
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take(4).try_into().expect("4 bytes"))
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take(8).try_into().expect("8 bytes"))
    }
    fn string(&mut self) -> String {
        let n = self.u32() as usize;
        let s = &self.data[self.at..self.at + n];
        self.at += n;
        assert_eq!(s.last(), Some(&0), "a NUL-terminated string");
        String::from_utf8(s[..n - 1].to_vec()).expect("UTF-8")
    }
    /// A header: stamp in s, frame id.
    fn header(&mut self) -> (f64, String) {
        let sec = self.u32() as f64;
        let nanosec = self.u32() as f64;
        (sec + nanosec * 1e-9, self.string())
    }
    fn point_and_quaternion(&mut self) -> ([f64; 3], [f64; 4]) {
        (
            [self.f64(), self.f64(), self.f64()],
            [self.f64(), self.f64(), self.f64(), self.f64()],
        )
    }
    fn done(&self) -> bool {
        self.at == self.data.len()
    }
}

#[test]
fn a_run_exports_to_a_ros2_bag_of_its_poses_plans_transforms_and_report() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let mission = crate::run_mission::mission("two_rooms.toml");
    let (code, report, _) = crate::run_mission::run_to_end(&mission, &out, &[]);
    assert_eq!(code, 0, "{report:#}");
    // The same run for two Crazyflies, too.
    assert_exports_to_crazyswarm2(Path::new(&mission), &out, &report);
    let bag = dir.path().join("run.mcap");
    run_ok(&[
        "export",
        out.to_str().expect("utf-8"),
        "--format",
        "ros2-bag",
        "-o",
        bag.to_str().expect("utf-8"),
    ]);
    let bytes = std::fs::read(&bag).expect("the bag");
    let m = kestrel::mission::load(Path::new(&mission)).expect("the mission");
    type Stamped = (f64, [f64; 3], [f64; 4]);
    let mut poses: std::collections::BTreeMap<String, Vec<Stamped>> = Default::default();
    let mut transforms: std::collections::BTreeMap<String, usize> = Default::default();
    let mut plans: std::collections::BTreeMap<String, usize> = Default::default();
    let mut reports = Vec::new();
    for message in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let message = message.expect("a message");
        let channel = &message.channel;
        assert_eq!(channel.message_encoding, "cdr");
        let schema = channel.schema.as_ref().expect("a schema");
        assert_eq!(schema.encoding, "ros2msg");
        let t = message.log_time as f64 * 1e-9;
        let mut r = CdrReader::new(&message.data);
        let topic = channel.topic.as_str();
        match schema.name.as_str() {
            "geometry_msgs/msg/PoseStamped" => {
                let agent = topic.trim_start_matches('/').trim_end_matches("/pose");
                let (stamp, frame) = r.header();
                assert!((stamp - t).abs() < 1e-6 && frame == "world", "{topic}");
                let (p, q) = r.point_and_quaternion();
                poses
                    .entry(agent.to_string())
                    .or_default()
                    .push((stamp, p, q));
            }
            "nav_msgs/msg/Path" => {
                r.header();
                let n = r.u32() as usize;
                for _ in 0..n {
                    r.header();
                    r.point_and_quaternion();
                }
                *plans.entry(topic.to_string()).or_default() += n;
            }
            "tf2_msgs/msg/TFMessage" => {
                assert_eq!(topic, "/tf");
                for _ in 0..r.u32() {
                    r.header();
                    let child = r.string();
                    r.point_and_quaternion();
                    *transforms.entry(child).or_default() += 1;
                }
            }
            "std_msgs/msg/String" => {
                assert_eq!(topic, "/kestrel/report");
                reports.push(r.string());
            }
            other => panic!("unexpected schema {other} on {topic}"),
        }
        assert!(r.done(), "{topic}: bytes left over");
    }
    assert_eq!(reports.len(), 1);
    let in_bag: Value = serde_json::from_str(&reports[0]).expect("JSON");
    assert_eq!(in_bag, report);
    for a in &m.agents {
        let (_, body) =
            read_flight(&out.join(format!("{}.rrd", a.name)), &a.name).expect("the flight");
        let mine = &poses[&a.name];
        assert_eq!(mine.len(), body.len(), "{}", a.name);
        for ((t, p, q), b) in mine.iter().zip(&body) {
            assert!((t - b.time).abs() < 1e-6);
            assert!((Vector3::from(*p) - b.position).norm() < 1e-9);
            assert!(q.iter().zip(&b.rotation).all(|(x, y)| (x - y).abs() < 1e-9));
        }
        assert_eq!(transforms[&a.name], body.len());
        assert!(plans[&format!("/{}/plan", a.name)] >= 2);
    }
}

#[test]
fn a_run_folder_that_is_not_one_or_a_bad_tolerance_is_refused_with_what_to_do() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("out");
    let export = |extra: &[&str]| {
        let mut args = vec![
            "export",
            dir.path().to_str().expect("utf-8"),
            "--format",
            "crazyswarm2",
            "-o",
            out.to_str().expect("utf-8"),
        ];
        args.extend(extra);
        run(&args)
    };
    let res = export(&[]);
    assert_eq!(res.status.code(), Some(2));
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(err.contains("mission.toml"), "{err}");
    let res = export(&["--tolerance=-1"]);
    assert_eq!(res.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&res.stderr).contains("positive number of metres"));
    assert!(!out.exists(), "nothing is written on a refusal");
}

#[test]
fn a_crazyflie_address_that_is_not_one_is_a_diagnostic_at_its_place() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("m.toml");
    let text = std::fs::read_to_string(crate::support::repo().join("missions/two_rooms.toml"))
        .expect("the mission");
    // The first agent's table, right after its [[agents]] entry's keys.
    let at = text.find("[[agents]]").expect("an agent");
    let next = text[at + 10..]
        .find("[[agents]]")
        .map_or(text.len(), |k| at + 10 + k);
    let patched = format!(
        "{}\n[agents.crazyflie]\nuri = \"radio:/0/80\"\n\n{}",
        text[..next].trim_end(),
        &text[next..]
    );
    std::fs::write(&file, patched).expect("write");
    let res = run(&["check", file.to_str().expect("utf-8")]);
    assert_eq!(res.status.code(), Some(1));
    let err = String::from_utf8_lossy(&res.stderr);
    assert!(
        err.contains("`radio:/0/80` is not a Crazyflie address"),
        "{err}"
    );
    assert!(err.contains("radio://0/80/2M/E7E7E7E701"), "{err}");
}
