//! Flights of stand-in Crazyflies on tokio's paused clock: what each was sent, byte for byte, on a
//! flight to the end and on every path that lands the fleet early.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use nalgebra::Vector3;

use super::fake::{FakeCrazyflie, FakeRecord, Fault, HlCommand};
use super::report::report;
use super::{Abort, Flight, FlightLog, FlyError, FlySettings, fly_fleet};
use crate::export::crazyswarm2::{PART_PIECES, PIECE_BYTES, PartExport, split};
use crate::mission::Mission;
use crate::navigate::monitor::{CycleSpan, TraceMarks};
use crate::trajectory::polynomial::{Piecewise, Poly4Piece};

const MISSION: &str = r#"
schema_version = 1
name = "fly_test"
[world]
bounds = { min = [0.0, 0.0, 0.0], max = [6.0, 4.0, 2.5] }
resolution = 0.2
obstacles = [{ name = "post", shape = "box", min = [5.0, 3.0, 0.0], max = [5.5, 3.5, 2.5] }]
regions = [{ name = "goal", shape = "sphere", center = [3.0, 1.0, 1.0], radius = 0.3 }]
[[agents]]
name = "a"
start = [1.0, 1.0, 1.0]
vehicle = "crazyflie"
task = "F goal"
[[agents]]
name = "b"
start = [1.0, 3.0, 1.0]
vehicle = "crazyflie"
task = "F goal"
"#;

fn mission() -> Mission {
    Mission::from_text("fly_test.toml", MISSION, Path::new(".")).expect("the test mission loads")
}

/// A rest-to-rest septic piece from `a` to `b` in `duration` s (the C³ smoothstep).
fn mover(a: Vector3<f64>, b: Vector3<f64>, duration: f64) -> Poly4Piece {
    let sigma = [0.0, 0.0, 0.0, 0.0, 35.0, -84.0, 70.0, -20.0];
    let mut coefficients = [[0.0; 8]; 4];
    for axis in 0..3 {
        coefficients[axis][0] = a[axis];
        for k in 4..8 {
            coefficients[axis][k] = (b[axis] - a[axis]) * sigma[k] / duration.powi(k as i32);
        }
    }
    Poly4Piece {
        duration,
        coefficients,
    }
}

/// A flight of `pieces`, cut into uploads as the export cuts them.
fn flight(name: &str, start: Vector3<f64>, pieces: Vec<Poly4Piece>) -> Flight {
    let trajectory = Piecewise { pieces };
    let parts = split(&trajectory)
        .expect("the test trajectories split")
        .into_iter()
        .map(|range| PartExport {
            file: Default::default(),
            start_s: trajectory.pieces[..range.start]
                .iter()
                .map(|p| p.duration)
                .sum(),
            pieces: range,
            start_speed_m_s: 0.0,
        })
        .collect();
    Flight {
        name: name.into(),
        start,
        yaw: 0.0,
        trajectory,
        parts,
    }
}

/// `a` flies to the goal and hovers there; `b` holds its start.
fn flights() -> Vec<Flight> {
    let (a0, goal) = (Vector3::new(1.0, 1.0, 1.0), Vector3::new(3.0, 1.0, 1.0));
    let b0 = Vector3::new(1.0, 3.0, 1.0);
    vec![
        flight("a", a0, vec![mover(a0, goal, 3.0), mover(goal, goal, 2.0)]),
        flight("b", b0, vec![mover(b0, b0, 5.0)]),
    ]
}

/// Marks as a run of these flights leaves them: a's cycle is its hover at the goal.
fn marks() -> Vec<TraceMarks> {
    let cycle = |start_s, end_s| TraceMarks {
        actions: Vec::new(),
        cycles: vec![CycleSpan {
            start_s,
            end_s: Some(end_s),
        }],
        monitored_until_s: Some(end_s),
    };
    vec![cycle(3.5, 4.5), cycle(4.0, 4.5)]
}

/// Stand-ins at the flights' starts, with faults per vehicle.
fn fakes(flights: &[Flight], faults: Vec<Vec<Fault>>) -> Vec<FakeCrazyflie> {
    flights
        .iter()
        .zip(faults)
        .map(|(f, faults)| FakeCrazyflie::new(f.start, f.yaw, faults))
        .collect()
}

async fn fly(
    flights: &[Flight],
    fakes: &[FakeCrazyflie],
    settings: &FlySettings,
    interrupt: Arc<AtomicBool>,
) -> Result<FlightLog, FlyError> {
    let links = fakes.iter().map(FakeCrazyflie::connection).collect();
    fly_fleet(&mission(), flights, links, settings, interrupt, &|_| {}).await
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
        .expect("a runtime")
}

fn commands(r: &FakeRecord) -> Vec<&HlCommand> {
    r.commands.iter().map(|(_, c)| c).collect()
}

/// The time of the first command matching `pick`.
fn when(r: &FakeRecord, pick: impl Fn(&HlCommand) -> bool) -> Option<f64> {
    r.commands.iter().find(|(_, c)| pick(c)).map(|(t, _)| *t)
}

/// The pieces a defined trajectory holds in the stand-in's memory equal the flight's pieces in
/// single precision, coefficient by coefficient.
fn assert_uploaded(r: &FakeRecord, f: &Flight, part: usize, id: u8) {
    let range = f.parts[part].pieces.clone();
    let definition = r
        .commands
        .iter()
        .rev()
        .find_map(|(_, c)| match c {
            HlCommand::Define {
                id: i,
                offset,
                pieces,
                kind,
            } if *i == id && *pieces as usize == range.len() => Some((*offset, *pieces, *kind)),
            _ => None,
        })
        .unwrap_or_else(|| panic!("{}: trajectory {id} defined for part {part}", f.name));
    assert_eq!(definition.2, 0, "uncompressed poly4d");
    let (_, first) = f.slot(part);
    assert_eq!(definition.0 as usize, first * PIECE_BYTES);
    let stored = r.pieces(definition.0, definition.1);
    for (k, (s, p)) in stored.iter().zip(&f.trajectory.pieces[range]).enumerate() {
        assert_eq!(s.duration, p.duration as f32, "{} piece {k}", f.name);
        for axis in 0..4 {
            let want = p.coefficients[axis].map(|c| c as f32);
            assert_eq!(
                s.coefficients[axis], want,
                "{} piece {k} axis {axis}",
                f.name
            );
        }
    }
}

/// After `abort_at` (s since the stand-in was made), every vehicle whose link held got a landing
/// and then a stop, and nothing else.
fn assert_landed_after(r: &FakeRecord, name: &str, abort_at: f64) {
    let after: Vec<&HlCommand> = r
        .commands
        .iter()
        .filter(|(t, _)| *t >= abort_at - 1e-9)
        .map(|(_, c)| c)
        .collect();
    assert!(
        matches!(
            after.as_slice(),
            [.., HlCommand::Land { height, .. }, HlCommand::Stop] if *height == 0.0
        ),
        "{name} lands then stops after the abort: {after:?}"
    );
    assert!(
        r.landed,
        "{name} stands on the ground with its motors stopped"
    );
}

/// Every vehicle landed and stopped after the abort at `at` s into the trajectories.
fn assert_fleet_landed_after(flights: &[Flight], fakes: &[FakeCrazyflie], at: f64) {
    for (f, fake) in flights.iter().zip(fakes) {
        let r = fake.record();
        let start = when(&r, |c| matches!(c, HlCommand::Start { .. })).expect("started");
        assert_landed_after(&r, &f.name, start + at);
    }
}

#[test]
fn a_flight_to_the_end_uploads_the_pieces_starts_the_fleet_at_once_and_lands() {
    let flights = flights();
    let fakes = fakes(&flights, vec![vec![], vec![]]);
    let log = runtime()
        .block_on(fly(
            &flights,
            &fakes,
            &FlySettings::default(),
            Arc::default(),
        ))
        .expect("the flight flies");
    assert_eq!(log.abort, None);
    assert!(log.started && log.landed.iter().all(|&l| l));
    let records: Vec<FakeRecord> = fakes.iter().map(FakeCrazyflie::record).collect();
    for (r, f) in records.iter().zip(&flights) {
        assert_uploaded(r, f, 0, 1);
        assert_eq!(r.arming, vec![true]);
        assert!(
            r.param_writes
                .contains(&("commander.enHighLevel".into(), vec![1])),
            "{}: the high-level commander enabled",
            f.name
        );
        let c = commands(r);
        // Take-off to the start's height, then to the start itself, then the trajectory.
        assert!(
            matches!(c[1], HlCommand::TakeOff { height, yaw: Some(y), .. } if *height == f.start.z as f32 && *y == 0.0)
        );
        assert!(
            matches!(c[2], HlCommand::GoTo { position, relative: false, .. }
            if *position == [f.start.x as f32, f.start.y as f32, f.start.z as f32])
        );
        assert!(matches!(
            c[3],
            HlCommand::Start {
                id: 1,
                time_scale,
                relative: false,
                reversed: false,
                group_mask: 0
            } if *time_scale == 1.0
        ));
        assert!(
            matches!(c[4..], [HlCommand::Land { .. }, HlCommand::Stop]),
            "{c:?}"
        );
        assert!(r.landed);
    }
    // One start: both trajectories began in the same instant, and the landing came after the
    // longest had ended.
    let start =
        |r: &FakeRecord| when(r, |c| matches!(c, HlCommand::Start { .. })).expect("started");
    assert!((start(&records[0]) - start(&records[1])).abs() < 1e-3);
    let land = when(&records[0], |c| matches!(c, HlCommand::Land { .. })).expect("landed");
    assert!(land >= start(&records[0]) + 5.0);
    // The stand-ins flew what they were sent: the estimates follow the trajectories, a reaches the
    // goal, and its task holds on the measured trace; b never went to the goal.
    let flight = report(&mission(), Path::new("run"), &flights, &log, &marks(), true);
    assert!(
        flight.agents[0].max_deviation_m < 0.01,
        "{:?}",
        flight.agents[0]
    );
    assert!(flight.agents[0].satisfied, "{:?}", flight.agents[0]);
    assert!(!flight.agents[1].satisfied, "b never reached the goal");
    assert!(!flight.ok, "one task is not satisfied");
    assert!(
        (flight.min_separation_m - 2.0).abs() < 0.02,
        "{}",
        flight.min_separation_m
    );
    assert!(fakes[0].position().z.abs() < 1e-9, "a stands on the ground");
}

#[test]
fn a_long_trajectory_is_flown_in_parts_each_written_into_the_half_not_flown() {
    // 40 pieces of 0.5 s: more than the 31 the memory holds at once.
    let a0 = Vector3::new(1.0, 1.0, 1.0);
    let pieces: Vec<Poly4Piece> = (0..40)
        .map(|k| {
            let x = |k: usize| Vector3::new(1.0 + 0.02 * k as f64, 1.0, 1.0);
            mover(x(k), x(k + 1), 0.5)
        })
        .collect();
    let flights = vec![flight("a", a0, pieces)];
    assert_eq!(flights[0].parts.len(), 3, "{:?}", flights[0].parts);
    let fakes = fakes(&flights, vec![vec![]]);
    let log = runtime()
        .block_on(fly(
            &flights,
            &fakes,
            &FlySettings::default(),
            Arc::default(),
        ))
        .expect("the flight flies");
    assert_eq!(log.abort, None);
    let r = fakes[0].record();
    let starts: Vec<(f64, u8)> = r
        .commands
        .iter()
        .filter_map(|(t, c)| match c {
            HlCommand::Start { id, .. } => Some((*t, *id)),
            _ => None,
        })
        .collect();
    assert_eq!(
        starts.iter().map(|s| s.1).collect::<Vec<_>>(),
        vec![1, 2, 1],
        "parts alternate between the halves"
    );
    for (k, part) in flights[0].parts.iter().enumerate() {
        let late = starts[k].0 - starts[0].0 - part.start_s;
        assert!(
            (-1e-9..0.05).contains(&late),
            "part {k} starts {late} s late"
        );
    }
    // The last part went into the first half after the first part was flown.
    assert_uploaded(&r, &flights[0], 2, 1);
    assert_uploaded(&r, &flights[0], 1, 2);
    assert!(
        flights[0]
            .parts
            .iter()
            .all(|p| p.pieces.len() <= PART_PIECES)
    );
    // Part 3's definition came after part 2 started, into the half part 1 had held.
    let third = r
        .commands
        .iter()
        .filter(|(_, c)| matches!(c, HlCommand::Define { id: 1, .. }))
        .nth(1)
        .map(|(t, _)| *t)
        .expect("part 3 defined");
    assert!(
        third >= starts[1].0 && third < starts[2].0,
        "written while part 2 flew"
    );
    let flight = report(
        &mission(),
        Path::new("run"),
        &flights,
        &log,
        &[TraceMarks::default()],
        true,
    );
    assert!(
        flight.agents[0].max_deviation_m < 0.01,
        "{:?}",
        flight.agents[0]
    );
}

/// Each way to land early, and what every stand-in was sent after it.
#[test]
fn every_abort_lands_the_fleet_and_says_why() {
    let settings = FlySettings::default();
    // Ctrl-C two seconds into the trajectories.
    let flights = flights();
    let fakes_i = fakes(&flights, vec![vec![], vec![]]);
    let interrupt = Arc::new(AtomicBool::new(false));
    let flag = interrupt.clone();
    let log = runtime()
        .block_on(async {
            let watcher = fakes_i[0].clone();
            tokio::spawn(async move {
                // Once a started, two seconds on.
                loop {
                    if watcher
                        .record()
                        .commands
                        .iter()
                        .any(|(_, c)| matches!(c, HlCommand::Start { .. }))
                    {
                        break;
                    }
                    tokio::time::sleep(Duration::from_millis(5)).await;
                }
                tokio::time::sleep(Duration::from_secs(2)).await;
                flag.store(true, Ordering::SeqCst);
            });
            fly(&flights, &fakes_i, &settings, interrupt).await
        })
        .expect("flies");
    let (at, why) = log.abort.clone().expect("interrupted");
    assert_eq!(why, Abort::Interrupted);
    assert!((2.0..2.05).contains(&at), "{at}");
    assert_fleet_landed_after(&flights, &fakes_i, at);
    let flight = report(&mission(), Path::new("run"), &flights, &log, &marks(), true);
    assert!(!flight.agents[0].satisfied, "a was stopped before the goal");
    assert!(!flight.ok);

    // a's link dies one second in: b lands, a cannot be told to.
    let fakes_l = fakes(
        &flights,
        vec![
            vec![Fault::LoseLinkAfterStart(Duration::from_secs(1))],
            vec![],
        ],
    );
    let log = runtime()
        .block_on(fly(&flights, &fakes_l, &settings, Arc::default()))
        .expect("flies");
    let (at, why) = log.abort.clone().expect("lost");
    assert!(
        matches!(&why, Abort::LinkLost { agent, silent_s } if agent == "a" && *silent_s > settings.link_timeout_s),
        "{why:?}"
    );
    assert!(
        (1.45..1.6).contains(&at),
        "noticed one timeout after the silence: {at}"
    );
    assert_eq!(log.landed, vec![false, true]);
    let ra = fakes_l[0].record();
    assert!(
        ra.lost_packets >= 2,
        "a's landing and stop were lost on the way"
    );
    assert!(!ra.landed, "a still flies");
    let rb = fakes_l[1].record();
    let start = when(&rb, |c| matches!(c, HlCommand::Start { .. })).expect("started");
    assert_landed_after(&rb, "b", start + at);
    assert!(why.to_string().contains("land it by hand"), "{why}");

    // b's estimate drifts 1 m/s sideways from one second in: past 0.3 m, the fleet lands.
    let drift = Fault::DriftAfterStart {
        after: Duration::from_secs(1),
        velocity: Vector3::new(0.0, 1.0, 0.0),
    };
    let fakes_d = fakes(&flights, vec![vec![], vec![drift.clone()]]);
    let log = runtime()
        .block_on(fly(&flights, &fakes_d, &settings, Arc::default()))
        .expect("flies");
    let (at, why) = log.abort.clone().expect("deviated");
    assert!(
        matches!(&why, Abort::Deviation { agent, distance_m, limit_m } if agent == "b" && *distance_m > *limit_m),
        "{why:?}"
    );
    assert!((1.3..1.4).contains(&at), "{at}");
    assert_fleet_landed_after(&flights, &fakes_d, at);

    // The same drift with a loose deviation limit: b leaves the world (y > 4 m + 0.3 m).
    let loose = FlySettings {
        max_deviation_m: 100.0,
        ..settings
    };
    let fakes_g = fakes(&flights, vec![vec![], vec![drift]]);
    let log = runtime()
        .block_on(fly(&flights, &fakes_g, &loose, Arc::default()))
        .expect("flies");
    let (at, why) = log.abort.clone().expect("left the geofence");
    assert!(
        matches!(&why, Abort::Geofence { agent, position, .. } if agent == "b" && position[1] > 4.3),
        "{why:?}"
    );
    assert!((2.3..2.4).contains(&at), "{at}");
    assert_fleet_landed_after(&flights, &fakes_g, at);
}

/// A vehicle not ready keeps the whole fleet on the ground, and the error says which and why.
#[test]
fn a_vehicle_not_ready_keeps_the_fleet_on_the_ground() {
    let flights = flights();
    /// Faults per vehicle, a's displacement from below its start, what the error says.
    struct Case(Vec<Vec<Fault>>, Option<Vector3<f64>>, &'static str);
    let cases = vec![
        Case(vec![vec![], vec![Fault::Battery(3.5)]], None, "3.50 V"),
        Case(
            vec![vec![Fault::NoPositioning], vec![]],
            None,
            "did not converge",
        ),
        Case(
            vec![vec![], vec![]],
            Some(Vector3::new(0.5, 0.0, 0.0)),
            "place it under its start",
        ),
    ];
    for Case(faults, misplaced, says) in cases {
        let mut fakes = fakes(&flights, faults);
        if let Some(offset) = misplaced {
            fakes[0] = FakeCrazyflie::new(flights[0].start + offset, 0.0, Vec::new());
        }
        let err = runtime()
            .block_on(fly(
                &flights,
                &fakes,
                &FlySettings::default(),
                Arc::default(),
            ))
            .expect_err("not flown");
        let text = err.to_string();
        assert!(matches!(err, FlyError::Preflight { .. }), "{text}");
        assert!(text.contains(says), "{text}");
        for f in &fakes {
            let r = f.record();
            assert!(
                !r.commands
                    .iter()
                    .any(|(_, c)| matches!(c, HlCommand::TakeOff { .. })),
                "nothing took off: {:?}",
                r.commands
            );
        }
    }
}

/// Ctrl-C while the vehicles are checked and loaded: none takes off.
#[test]
fn ctrl_c_before_take_off_keeps_the_fleet_on_the_ground() {
    let flights = flights();
    let fakes = fakes(&flights, vec![vec![], vec![]]);
    let log = runtime()
        .block_on(fly(
            &flights,
            &fakes,
            &FlySettings::default(),
            Arc::new(AtomicBool::new(true)),
        ))
        .expect("flies");
    assert_eq!(log.abort, Some((0.0, Abort::Interrupted)));
    assert!(!log.started);
    for f in &fakes {
        let r = f.record();
        assert!(
            !r.commands
                .iter()
                .any(|(_, c)| matches!(c, HlCommand::TakeOff { .. } | HlCommand::Start { .. })),
            "{:?}",
            r.commands
        );
        assert!(f.position().z.abs() < 1e-9);
    }
}
