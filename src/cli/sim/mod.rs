//! `kestrel sim`: one agent flies a reference maneuver in the simulator; the flight is recorded.

use std::path::PathBuf;

use kestrel::dynamics::controller::{GeometricGains, PidGains};
use kestrel::dynamics::sim::{ControllerKind, Maneuver, SimSettings, Vehicle};
use kestrel::record;

use super::input::{find_agent, load_mission};
use super::output::{RecordingTitle, write_recording};
use super::status::{Status, usage_error};

mod corridor;
mod search;

use corridor::*;
use search::*;

/// The controller `kestrel sim` flies with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Controller {
    /// The geometric controller on SE(3) of Lee et al. (2010).
    Geometric,
    /// A cascaded PID.
    Pid,
}

/// Fly one agent of a mission alone in the simulator: a reference maneuver, a corridor by its
/// camera, or its MF-BUG2 search.
///
/// Flies one agent (default the first) through a reference maneuver in the simulator — LGVI physics
/// at 500 Hz, the agent's vehicle, first-order motors, the geometric controller of Lee et al.
/// (2010) or a cascaded PID — and records the body pose, trail, reference, rotor speeds and
/// tracking error on `sim_time`. The maneuver is centred 1 m above the agent's start.
///
/// With `--corridor NAME [--offset Y] [--heading DEG]` the agent instead flies that corridor (and
/// the corridors joined after it, as an L-turn: at each corner it turns on the spot) by its camera
/// alone, from the entry Y m off the axis (positive to the left) and DEG degrees off its heading:
/// the synthetic pinhole camera of `[agents.camera]` sees the corridor's floor–wall and
/// ceiling–wall edges (clipped to the image, edge pixels with Gaussian noise and outliers), the
/// pixels are derotated by the body's roll and pitch (what the IMU gives) into a level virtual
/// camera, the guidelines are fitted robustly (consensus start, then total least squares with a
/// median-deviation threshold), and the vanishing point V of the floor guidelines and their middle
/// point Mp on a fixed row give the features x_v and x_m (one floor guideline is enough when the
/// other is out of view: V is where it crosses the horizon row).
///
/// The law ω = −k_θ θ̂, ν = −(v sin θ̂ + k_y ŷ)/cos θ̂ — θ̂ and ŷ follow from the features and the
/// altitude alone — makes θ̇ = −k_θ θ and ẏ = −k_y y exactly (derivation and Lyapunov argument in
/// `src/servo.rs`); its commands move a carrot that the geometric controller tracks. Prints whether
/// it converged (|y| < 2 cm and |ψ| < 1° held to the exit), the RMS lateral error after
/// convergence, the state at the exit and the smallest clearance (exit status 1 on a wall contact,
/// or when the time limit runs out first — it then says how far before the exit; `--duration` sets
/// the limit, by default twice the corridors' flight at the servo's forward speed plus 10 s);
/// records the camera image as a 2-D view on `sim_time` (edges, edge pixels, outliers in red,
/// guidelines, V and Mp), the features, the commands and the simulator's offset and heading error
/// over time, and the trail.
///
/// For `mf_bug2` agent, `kestrel sim MISSION.toml --agent SCOUT [--duration S] [-o FILE.rrd]`:
///
/// Flies that agent's MF-BUG2 search alone, through the full simulator and controller (time limit
/// default 600 s): on each floor BUG2 towards the floor's goal estimate from the seeded laser,
/// position fix and cue sensor, then the passage graph's route to the next floor, a vertical
/// transit through the passage, and on — until the cue is detected.
///
/// Prints the outcome (`cue_found`, `goal_reached`, `exhausted`, `trapped`), path, time, floors
/// visited, hit points and smallest clearance (exit status 1 on anything but success, or on a
/// contact); records the building (walls see-through, slabs as wireframes, cues, passages), the
/// laser scan (2 Hz), the m-line of each floor, hit and leave points, the mode over time, the
/// passage graph and each route chosen, cue detections and the decisions' log under
/// `agents/<agent>/bug2/`. `--maneuver` flies a maneuver instead.
#[derive(clap::Args)]
pub struct Args {
    /// Mission file (TOML).
    mission: PathBuf,
    /// The agent to fly (default: the first).
    #[arg(long)]
    agent: Option<String>,
    /// The reference: `hover`, `step` (1 m along x) or `figure8` (1 m amplitude, 8 s period). An
    /// `mf_bug2` agent flies its search instead, unless a maneuver is given.
    #[arg(long, value_enum)]
    maneuver: Option<Maneuver>,
    #[arg(skip)]
    maneuver_given: bool,
    /// The controller.
    #[arg(long, value_enum, default_value_t = Controller::Geometric)]
    controller: Controller,
    /// Simulated duration, s (default 20). With `--corridor`: the time limit (default: twice the
    /// corridors' flight at the servo's forward speed, plus 10 s); with an `mf_bug2` agent: the
    /// time limit of its search (default 600).
    #[arg(long)]
    duration: Option<f64>,
    /// Fly this corridor of the mission by the camera instead of a maneuver (and the corridors
    /// joined to its exit after it, as an L-turn), from its entry.
    #[arg(long)]
    corridor: Option<String>,
    /// With `--corridor`: the start's lateral offset from the axis, m (positive to the left).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    offset: f64,
    /// With `--corridor`: the start's heading relative to the corridor's axis, degrees
    /// (positive to the left).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    heading: f64,
    /// Output recording; default `<mission>-<agent>-<maneuver>.rrd`.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

pub fn run(mut args: Args) -> Status {
    args.maneuver_given = args.maneuver.is_some();
    let duration = args.duration.unwrap_or(20.0);
    if !(duration.is_finite() && duration > 0.0 && duration <= 3600.0) {
        return usage_error("--duration must be in (0, 3600] seconds");
    }
    let controller = match args.controller {
        Controller::Geometric => ControllerKind::Geometric(GeometricGains::default()),
        Controller::Pid => ControllerKind::Pid(PidGains::default()),
    };
    let mission = match load_mission(&args.mission) {
        Ok(m) => m,
        Err(status) => return status,
    };
    let (index, agent) = match find_agent(&mission, &args.mission, args.agent.as_deref()) {
        Ok(found) => found,
        Err(status) => return status,
    };
    if let Some(name) = &args.corridor {
        return fly_corridor(&args, &mission, index, agent, name, controller);
    }
    if agent.bug2().is_some() && !args.maneuver_given {
        return fly_search(&args, &mission, index, agent, controller);
    }
    let maneuver = args.maneuver.unwrap_or(Maneuver::Figure8);
    let name = maneuver.name();
    let out = args
        .output
        .unwrap_or_else(|| PathBuf::from(format!("{}-{}-{name}.rrd", mission.name, agent.name)));
    let settings = SimSettings {
        controller,
        seed: mission.planner.seed,
        ..SimSettings::default()
    };
    // Fly from a hover 1 m above the start (or at the start if it is already airborne).
    let start =
        agent.start + nalgebra::Vector3::new(0.0, 0.0, if agent.start.z < 0.5 { 1.0 } else { 0.0 });
    let mut vehicle = Vehicle::hovering(agent.vehicle.clone(), settings, start, agent.yaw);
    let title = RecordingTitle {
        stream: "sim",
        recording_id: format!("sim-{}-{}-{name}", mission.name, agent.name),
        name: format!("{} — {} {name}", mission.name, agent.name),
    };
    let (mut max_error, mut last_error) = (0.0f64, 0.0);
    let mut flown = Ok(());
    let written = write_recording(
        &out,
        &title,
        &record::flight::flight_blueprint(&agent.name),
        &mission,
        |rec| {
            let path: Vec<_> = (0..=(duration * 20.0) as usize)
                .map(|i| {
                    maneuver
                        .reference(&start, agent.yaw, i as f64 / 20.0)
                        .position
                })
                .collect();
            let color = record::scene::AGENT_COLORS[index % record::scene::AGENT_COLORS.len()];
            let mut flight = record::flight::FlightRecorder::new(rec, &agent.name, &path, color)?;
            let steps_per_sample = (0.02 / settings.step).round().max(1.0) as u64;
            let mut step = 0u64;
            while vehicle.time() < duration {
                let r = maneuver.reference(&start, agent.yaw, vehicle.time());
                if let Err(e) = vehicle.step(&r) {
                    flown = Err(e);
                    break;
                }
                step += 1;
                let now = maneuver.reference(&start, agent.yaw, vehicle.time());
                last_error = (vehicle.state().position - now.position).norm();
                max_error = max_error.max(last_error);
                if step.is_multiple_of(steps_per_sample) {
                    flight.record(rec, &vehicle.sample(), &now.position)?;
                }
            }
            flight.flush(rec)
        },
    );
    match (written, flown) {
        (Ok(()), Ok(())) => {
            println!(
                "{} flew {name} for {duration} s: tracking error max {max_error:.4} m, final {last_error:.4} m; wrote {}",
                agent.name,
                out.display()
            );
            Status::SUCCESS
        }
        (Err(e), _) => usage_error(e),
        (_, Err(e)) => usage_error(e),
    }
}
