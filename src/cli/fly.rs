//! `kestrel fly` (feature `crazyflie`): a finished run flown on real Crazyflies, or rehearsed with
//! stand-ins.

use std::path::PathBuf;

use kestrel::fly::FlySettings;

use super::status::Status;

/// Fly a finished run on real Crazyflies (or rehearse it with stand-ins).
///
/// The trajectories are those `kestrel export` fits and checks for Crazyswarm2 (written into
/// `--out` too). Each vehicle is connected at its agent's `[agents.crazyflie]` uri and checked before
/// anything flies: battery at least `--min-battery`, its position estimate converged, standing on
/// the ground within 0.3 m of below its start. Its pieces are written into its trajectory memory
/// and defined (a long trajectory in parts, each written into the half of the memory not being
/// flown), the fleet takes off to the starts' heights, moves to the starts, and one start sends the
/// fleet's trajectories together. The flight is watched on each vehicle's own position estimate,
/// logged every 20 ms: every vehicle lands on Ctrl-C, when a vehicle's link goes silent for 0.5 s,
/// when one leaves the world's bounds by more than `--geofence-margin`, or when one is further than
/// `--max-deviation` from its trajectory. Writes `flight.rrd` (the world, each vehicle's trajectory
/// and measured poses, its tracking error) and `flight.json` (how the flight ended; per vehicle its
/// deviation, clearance, landing, and the task verdict of the runtime monitor on its measured
/// trace, with the run's actions and cycles). Exits 0 when flown to the end, landed and every task
/// satisfied; 1 otherwise; 130 when interrupted.
///
/// `--rehearse` flies stand-in Crazyflies instead, which speak the same protocol and fly what they
/// are sent exactly, on virtual time (at once; `--real-time` on the wall clock, so that Ctrl-C can
/// be tried).
#[derive(clap::Args)]
pub struct Args {
    /// The run folder: what `kestrel run` wrote (its `--out`).
    run_dir: PathBuf,
    /// Folder for the flight: the uploaded trajectories, `flight.rrd`, `flight.json`.
    #[arg(short, long)]
    out: PathBuf,
    /// The mission the run flew; default the copy in the run folder.
    #[arg(long)]
    mission: Option<PathBuf>,
    /// Fly stand-ins, not vehicles: no radio needed.
    #[arg(long)]
    rehearse: bool,
    /// With --rehearse: on the wall clock instead of virtual time.
    #[arg(long, requires = "rehearse")]
    real_time: bool,
    /// How far outside the world's bounds a vehicle may go, m.
    #[arg(long, default_value_t = FlySettings::default().geofence_margin_m)]
    geofence_margin: f64,
    /// How far from its trajectory a vehicle may be, m.
    #[arg(long, default_value_t = FlySettings::default().max_deviation_m)]
    max_deviation: f64,
    /// Lowest battery voltage to take off with, V.
    #[arg(long, default_value_t = FlySettings::default().min_battery_v)]
    min_battery: f64,
    /// Machine-readable output (the flight report).
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Status {
    #[cfg(feature = "crazyflie")]
    {
        live::run(args)
    }
    #[cfg(not(feature = "crazyflie"))]
    {
        let _ = args;
        super::status::usage_error(
            "this kestrel was built without real vehicles: build it with `cargo build --release \
             --features crazyflie` (it builds libusb from source where the system has none)",
        )
    }
}

/// The flight, with the feature `crazyflie`.
#[cfg(feature = "crazyflie")]
mod live {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    use kestrel::fly::fleet::{self, VehicleProblem};
    use kestrel::fly::report::{FlightReport, record, report, run_marks};
    use kestrel::fly::{Abort, FlySettings, fly_fleet};

    use super::super::input::run_mission;
    use super::super::output::emit;
    use super::super::status::{Status, failure, usage_error};
    use super::Args;

    pub fn run(args: Args) -> Status {
        let settings = FlySettings {
            geofence_margin_m: args.geofence_margin,
            max_deviation_m: args.max_deviation,
            min_battery_v: args.min_battery,
            ..FlySettings::default()
        };
        if let Some((key, problem)) = settings.validate().into_iter().next() {
            let flag = match key {
                "geofence_margin_m" => "--geofence-margin",
                "max_deviation_m" => "--max-deviation",
                "min_battery_v" => "--min-battery",
                other => other,
            };
            return usage_error(format!("{flag} {problem}"));
        }
        let (mission, mission_path) = match run_mission(&args.run_dir, args.mission.as_deref()) {
            Ok(x) => x,
            Err(status) => return status,
        };
        if !args.rehearse
            && let Err(problem) = fleet::check_vehicles(&mission)
        {
            let what = match problem {
                VehicleProblem::NoUri { .. } => "give each agent its vehicle's address",
                VehicleProblem::SharedUri { .. } => "give each agent its own",
            };
            return usage_error(format!(
                "{problem}: {what} in {}, or --rehearse to fly stand-ins",
                mission_path.display()
            ));
        }
        let flights = match fleet::flights(&mission, &args.run_dir, &args.out) {
            Ok(f) => f,
            Err(e) => return failure(e),
        };
        let runtime = {
            let mut b = tokio::runtime::Builder::new_current_thread();
            b.enable_all();
            if args.rehearse && !args.real_time {
                b.start_paused(true);
            }
            b.build()
        };
        let runtime = match runtime {
            Ok(r) => r,
            Err(e) => return failure(format!("cannot start the flight's runtime: {e}")),
        };
        let interrupt = Arc::new(AtomicBool::new(false));
        let log = runtime.block_on(async {
            let flag = interrupt.clone();
            tokio::spawn(async move {
                if wait_for_signal().await {
                    flag.store(true, Ordering::SeqCst);
                }
            });
            let links = fleet::open_links(&mission, args.rehearse).await?;
            fly_fleet(
                &mission,
                &flights,
                links,
                &settings,
                interrupt.clone(),
                &|what| eprintln!("fly: {what}"),
            )
            .await
        });
        let log = match log {
            Ok(l) => l,
            Err(e) => return failure(e),
        };
        let marks = run_marks(&mission, &args.run_dir);
        let flight = report(
            &mission,
            &args.run_dir,
            &flights,
            &log,
            &marks,
            args.rehearse,
        );
        let recording_id = format!("{}-flight", mission.name);
        if let Err(e) = record(&mission, &args.out, &recording_id, &flights, &log) {
            return failure(e);
        }
        let path = args.out.join("flight.json");
        let text = serde_json::to_string_pretty(&flight).unwrap_or_default();
        if let Err(e) = std::fs::write(&path, text) {
            return usage_error(format!("cannot write {}: {e}", path.display()));
        }
        let shown = emit(&flight, args.json, || print_flight(&flight, &args.out));
        if shown != Status::SUCCESS {
            return shown;
        }
        match &flight.abort {
            Some(a) if a.reason == Abort::Interrupted => Status(130),
            _ if flight.ok => Status::SUCCESS,
            _ => Status::FAILURE,
        }
    }

    /// Ctrl-C or SIGTERM; false when signals cannot be watched.
    async fn wait_for_signal() -> bool {
        let Ok(mut term) =
            tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        else {
            return tokio::signal::ctrl_c().await.is_ok();
        };
        tokio::select! {
            r = tokio::signal::ctrl_c() => r.is_ok(),
            _ = term.recv() => true,
        }
    }

    fn print_flight(flight: &FlightReport, out: &std::path::Path) {
        println!(
            "{:<10} {:>6} {:>7} {:>9} {:>10} {:>7}  task",
            "agent", "pieces", "uploads", "max off", "clearance", "landed"
        );
        for a in &flight.agents {
            println!(
                "{:<10} {:>6} {:>7} {:>6.1} cm {:>8.2} m {:>7}  {}",
                a.name,
                a.pieces,
                a.uploads,
                a.max_deviation_m * 100.0,
                a.min_clearance_m,
                if a.landed { "yes" } else { "NO" },
                if a.satisfied {
                    "satisfied"
                } else {
                    "NOT satisfied"
                }
            );
        }
        if flight.agents.len() > 1 {
            println!(
                "separation ≥ {:.3} m (needs {:.3}) on the measured positions",
                flight.min_separation_m, flight.required_separation_m
            );
        }
        match &flight.abort {
            Some(a) => println!("landed early at {:.2} s: {}", a.at_s, a.text),
            None if flight.started => println!("flown to the end ({:.1} s)", flight.duration_s),
            None => println!("not started"),
        }
        println!(
            "{}wrote flight.rrd and flight.json to {}",
            if flight.rehearsal {
                "rehearsal with stand-ins: "
            } else {
                ""
            },
            out.display()
        );
    }
}
