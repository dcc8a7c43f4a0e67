//! A run as Crazyswarm2 flies it: per agent the trajectory it flew, fitted by septic pieces
//! (`trajectory::polynomial`) into the CSV that Crazyswarm2's `uav_trajectory.py` loads, checked
//! against the Crazyflie's trajectory memory, the vehicle's thrust and the mission's separations
//! and clearances; the fleet's `crazyflies.yaml` and a `fly.py` that starts every vehicle with one
//! broadcast. Every trajectory starts at the run's time 0, so an agent's start delay is in it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;

use crate::dynamics::quadrotor::G;
use crate::mission::Mission;
use crate::record::flown::{FlownError, flown_reference};
use crate::trajectory::polynomial::{
    Fit, FitError, FitTolerance, FlightSample, Piecewise, fit, peaks,
};

/// Bytes of the Crazyflie's trajectory memory (the high-level commander's, firmware 2023+).
pub const TRAJECTORY_MEMORY_BYTES: usize = 4096;
/// Bytes of one uncompressed piece: the duration and 4 × 8 coefficients, as `float`.
pub const PIECE_BYTES: usize = 4 * (1 + 4 * 8);
/// Pieces that fit in the memory at once.
pub const MAX_PIECES: usize = TRAJECTORY_MEMORY_BYTES / PIECE_BYTES;
/// The CSV header of Crazyswarm2's trajectory files.
const CSV_HEADER: &str = "Duration,x^0,x^1,x^2,x^3,x^4,x^5,x^6,x^7,y^0,y^1,y^2,y^3,y^4,y^5,y^6,y^7,\
z^0,z^1,z^2,z^3,z^4,z^5,z^6,z^7,yaw^0,yaw^1,yaw^2,yaw^3,yaw^4,yaw^5,yaw^6,yaw^7";
/// Sampling of the separation and clearance checks, s.
const CHECK_STEP: f64 = 0.01;
/// Tolerances tried in turn when a looser fit breaks a separation or a clearance, m.
const TIGHTER: [f64; 3] = [0.01, 0.005, 0.0025];

/// What was exported for one agent.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AgentExport {
    pub name: String,
    /// The CSV written.
    pub file: PathBuf,
    pub pieces: usize,
    /// Trajectory memory the pieces take, bytes (of [`TRAJECTORY_MEMORY_BYTES`]).
    pub memory_bytes: usize,
    /// s.
    pub duration_s: f64,
    /// Position tolerance the fit was made with, m.
    pub tolerance_m: f64,
    /// Largest distance from the flown reference at its samples, m (single precision, as flown).
    pub max_deviation_m: f64,
    /// rad.
    pub max_yaw_deviation_rad: f64,
    /// Largest difference from the flown acceleration, m/s².
    pub max_acceleration_deviation_m_s2: f64,
    /// m/s.
    pub max_speed_m_s: f64,
    /// m/s².
    pub max_acceleration_m_s2: f64,
    /// Largest thrust the fitted acceleration needs over the vehicle's full thrust.
    pub thrust_ratio: f64,
    /// The uploads it is flown in: one when the pieces fit in the memory at once.
    pub parts: Vec<PartExport>,
}

/// One upload of an agent's trajectory.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PartExport {
    /// The CSV of its pieces (the agent's whole CSV when it is the only part).
    pub file: PathBuf,
    /// When it starts, s after the fleet's start.
    pub start_s: f64,
    /// Which pieces of the whole trajectory it holds.
    pub pieces: std::ops::Range<usize>,
    /// The speed the vehicle has when the part starts, m/s (a late start holds it still there).
    pub start_speed_m_s: f64,
}

/// What the export wrote, and the fleet's margins on the exported trajectories.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FleetExport {
    pub agents: Vec<AgentExport>,
    /// Smallest distance between two exported trajectories at the same time, m (∞ alone).
    pub min_separation_m: f64,
    /// The pair's safety radii summed, m.
    pub required_separation_m: f64,
    /// Smallest distance from an exported trajectory to an obstacle, m.
    pub min_clearance_m: f64,
    /// That agent's safety radius, m.
    pub required_clearance_m: f64,
}

/// Why a run cannot be exported. Each says which agent and what to do.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{0}")]
    Flown(#[from] FlownError),
    #[error("{agent}: {source}")]
    Fit { agent: String, source: FitError },
    #[error(
        "{agent} needs {pieces} pieces ({bytes} bytes) to follow its flight within {tolerance_m} m; \
         the Crazyflie's trajectory memory holds {MAX_PIECES} ({TRAJECTORY_MEMORY_BYTES} bytes): \
         shorten the mission (fewer cycles, a smaller world) or export with a larger --tolerance"
    )]
    Memory {
        agent: String,
        pieces: usize,
        bytes: usize,
        tolerance_m: f64,
    },
    #[error(
        "{agent} needs {ratio:.2} of its full thrust at {time:.2} s to fly the fitted trajectory: \
         the vehicle cannot; fly the mission slower (planner.dmoc.cruise_speed)"
    )]
    Thrust {
        agent: String,
        ratio: f64,
        time: f64,
    },
    #[error(
        "{a} and {b} come {distance:.3} m apart at {time:.2} s on the exported trajectories (the \
         mission needs {required:.3} m), even fitted within {tolerance_m} m"
    )]
    Separation {
        a: String,
        b: String,
        time: f64,
        distance: f64,
        required: f64,
        tolerance_m: f64,
    },
    #[error(
        "{agent} comes {clearance:.3} m from an obstacle at {time:.2} s on its exported trajectory \
         (its safety radius is {required:.3} m), even fitted within {tolerance_m} m"
    )]
    Clearance {
        agent: String,
        time: f64,
        clearance: f64,
        required: f64,
        tolerance_m: f64,
    },
    #[error("cannot write {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
}

/// How the export fits.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExportSettings {
    /// Largest deviation from the flown trajectory, m, and from its heading, rad.
    pub tolerance: FitTolerance,
}

/// One agent's flight: the samples read from its recording, from the run's time 0 on.
struct Flight {
    name: String,
    samples: Vec<FlightSample>,
}

/// The flights of every agent of `mission`, read from `run_dir/<agent>.rrd`. The run starts at
/// time 0 with every agent hovering at its start: that state begins each flight.
fn flights(mission: &Mission, run_dir: &Path) -> Result<Vec<Flight>, ExportError> {
    mission
        .agents
        .iter()
        .map(|agent| {
            let mut samples =
                flown_reference(&run_dir.join(format!("{}.rrd", agent.name)), &agent.name)?;
            if samples.first().is_some_and(|s| s.time > 1e-9) {
                samples.insert(
                    0,
                    FlightSample {
                        time: 0.0,
                        position: agent.start,
                        yaw: agent.yaw,
                    },
                );
            }
            Ok(Flight {
                name: agent.name.clone(),
                samples,
            })
        })
        .collect()
}

/// A fitted agent: the fit and the tolerance it was made with.
struct Fitted {
    fit: Fit,
    tolerance: FitTolerance,
}

fn fit_flight(flight: &Flight, tolerance: FitTolerance) -> Result<Fitted, ExportError> {
    let fit = fit(&flight.samples, &tolerance).map_err(|source| ExportError::Fit {
        agent: flight.name.clone(),
        source,
    })?;
    Ok(Fitted { fit, tolerance })
}

/// The exported trajectories' margins: the pair nearest to breaking its separation (distance, the
/// two agents, when), the agent nearest to breaking its clearance (clearance, agent, when).
struct Margins {
    separation: (f64, usize, usize, f64),
    clearance: (f64, usize, f64),
    /// Agents whose separation or clearance is broken, with the first such time.
    broken: Vec<(usize, f64)>,
}

fn margins(mission: &Mission, fitted: &[Fitted]) -> Margins {
    let duration = fitted
        .iter()
        .map(|f| f.fit.trajectory.duration())
        .fold(0.0, f64::max);
    let steps = (duration / CHECK_STEP).ceil() as usize;
    let mut m = Margins {
        separation: (f64::INFINITY, 0, 0, 0.0),
        clearance: (f64::INFINITY, 0, 0.0),
        broken: Vec::new(),
    };
    let break_at = |k: usize, t: f64, broken: &mut Vec<(usize, f64)>| {
        if !broken.iter().any(|(a, _)| *a == k) {
            broken.push((k, t));
        }
    };
    for step in 0..=steps {
        let t = (step as f64 * CHECK_STEP).min(duration);
        let positions: Vec<Vector3<f64>> = fitted
            .iter()
            .map(|f| f.fit.trajectory.position(t))
            .collect();
        for (i, p) in positions.iter().enumerate() {
            let radius = mission.agents[i].safety_radius;
            let clearance = mission.world.clearance(p);
            if clearance - radius < m.clearance.0 - mission.agents[m.clearance.1].safety_radius {
                m.clearance = (clearance, i, t);
            }
            if clearance < radius {
                break_at(i, t, &mut m.broken);
            }
            for (j, q) in positions.iter().enumerate().skip(i + 1) {
                let d = (p - q).norm();
                let required = radius + mission.agents[j].safety_radius;
                let (best, a, b, _) = m.separation;
                let best_required =
                    mission.agents[a].safety_radius + mission.agents[b].safety_radius;
                if d - required < best - best_required {
                    m.separation = (d, i, j, t);
                }
                if d < required {
                    break_at(i, t, &mut m.broken);
                    break_at(j, t, &mut m.broken);
                }
            }
        }
    }
    m
}

/// Pieces per upload when a trajectory does not fit in the memory at once: half of it, so that
/// the next part is written into one half while the vehicle flies the other.
pub const PART_PIECES: usize = MAX_PIECES / 2;
/// Shortest part but the last, s: time enough to upload the next one over the radio.
pub const MIN_PART_S: f64 = 3.0;

/// The trajectory's pieces in uploads: all at once when they fit; else parts of at most
/// [`PART_PIECES`], each (but the last) at least [`MIN_PART_S`] long, cut where the vehicle is
/// slowest (a part started a little late holds the vehicle where the last one ended). `None` when
/// no such cut exists.
pub fn split(trajectory: &Piecewise) -> Option<Vec<std::ops::Range<usize>>> {
    let n = trajectory.pieces.len();
    if n <= MAX_PIECES {
        return Some(std::iter::once(0..n).collect());
    }
    let speed_at_end = |k: usize| {
        let p = &trajectory.pieces[k];
        let [vx, vy, vz, _] = p.eval(p.duration, 1);
        Vector3::new(vx, vy, vz).norm()
    };
    let mut parts = Vec::new();
    let mut from = 0;
    while n - from > PART_PIECES {
        // A cut after piece `end - 1`: the part is pieces from..end.
        let cut = (from + 1..=from + PART_PIECES)
            .filter(|&end| {
                trajectory.pieces[from..end]
                    .iter()
                    .map(|p| p.duration)
                    .sum::<f64>()
                    >= MIN_PART_S
            })
            .min_by(|&a, &b| {
                speed_at_end(a - 1)
                    .total_cmp(&speed_at_end(b - 1))
                    .then(b.cmp(&a))
            })?;
        parts.push(from..cut);
        from = cut;
    }
    parts.push(from..n);
    Some(parts)
}

/// The CSV of `trajectory`: the header, then per piece its duration and ascending coefficients of
/// x, y, z and yaw (shortest decimal that reads back as the same `f64`).
pub fn csv(trajectory: &Piecewise) -> String {
    let mut out = String::with_capacity(64 + trajectory.pieces.len() * 33 * 24);
    out.push_str(CSV_HEADER);
    out.push('\n');
    for piece in &trajectory.pieces {
        let _ = write!(out, "{}", piece.duration);
        for axis in &piece.coefficients {
            for c in axis {
                let _ = write!(out, ",{c}");
            }
        }
        out.push('\n');
    }
    out
}

/// `crazyflies.yaml` for the fleet: each agent a robot at its start, with the `uri` and `type` of
/// its `[agents.crazyflie]` table (a placeholder radio address numbered by the agent otherwise).
pub fn crazyflies_yaml(mission: &Mission) -> String {
    let mut out = String::from(
        "# Written by `kestrel export --format crazyswarm2`: one robot per agent of the mission.\n\
         # Check every uri against your vehicles before flying.\nfileversion: 3\nrobots:\n",
    );
    let mut types: Vec<&str> = Vec::new();
    for (i, agent) in mission.agents.iter().enumerate() {
        let (uri, kind, placeholder) = match &agent.crazyflie {
            Some(c) => (c.uri.clone(), c.kind.as_str(), false),
            None => (
                format!("radio://0/80/2M/E7E7E7E7{:02X}", (i + 1) % 256),
                "cf21",
                true,
            ),
        };
        if !types.contains(&kind) {
            types.push(kind);
        }
        let s = agent.start;
        let _ = writeln!(out, "  {}:", agent.name);
        let _ = writeln!(out, "    enabled: true");
        let _ = writeln!(
            out,
            "    uri: {uri}{}",
            if placeholder {
                "  # placeholder: no [agents.crazyflie] uri in the mission"
            } else {
                ""
            }
        );
        let _ = writeln!(out, "    initial_position: [{}, {}, {}]", s.x, s.y, 0.0);
        let _ = writeln!(out, "    type: {kind}");
    }
    out.push_str("robot_types:\n");
    for kind in types {
        let _ = writeln!(
            out,
            "  {kind}:\n    motion_capture:\n      enabled: true\n      marker: default_single_marker\n      \
             dynamics: default\n    big_quad: false\n    battery:\n      voltage_warning: 3.8\n      \
             voltage_critical: 3.7"
        );
    }
    out.push_str(
        "all:\n  firmware_params:\n    commander:\n      enHighLevel: 1\n    stabilizer:\n      \
         estimator: 2\n      controller: 2\n  broadcasts:\n    num_repeats: 15\n    \
         delay_between_repeats_ms: 1\n",
    );
    out
}

/// `fly.py`: upload each agent's first parts, take off, go to the starts, one broadcast start,
/// then start each later part at its time (uploading the one after it into the half of the memory
/// just freed), land.
pub fn fly_py(mission: &Mission, agents: &[AgentExport], duration: f64) -> String {
    let mut starts = String::new();
    for a in &mission.agents {
        let _ = writeln!(
            starts,
            "    \"{}\": (({}, {}, {}), {}),",
            a.name, a.start.x, a.start.y, a.start.z, a.yaw
        );
    }
    let mut parts = String::new();
    for a in agents {
        let list: Vec<String> = a
            .parts
            .iter()
            .map(|p| {
                let file = p
                    .file
                    .file_name()
                    .map_or_else(String::new, |f| f.to_string_lossy().to_string());
                format!("({}, \"{file}\")", p.start_s)
            })
            .collect();
        let _ = writeln!(parts, "    \"{}\": [{}],", a.name, list.join(", "));
    }
    format!(
        r#"#!/usr/bin/env python3
"""Flies the exported kestrel run with Crazyswarm2 (written by `kestrel export`).

Start Crazyswarm2 with the crazyflies.yaml beside this file, then run `python3 fly.py`.
Every trajectory begins at the run's time 0, so one broadcast start keeps the run's timing and
separations; each vehicle first hovers at its start. A trajectory longer than the Crazyflie's
memory ({MAX_PIECES} pieces) is flown in parts of at most {PART_PIECES}: while one half of the memory
is flown the next part is written into the other, and started at its time.
"""
from pathlib import Path

from crazyflie_py import Crazyswarm
from crazyflie_py.uav_trajectory import Trajectory

HERE = Path(__file__).resolve().parent
DURATION = {duration:.3}  # s, the run's
# Per agent its start (m) and heading (rad): where its trajectory begins.
STARTS = {{
{starts}}}
# Per agent its uploads: (start s after the fleet's start, CSV).
PARTS = {{
{parts}}}
# Piece offsets of the two halves of the trajectory memory; part k goes into half k % 2 as
# trajectory id 1 + k % 2.
OFFSETS = (0, {PART_PIECES})


def upload(cf, k, file):
    trajectory = Trajectory()
    trajectory.loadcsv(HERE / file)
    cf.uploadTrajectory(1 + k % 2, OFFSETS[k % 2], trajectory)


def main():
    swarm = Crazyswarm()
    time_helper = swarm.timeHelper
    allcfs = swarm.allcfs
    by_name = {{cf.prefix.strip("/"): cf for cf in allcfs.crazyflies}}
    for name, parts in PARTS.items():
        for k, (_, file) in enumerate(parts[:2]):
            upload(by_name[name], k, file)
    allcfs.takeoff(targetHeight=1.0, duration=3.0)
    time_helper.sleep(3.5)
    for name, (start, yaw) in STARTS.items():
        by_name[name].goTo(start, yaw, 3.0)
    time_helper.sleep(3.5)
    allcfs.startTrajectory(1, timescale=1.0, reverse=False, relative=False)
    started = time_helper.time()
    later = sorted(
        (start, name, k)
        for name, parts in PARTS.items()
        for k, (start, _) in enumerate(parts)
        if k > 0
    )
    for start, name, k in later:
        time_helper.sleep(max(0.0, started + start - time_helper.time()))
        cf = by_name[name]
        cf.startTrajectory(1 + k % 2, timescale=1.0, reverse=False, relative=False)
        if k + 1 < len(PARTS[name]):
            upload(cf, k + 1, PARTS[name][k + 1][1])
    time_helper.sleep(max(0.0, started + DURATION - time_helper.time()) + 1.0)
    allcfs.land(targetHeight=0.04, duration=3.0)
    time_helper.sleep(3.5)


if __name__ == "__main__":
    main()
"#
    )
}

fn write(path: &Path, text: &str) -> Result<(), ExportError> {
    std::fs::write(path, text).map_err(|source| ExportError::Write {
        path: path.display().to_string(),
        source,
    })
}

/// Exports the run in `run_dir` (flown from `mission`) to `out_dir`: fits every agent, tightens
/// the fits of agents whose separation or clearance the fit broke, checks memory and thrust, and
/// writes the CSVs, `crazyflies.yaml` and `fly.py` only when every check holds.
pub fn export(
    mission: &Mission,
    run_dir: &Path,
    out_dir: &Path,
    settings: &ExportSettings,
) -> Result<FleetExport, ExportError> {
    export_trajectories(mission, run_dir, out_dir, settings).map(|(fleet, _)| fleet)
}

/// As [`export`], and the fitted trajectories themselves, per agent in the mission's order (what
/// `kestrel fly` uploads).
pub fn export_trajectories(
    mission: &Mission,
    run_dir: &Path,
    out_dir: &Path,
    settings: &ExportSettings,
) -> Result<(FleetExport, Vec<Piecewise>), ExportError> {
    let flights = flights(mission, run_dir)?;
    let mut fitted = flights
        .iter()
        .map(|f| fit_flight(f, settings.tolerance))
        .collect::<Result<Vec<_>, _>>()?;
    // A fit within 2 cm can take a tight pass of the run below the mission's margins: the agents
    // involved are fitted more closely until the margins hold or the tolerances run out.
    let mut margin = margins(mission, &fitted);
    for tighter in TIGHTER {
        if margin.broken.is_empty() {
            break;
        }
        for &(k, _) in &margin.broken {
            if fitted[k].tolerance.position > tighter {
                let tolerance = FitTolerance {
                    position: tighter,
                    ..settings.tolerance
                };
                fitted[k] = fit_flight(&flights[k], tolerance)?;
            }
        }
        margin = margins(mission, &fitted);
    }
    let (distance, a, b, time) = margin.separation;
    let required = mission.agents.get(a).map_or(0.0, |x| x.safety_radius)
        + mission.agents.get(b).map_or(0.0, |x| x.safety_radius);
    if mission.agents.len() > 1 && distance < required {
        return Err(ExportError::Separation {
            a: mission.agents[a].name.clone(),
            b: mission.agents[b].name.clone(),
            time,
            distance,
            required,
            tolerance_m: fitted[a]
                .tolerance
                .position
                .min(fitted[b].tolerance.position),
        });
    }
    let (clearance, c, ctime) = margin.clearance;
    if let Some(agent) = mission.agents.get(c)
        && clearance < agent.safety_radius
    {
        return Err(ExportError::Clearance {
            agent: agent.name.clone(),
            time: ctime,
            clearance,
            required: agent.safety_radius,
            tolerance_m: fitted[c].tolerance.position,
        });
    }
    let mut agents = Vec::with_capacity(fitted.len());
    for (f, agent) in fitted.iter().zip(&mission.agents) {
        let pieces = f.fit.trajectory.pieces.len();
        let parts = split(&f.fit.trajectory).ok_or_else(|| ExportError::Memory {
            agent: agent.name.clone(),
            pieces,
            bytes: pieces * PIECE_BYTES,
            tolerance_m: f.tolerance.position,
        })?;
        let several = parts.len() > 1;
        let parts = parts
            .into_iter()
            .enumerate()
            .map(|(k, range)| {
                let start_s = f.fit.trajectory.pieces[..range.start]
                    .iter()
                    .map(|p| p.duration)
                    .sum();
                let file = if several {
                    out_dir.join(format!("{}.part{}.csv", agent.name, k + 1))
                } else {
                    out_dir.join(format!("{}.csv", agent.name))
                };
                let speed = f.fit.trajectory.eval(start_s, 1);
                PartExport {
                    file,
                    start_s,
                    pieces: range.clone(),
                    start_speed_m_s: Vector3::new(speed[0], speed[1], speed[2]).norm(),
                }
            })
            .collect();
        let (speed, acceleration) = peaks(&f.fit.trajectory, CHECK_STEP);
        let (ratio, at) = thrust_ratio(
            &f.fit.trajectory,
            agent.vehicle.max_thrust(),
            agent.vehicle.mass,
        );
        if ratio > 1.0 {
            return Err(ExportError::Thrust {
                agent: agent.name.clone(),
                ratio,
                time: at,
            });
        }
        agents.push(AgentExport {
            name: agent.name.clone(),
            file: out_dir.join(format!("{}.csv", agent.name)),
            pieces,
            memory_bytes: pieces * PIECE_BYTES,
            duration_s: f.fit.trajectory.duration(),
            tolerance_m: f.tolerance.position,
            max_deviation_m: f.fit.position_deviation,
            max_yaw_deviation_rad: f.fit.yaw_deviation,
            max_acceleration_deviation_m_s2: f.fit.acceleration_deviation,
            max_speed_m_s: speed,
            max_acceleration_m_s2: acceleration,
            thrust_ratio: ratio,
            parts,
        });
    }
    std::fs::create_dir_all(out_dir).map_err(|source| ExportError::Write {
        path: out_dir.display().to_string(),
        source,
    })?;
    for (f, a) in fitted.iter().zip(&agents) {
        write(&a.file, &csv(&f.fit.trajectory))?;
        if a.parts.len() > 1 {
            for part in &a.parts {
                let pieces = Piecewise {
                    pieces: f.fit.trajectory.pieces[part.pieces.clone()].to_vec(),
                };
                write(&part.file, &csv(&pieces))?;
            }
        }
    }
    let duration = agents.iter().map(|a| a.duration_s).fold(0.0, f64::max);
    write(&out_dir.join("crazyflies.yaml"), &crazyflies_yaml(mission))?;
    write(&out_dir.join("fly.py"), &fly_py(mission, &agents, duration))?;
    let fleet = FleetExport {
        agents,
        min_separation_m: distance,
        required_separation_m: required,
        min_clearance_m: clearance,
        required_clearance_m: mission.agents.get(c).map_or(0.0, |a| a.safety_radius),
    };
    Ok((
        fleet,
        fitted.into_iter().map(|f| f.fit.trajectory).collect(),
    ))
}

/// Largest thrust the trajectory needs, m |a + g e₃|, over `max_thrust` N, and when.
fn thrust_ratio(trajectory: &Piecewise, max_thrust: f64, mass: f64) -> (f64, f64) {
    trajectory
        .sampled(CHECK_STEP)
        .map(|(t, piece, s)| {
            let [ax, ay, az, _] = piece.eval(s, 2);
            (mass * Vector3::new(ax, ay, az + G).norm() / max_thrust, t)
        })
        .fold((0.0, 0.0), |worst, x| if x.0 > worst.0 { x } else { worst })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::polynomial::Poly4Piece;

    /// A trajectory of `n` one-second pieces along x whose speed at the end of piece k is
    /// `speed(k)` (linear pieces would do; the split reads only durations and end speeds).
    fn pieces(n: usize, speed: impl Fn(usize) -> f64) -> Piecewise {
        Piecewise {
            pieces: (0..n)
                .map(|k| {
                    let mut coefficients = [[0.0; 8]; 4];
                    coefficients[0][1] = speed(k);
                    Poly4Piece {
                        duration: 1.0,
                        coefficients,
                    }
                })
                .collect(),
        }
    }

    #[test]
    fn a_trajectory_that_fits_is_one_upload_and_a_longer_one_is_cut_where_it_is_slowest() {
        let whole = split(&pieces(31, |_| 1.0)).expect("one part");
        assert_eq!((whole.len(), whole.first()), (1, Some(&(0..31))));
        // Slow at the end of pieces 9, 19 and 29 (cuts after them): parts 0..10, 10..20, 20..30,
        // then the rest.
        let parts = split(&pieces(40, |k| if k % 10 == 9 { 0.0 } else { 1.0 })).expect("parts");
        assert_eq!(parts, vec![0..10, 10..20, 20..30, 30..40]);
        // Everywhere as fast: the longest parts allowed.
        let parts = split(&pieces(40, |_| 1.0)).expect("parts");
        assert_eq!(parts, vec![0..15, 15..30, 30..40]);
        assert!(parts.iter().all(|p| p.len() <= PART_PIECES));
        // Pieces so short that no part of 15 lasts the upload time: refused.
        let mut short = pieces(40, |_| 1.0);
        for p in &mut short.pieces {
            p.duration = 0.1;
        }
        assert_eq!(split(&short), None);
    }
}
