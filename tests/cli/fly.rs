//! A run's flight judged again: the runtime monitor replayed on the recorded poses with the run's
//! actions and cycles gives the run's verdict (what `kestrel fly` relies on for a real flight);
//! with the feature `crazyflie`, `kestrel fly --rehearse` flies a run on stand-in Crazyflies to
//! the end, lands every vehicle on Ctrl-C, and refuses what it cannot fly.

use std::path::Path;

use kestrel::ltl::{TranslateOptions, translate};
use kestrel::navigate::itinerary::label_at;
use kestrel::navigate::monitor::{TraceMarks, replay};
use kestrel::record::flown::read_flight;
use serde_json::Value;

use crate::support::{repo, run_ok};

/// Flies two_rooms into `dir/run` and returns its report.
fn two_rooms(dir: &Path) -> Value {
    let mission = repo().join("missions/two_rooms.toml");
    let run_dir = dir.join("run");
    run_ok(&[
        "run",
        mission.to_str().expect("utf-8"),
        "--out",
        run_dir.to_str().expect("utf-8"),
        "-q",
    ]);
    serde_json::from_str(&std::fs::read_to_string(run_dir.join("report.json")).expect("report"))
        .expect("json")
}

#[test]
fn a_flight_replayed_through_the_monitor_gets_the_runs_verdict() {
    let dir = tempfile::tempdir().expect("tempdir");
    let report = two_rooms(dir.path());
    let mission = kestrel::mission::load(&repo().join("missions/two_rooms.toml")).expect("loads");
    for (agent, reported) in mission
        .agents
        .iter()
        .zip(report["agents"].as_array().expect("agents"))
    {
        assert_eq!(reported["name"], agent.name.as_str());
        let marks: TraceMarks =
            serde_json::from_value(reported["trace"].clone()).expect("the run's trace marks");
        let (_, poses) = read_flight(
            &dir.path().join(format!("run/{}.rrd", agent.name)),
            &agent.name,
        )
        .expect("the recorded flight");
        let trace = || {
            poses
                .iter()
                .map(|p| (p.time, label_at(&mission.world, &p.position).1))
                .collect::<Vec<_>>()
        };
        let automaton =
            translate(&agent.task.formula, TranslateOptions::default()).expect("translates");
        let verdict = replay(automaton.clone(), &agent.task.formula, &marks, trace());
        assert_eq!(
            verdict.satisfied(),
            reported["satisfied"].as_bool().expect("bool"),
            "{}: {verdict:?} against the run's {}",
            agent.name,
            reported["verdict"]
        );
        assert!(
            verdict.satisfied(),
            "{}: two_rooms is satisfied",
            agent.name
        );
        assert_eq!(
            verdict.cycles as u64,
            reported["cycles"].as_u64().expect("cycles")
        );
        // The oracle can say no: without the actions the run performed, `G F pick` fails.
        if !marks.actions.is_empty() {
            let bare = TraceMarks {
                actions: Vec::new(),
                ..marks.clone()
            };
            let verdict = replay(automaton, &agent.task.formula, &bare, trace());
            assert!(!verdict.satisfied(), "{}: {verdict:?}", agent.name);
        }
    }
}

#[cfg(feature = "crazyflie")]
#[test]
fn a_rehearsal_flies_the_run_to_the_end_and_ctrl_c_lands_every_vehicle() {
    use crate::support::{kestrel, read_rrd, run};

    let dir = tempfile::tempdir().expect("tempdir");
    let report = two_rooms(dir.path());
    let run_dir = dir.path().join("run");
    let run_s = run_dir.to_str().expect("utf-8");
    // To the end, on virtual time.
    let out = dir.path().join("flight");
    let flown = run_ok(&[
        "fly",
        run_s,
        "--out",
        out.to_str().expect("utf-8"),
        "--rehearse",
        "--json",
    ]);
    let flight: Value = serde_json::from_slice(&flown.stdout).expect("the flight report");
    let written: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("flight.json")).expect("flight.json"),
    )
    .expect("json");
    assert_eq!(flight, written);
    assert_eq!(flight["ok"], true, "{flight:#}");
    assert_eq!(flight["rehearsal"], true);
    assert!(flight["abort"].is_null());
    let sim_time = report["sim_time_s"].as_f64().expect("s");
    let duration = flight["duration_s"].as_f64().expect("s");
    assert!(
        (duration - sim_time).abs() < 0.5,
        "{duration} s flown of a {sim_time} s run"
    );
    assert!(
        flight["min_separation_m"].as_f64() >= flight["required_separation_m"].as_f64(),
        "{flight:#}"
    );
    for a in flight["agents"].as_array().expect("agents") {
        let name = a["name"].as_str().expect("name");
        assert_eq!(a["landed"], true, "{name}");
        assert_eq!(a["satisfied"], true, "{name}: {a:#}");
        assert!(
            a["max_deviation_m"].as_f64().expect("m") < 0.03,
            "{name}: {a:#}"
        );
        assert!(
            a["min_clearance_m"].as_f64() >= a["safety_radius_m"].as_f64(),
            "{name}: {a:#}"
        );
        assert!(
            out.join(format!("{name}.csv")).is_file(),
            "{name}'s upload written"
        );
    }
    let contents = read_rrd(&out.join("flight.rrd"));
    for e in [
        "/agents/uav1/body",
        "/agents/uav2/body",
        "/agents/uav1/tracking_error",
        "/world/bounds",
    ] {
        assert!(contents.recording_entities.contains(e), "{e}: {contents:?}");
    }
    assert!(contents.timelines.contains("sim_time"));
    assert_eq!(contents.app_ids.iter().collect::<Vec<_>>(), vec!["kestrel"]);

    // Without addresses it refuses to fly, naming the agents; twice the same address too.
    let refused = run(&["fly", run_s, "--out", out.to_str().expect("utf-8")]);
    assert_eq!(refused.status.code(), Some(2));
    let says = String::from_utf8_lossy(&refused.stderr);
    assert!(
        says.contains("uav1 and uav2 have no [agents.crazyflie] uri"),
        "{says}"
    );
    assert!(says.contains("--rehearse"), "{says}");
    let text = std::fs::read_to_string(run_dir.join("mission.toml")).expect("mission");
    let with = |second: &str| {
        let mut n = 0;
        text.lines()
            .map(|l| {
                if l.starts_with("vehicle = ") {
                    n += 1;
                    let uri = if n == 1 {
                        "radio://0/80/2M/E7E7E7E701"
                    } else {
                        second
                    };
                    format!("{l}\ncrazyflie = {{ uri = \"{uri}\" }}")
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    let twice = dir.path().join("twice.toml");
    std::fs::write(&twice, with("radio://0/80/2M/E7E7E7E701")).expect("write");
    let refused = run(&[
        "fly",
        run_s,
        "--out",
        out.to_str().expect("utf-8"),
        "--mission",
        twice.to_str().expect("utf-8"),
    ]);
    assert_eq!(refused.status.code(), Some(2));
    let says = String::from_utf8_lossy(&refused.stderr);
    assert!(
        says.contains("uav1 and uav2 both fly the vehicle at radio://0/80/2M/E7E7E7E701"),
        "{says}"
    );
    // Real addresses on a machine without a radio: an error, not a panic.
    let own = dir.path().join("own.toml");
    std::fs::write(&own, with("radio://0/80/2M/E7E7E7E702")).expect("write");
    let failed = run(&[
        "fly",
        run_s,
        "--out",
        out.to_str().expect("utf-8"),
        "--mission",
        own.to_str().expect("utf-8"),
    ]);
    let says = String::from_utf8_lossy(&failed.stderr);
    assert_eq!(failed.status.code(), Some(1), "{says}");
    assert!(says.contains("USB") || says.contains("radio://"), "{says}");

    // On the wall clock, Ctrl-C two seconds after it says the trajectories started.
    let out = dir.path().join("interrupted");
    let mut child = kestrel()
        .args([
            "fly",
            run_s,
            "--out",
            out.to_str().expect("utf-8"),
            "--rehearse",
            "--real-time",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("kestrel fly starts");
    let stderr = child.stderr.take().expect("stderr");
    let (said, heard) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            let _ = said.send(line);
        }
    });
    let mut lines = Vec::new();
    loop {
        match heard.recv_timeout(std::time::Duration::from_secs(30)) {
            Ok(line) => {
                let started = line.starts_with("fly: trajectories started");
                lines.push(line);
                if started {
                    break;
                }
            }
            Err(_) => {
                let _ = child.kill();
                panic!("no start within 30 s: {lines:?}");
            }
        }
    }
    assert_eq!(
        lines
            .iter()
            .map(|l| l.split(" (").next().unwrap_or(""))
            .collect::<Vec<_>>(),
        [
            "fly: connected to 2 vehicles",
            "fly: every vehicle checked",
            "fly: taking off",
            "fly: going to the starts",
            "fly: trajectories started"
        ],
        "{lines:?}"
    );
    std::thread::sleep(std::time::Duration::from_secs(2));
    // SAFETY: kill(2) on our own child's pid.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("kestrel fly did not end 30 s after Ctrl-C");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    assert_eq!(status.code(), Some(130));
    let flight: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("flight.json")).expect("flight.json"),
    )
    .expect("json");
    assert_eq!(
        flight["abort"]["reason"]["kind"], "interrupted",
        "{flight:#}"
    );
    let at = flight["abort"]["at_s"].as_f64().expect("s");
    assert!(
        (1.9..3.0).contains(&at),
        "interrupted {at} s into the trajectories"
    );
    assert_eq!(flight["ok"], false);
    for a in flight["agents"].as_array().expect("agents") {
        assert_eq!(a["landed"], true, "{a:#}");
        assert_eq!(a["satisfied"], false, "{a:#}: stopped early");
    }
    // The recording was finalized on that path too.
    let contents = read_rrd(&out.join("flight.rrd"));
    assert!(contents.recording_entities.contains("/agents/uav1/body"));
}
