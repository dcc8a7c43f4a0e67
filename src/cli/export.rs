//! `kestrel export`: a finished run in the formats of the tools labs fly and inspect with.

use std::path::PathBuf;

use kestrel::export::crazyswarm2::{
    self, ExportSettings, MAX_PIECES, PART_PIECES, TRAJECTORY_MEMORY_BYTES,
};
use kestrel::export::ros2_bag;
use kestrel::trajectory::polynomial::FitTolerance;

use super::input::run_mission;
use super::output::emit;
use super::status::{Status, failure, usage_error};

/// Export a run for real vehicles and robotics tools: Crazyswarm2 trajectories, or a ROS 2 bag.
///
/// `--format crazyswarm2` fits each agent's flown trajectory (the reference it tracked in the run,
/// at every recorded sample, start delay, waits and the way home included, and the heading it flew)
/// by polynomial pieces of degree 7 in x, y, z and yaw, continuous in position, velocity and
/// acceleration at every joint, as few as the tolerance allows, and writes per agent `<agent>.csv`
/// in the format Crazyswarm2's `uav_trajectory.py` loads (a header, then per piece its duration and
/// the ascending coefficients). Every fit is checked before anything is written: the largest
/// deviation from the run's trajectory (evaluated in single precision, as the Crazyflie evaluates
/// it) within `--tolerance`, and from its acceleration within `--acceleration-tolerance`; the
/// thrust the fitted acceleration needs within the vehicle's; the exported trajectories, sampled
/// every 10 ms, as far apart and from the obstacles as the mission's safety radii demand (agents
/// whose fit breaks them are fitted again within 1 cm, 5 mm, 2.5 mm). It fails, saying which agent
/// and why, where one does not hold. The Crazyflie's 4 KB trajectory memory holds 31 pieces: a
/// longer trajectory is flown in parts of at most 15 (`<agent>.partK.csv`), each written into one
/// half of the memory while the other half flies. Also writes `crazyflies.yaml` (each agent a robot
/// at its start, `uri` and `type` from its `[agents.crazyflie]` table) and `fly.py` (upload, take
/// off, go to the starts, one broadcast start, each later part at its time, land). Prints per agent
/// the pieces, uploads, deviation, peak speed, acceleration and thrust.
///
/// `--format ros2-bag` writes one MCAP file with ROS 2's message encoding (CDR; `ros2msg` schemas),
/// without ROS: per agent `/<agent>/pose` (`geometry_msgs/msg/PoseStamped`, every recorded pose on
/// simulated time) and `/<agent>/plan` (`nav_msgs/msg/Path`, the trajectory it tracked, at 10 Hz,
/// at time 0), the poses on `/tf` (`tf2_msgs/msg/TFMessage`, from `world`), and `report.json` on
/// `/kestrel/report` (`std_msgs/msg/String`, at the end). Foxglove and `ros2 bag` read it.
#[derive(clap::Args)]
pub struct Args {
    /// The run folder: what `kestrel run` wrote (its `--out`).
    run_dir: PathBuf,
    /// What to write.
    #[arg(long, value_enum)]
    format: Format,
    /// Output folder.
    #[arg(short, long)]
    output: PathBuf,
    /// The mission the run flew; default the copy in the run folder.
    #[arg(long)]
    mission: Option<PathBuf>,
    /// Largest distance from the run's trajectory, m.
    #[arg(long, default_value_t = FitTolerance::default().position)]
    tolerance: f64,
    /// Largest difference from the run's acceleration, m/s² (the vehicle feeds it forward).
    #[arg(long, default_value_t = FitTolerance::default().acceleration)]
    acceleration_tolerance: f64,
    /// Machine-readable output.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Format {
    /// Crazyswarm2: trajectory CSVs, crazyflies.yaml, fly.py (`-o` a folder).
    Crazyswarm2,
    /// A ROS 2 bag: one MCAP file with ROS 2 message encoding (`-o` the file).
    Ros2Bag,
}

pub fn run(args: Args) -> Status {
    if !(args.tolerance.is_finite() && args.tolerance > 0.0) {
        return usage_error(format!(
            "--tolerance {} is not a distance: give a positive number of metres, e.g. 0.02",
            args.tolerance
        ));
    }
    if !(args.acceleration_tolerance.is_finite() && args.acceleration_tolerance > 0.0) {
        return usage_error(format!(
            "--acceleration-tolerance {} is not an acceleration: give a positive number of m/s², e.g. 1",
            args.acceleration_tolerance
        ));
    }
    let mission = match run_mission(&args.run_dir, args.mission.as_deref()) {
        Ok((m, _)) => m,
        Err(status) => return status,
    };
    match args.format {
        Format::Crazyswarm2 => {
            let settings = ExportSettings {
                tolerance: FitTolerance {
                    position: args.tolerance,
                    acceleration: args.acceleration_tolerance,
                    ..FitTolerance::default()
                },
            };
            match crazyswarm2::export(&mission, &args.run_dir, &args.output, &settings) {
                Ok(fleet) => emit(&fleet, args.json, || print_fleet(&fleet, &args.output)),
                Err(e) => failure(e),
            }
        }
        Format::Ros2Bag => {
            if args.output.is_dir() {
                return usage_error(format!(
                    "{} is a folder: give the bag's file, e.g. -o run.mcap",
                    args.output.display()
                ));
            }
            match ros2_bag::export(&mission, &args.run_dir, &args.output) {
                Ok(summary) => emit(&summary, args.json, || {
                    for (topic, n) in &summary.topics {
                        println!("{topic:<28} {n:>7} messages");
                    }
                    println!(
                        "wrote {} ({:.1} s of simulated time); open it in Foxglove or with `ros2 bag info`",
                        args.output.display(),
                        summary.duration_s
                    );
                }),
                Err(e) => failure(e),
            }
        }
    }
}

fn print_fleet(fleet: &crazyswarm2::FleetExport, out: &std::path::Path) {
    println!(
        "{:<10} {:>6} {:>7} {:>9} {:>8} {:>9} {:>10} {:>7}",
        "agent", "pieces", "uploads", "duration", "max off", "speed", "accel", "thrust"
    );
    for a in &fleet.agents {
        println!(
            "{:<10} {:>6} {:>7} {:>7.1} s {:>5.1} cm {:>5.2} m/s {:>5.2} m/s² {:>6.0}%",
            a.name,
            a.pieces,
            a.parts.len(),
            a.duration_s,
            a.max_deviation_m * 100.0,
            a.max_speed_m_s,
            a.max_acceleration_m_s2,
            a.thrust_ratio * 100.0
        );
    }
    println!(
        "one upload holds {MAX_PIECES} pieces ({TRAJECTORY_MEMORY_BYTES} bytes); longer trajectories \
         fly in parts of at most {PART_PIECES}, each written while the one before flies"
    );
    if fleet.agents.len() > 1 {
        println!(
            "separation ≥ {:.3} m (needs {:.3}), clearance ≥ {:.3} m (needs {:.3}) on the exported trajectories",
            fleet.min_separation_m,
            fleet.required_separation_m,
            fleet.min_clearance_m,
            fleet.required_clearance_m
        );
    }
    println!(
        "wrote {} trajectories, crazyflies.yaml and fly.py to {}",
        fleet.agents.len(),
        out.display()
    );
}
