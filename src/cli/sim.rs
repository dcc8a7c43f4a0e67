//! `kestrel sim`: one agent flies a reference maneuver in the simulator; the flight is recorded.

use std::path::PathBuf;

use kestrel::dynamics::controller::{GeometricGains, PidGains};
use kestrel::dynamics::sim::{ControllerKind, Maneuver, SimSettings, Vehicle};
use kestrel::record;

use super::input::{find_agent, load_mission};
use super::output::{RecordingTitle, write_recording};
use super::status::{Status, usage_error};

/// The controller `kestrel sim` flies with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Controller {
    /// The geometric controller on SE(3) of Lee et al. (2010).
    Geometric,
    /// A cascaded PID.
    Pid,
}

#[derive(clap::Args)]
pub struct Args {
    /// Mission file (TOML).
    mission: PathBuf,
    /// The agent to fly (default: the first).
    #[arg(long)]
    agent: Option<String>,
    /// The reference: `hover`, `step` (1 m along x) or `figure8` (1 m amplitude, 8 s period).
    #[arg(long, value_enum, default_value_t = Maneuver::Figure8)]
    maneuver: Maneuver,
    /// The controller.
    #[arg(long, value_enum, default_value_t = Controller::Geometric)]
    controller: Controller,
    /// Simulated duration, s.
    #[arg(long, default_value_t = 20.0)]
    duration: f64,
    /// Output recording; default `<mission>-<agent>-<maneuver>.rrd`.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

pub fn run(args: Args) -> Status {
    let duration = args.duration;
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
    let maneuver = args.maneuver;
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
