//! What a flight leaves behind: `flight.rrd` (the world, per vehicle the trajectory it was sent
//! and the poses it reported, its tracking error) and `flight.json` (how it ended, per vehicle
//! its deviation, clearance, landing and the runtime monitor's verdict on its measured trace).

use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};

use super::{Abort, Flight, FlightLog, Measured};
use crate::executive::report::VerdictSummary;
use crate::ltl::{TranslateOptions, translate};
use crate::mission::Mission;
use crate::navigate::itinerary::label_at;
use crate::navigate::monitor::{TraceMarks, replay};
use crate::record::blueprint::{Blueprint, Layout, ViewKind};
use crate::record::flight::FlightRecorder;
use crate::record::rrd::{RecordError, RrdWriter};
use crate::record::scene::{AGENT_COLORS, log_world, world_view};

/// Largest time between two vehicles' estimates compared for their separation, s.
const PAIR_WINDOW_S: f64 = 0.05;
/// Spacing of the recorded reference path, s.
const PATH_STEP: f64 = 0.1;

/// One vehicle's flight, as its own estimates tell it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct VehicleReport {
    pub name: String,
    pub uri: Option<String>,
    pub pieces: usize,
    pub uploads: usize,
    /// Estimates received.
    pub estimates: usize,
    /// Largest distance between its estimate and its trajectory while flying it, m.
    pub max_deviation_m: f64,
    /// Smallest distance from its estimate to an obstacle while flying its trajectory, m.
    pub min_clearance_m: f64,
    pub safety_radius_m: f64,
    /// Told to land and stop over a link that held.
    pub landed: bool,
    /// The runtime monitor on its measured trace, with the run's actions and cycles.
    pub verdict: Option<VerdictSummary>,
    pub satisfied: bool,
}

/// `flight.json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FlightReport {
    /// Flown to the end, every vehicle landed, every task satisfied on the measured traces.
    pub ok: bool,
    /// Flown with stand-ins (`--rehearse`), not vehicles.
    pub rehearsal: bool,
    pub mission: String,
    /// The run the trajectories come from.
    pub run_dir: String,
    /// The trajectories were started.
    pub started: bool,
    /// Why and when (s after the start) the fleet landed early.
    pub abort: Option<AbortReport>,
    /// The longest trajectory, s.
    pub duration_s: f64,
    /// Smallest distance between two vehicles' estimates at the same time while flying, m.
    pub min_separation_m: f64,
    pub required_separation_m: f64,
    pub agents: Vec<VehicleReport>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AbortReport {
    pub at_s: f64,
    pub reason: Abort,
    pub text: String,
}

/// The run's per-agent trace marks, read from its `report.json`.
#[derive(serde::Deserialize)]
struct RunReport {
    agents: Vec<RunAgent>,
}

#[derive(serde::Deserialize)]
struct RunAgent {
    name: String,
    #[serde(default)]
    trace: TraceMarks,
}

/// Trace marks per agent of `mission`, from `run_dir/report.json` (empty where absent).
pub fn run_marks(mission: &Mission, run_dir: &Path) -> Vec<TraceMarks> {
    let report: Option<RunReport> = std::fs::read_to_string(run_dir.join("report.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    mission
        .agents
        .iter()
        .map(|a| {
            report
                .as_ref()
                .and_then(|r| r.agents.iter().find(|x| x.name == a.name))
                .map(|x| x.trace.clone())
                .unwrap_or_default()
        })
        .collect()
}

/// Judges and measures the flight.
pub fn report(
    mission: &Mission,
    run_dir: &Path,
    flights: &[Flight],
    log: &FlightLog,
    marks: &[TraceMarks],
    rehearsal: bool,
) -> FlightReport {
    let duration = flights
        .iter()
        .map(|f| f.trajectory.duration())
        .fold(0.0, f64::max);
    let end = log
        .abort
        .as_ref()
        .map_or(duration, |(t, _)| t.min(duration));
    let mut agents = Vec::new();
    for (k, f) in flights.iter().enumerate() {
        let agent = mission.agents.iter().find(|a| a.name == f.name);
        let flying: Vec<&Measured> = log.estimates[k]
            .iter()
            .filter(|m| log.started && (0.0..=end).contains(&m.time))
            .collect();
        let max_deviation_m = flying
            .iter()
            .map(|m| (f.trajectory.position(m.time) - m.position).norm())
            .fold(0.0, f64::max);
        let min_clearance_m = flying
            .iter()
            .map(|m| mission.world.clearance(&m.position))
            .fold(f64::INFINITY, f64::min);
        let verdict = agent.and_then(|a| {
            let automaton = translate(&a.task.formula, TranslateOptions::default()).ok()?;
            let trace = flying
                .iter()
                .map(|m| (m.time, label_at(&mission.world, &m.position).1));
            Some(replay(automaton, &a.task.formula, &marks[k], trace))
        });
        agents.push(VehicleReport {
            name: f.name.clone(),
            uri: agent.and_then(|a| a.crazyflie.as_ref().map(|c| c.uri.clone())),
            pieces: f.trajectory.pieces.len(),
            uploads: f.parts.len(),
            estimates: log.estimates[k].len(),
            max_deviation_m,
            min_clearance_m,
            safety_radius_m: agent.map_or(0.0, |a| a.safety_radius),
            landed: log.landed[k],
            satisfied: verdict.as_ref().is_some_and(|v| v.satisfied()),
            verdict: verdict.as_ref().map(VerdictSummary::from),
        });
    }
    let (min_separation_m, required_separation_m) = separation(mission, flights, log, end);
    let ok = log.started && log.abort.is_none() && agents.iter().all(|a| a.landed && a.satisfied);
    FlightReport {
        ok,
        rehearsal,
        mission: mission.name.clone(),
        run_dir: run_dir.display().to_string(),
        started: log.started,
        abort: log.abort.as_ref().map(|(t, reason)| AbortReport {
            at_s: *t,
            text: reason.to_string(),
            reason: reason.clone(),
        }),
        duration_s: duration,
        min_separation_m,
        required_separation_m,
        agents,
    }
}

/// The closest two vehicles came while flying (each estimate against the other's nearest in time),
/// and the least their safety radii allow.
fn separation(mission: &Mission, flights: &[Flight], log: &FlightLog, end: f64) -> (f64, f64) {
    let radius = |f: &Flight| {
        mission
            .agents
            .iter()
            .find(|a| a.name == f.name)
            .map_or(0.0, |a| a.safety_radius)
    };
    let mut worst = (f64::INFINITY, 0.0);
    for i in 0..flights.len() {
        for j in i + 1..flights.len() {
            let other = &log.estimates[j];
            if other.is_empty() {
                continue;
            }
            let required = radius(&flights[i]) + radius(&flights[j]);
            for m in log.estimates[i]
                .iter()
                .filter(|m| (0.0..=end).contains(&m.time))
            {
                let at = other
                    .partition_point(|o| o.time < m.time)
                    .min(other.len() - 1);
                // Only estimates taken together (a silent vehicle's last one is not where it is).
                if (other[at].time - m.time).abs() > PAIR_WINDOW_S {
                    continue;
                }
                let d = (other[at].position - m.position).norm();
                if d - required < worst.0 - worst.1 {
                    worst = (d, required);
                }
            }
        }
    }
    worst
}

/// Writes `flight.rrd` into `out_dir`: the world, per vehicle the trajectory sent (path and the
/// point it should be at) and its estimates on `sim_time` (s from the start; take-off before 0).
pub fn record(
    mission: &Mission,
    out_dir: &Path,
    recording_id: &str,
    flights: &[Flight],
    log: &FlightLog,
) -> Result<(), RecordError> {
    let mut rec = RrdWriter::create(&out_dir.join("flight.rrd"), recording_id, "flight")?;
    rec.set_recording_name(&format!("{} (flown)", mission.name))?;
    log_world(&mut rec, mission)?;
    for (k, f) in flights.iter().enumerate() {
        let path: Vec<Vector3<f64>> = f
            .trajectory
            .sampled(PATH_STEP)
            .map(|(t, ..)| f.trajectory.position(t))
            .collect();
        let color = AGENT_COLORS[k % AGENT_COLORS.len()];
        let mut recorder = FlightRecorder::measured(&mut rec, &f.name, &path, color)?;
        for m in &log.estimates[k] {
            let (t, p, [roll, pitch, yaw]) = (&m.time, &m.position, &m.attitude);
            let attitude = UnitQuaternion::from_euler_angles(*roll, *pitch, *yaw);
            let reference = if *t < 0.0 {
                *p
            } else {
                f.trajectory.position(*t)
            };
            recorder.record_pose(
                &mut rec,
                *t,
                p,
                attitude.to_rotation_matrix().matrix(),
                &reference,
            )?;
        }
        recorder.flush(&mut rec)?;
    }
    let names: Vec<String> = flights.iter().map(|f| f.name.clone()).collect();
    rec.send_blueprint(&flight_blueprint(&names))?;
    rec.finish().map(|_| ())
}

/// The scene beside every vehicle's tracking error.
fn flight_blueprint(agents: &[String]) -> Blueprint {
    let errors = agents
        .iter()
        .map(|a| {
            Layout::view(
                ViewKind::TimeSeries,
                &format!("{a} tracking error"),
                &format!("/agents/{a}/tracking_error"),
            )
        })
        .collect();
    Blueprint::new(Layout::horizontal(
        "kestrel",
        vec![world_view(&[]), Layout::vertical("Tracking", errors, None)],
        Some(vec![3.0, 2.0]),
    ))
}
