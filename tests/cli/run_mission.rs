//! `kestrel run`: multi-process execution over iceoryx2 — the thesis mission end to end, reproducible
//! recordings, an agent killed mid-run, SIGTERM to the coordinator, and the three-agent warehouse.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::support::{before_footer, kestrel, message_count, read_rrd, repo};

pub(crate) fn mission(name: &str) -> String {
    repo()
        .join("missions")
        .join(name)
        .to_str()
        .expect("utf-8")
        .to_string()
}

/// Runs `kestrel run MISSION --out DIR ...` to the end; returns (exit code, report, wall time).
pub(crate) fn run_to_end(mission: &str, out: &Path, extra: &[&str]) -> (i32, Value, Duration) {
    let started = Instant::now();
    let output = kestrel()
        .args([
            "run",
            mission,
            "--out",
            out.to_str().expect("utf-8"),
            "--json",
            "-q",
        ])
        .args(extra)
        .stdin(Stdio::null())
        .output()
        .expect("kestrel runs");
    let wall = started.elapsed();
    let report: Value = serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "the report is JSON ({e}); stderr: {}",
            String::from_utf8_lossy(&output.stderr)
        )
    });
    let written: Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("report.json")).expect("report.json is written"),
    )
    .expect("report.json is JSON");
    assert_eq!(written, report, "printed and written reports agree");
    (output.status.code().unwrap_or(-1), report, wall)
}

fn process_alive(pid: u64) -> bool {
    // A zombie is not alive: it has exited and only waits to be reaped.
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .is_ok_and(|s| s.split(" ").nth(2).is_none_or(|state| state != "Z"))
}

/// Nothing of the run is left: no process, no iceoryx2 file with the run's prefix.
pub(crate) fn assert_released(report: &Value) {
    for a in report["agents"].as_array().expect("agents") {
        let pid = a["pid"].as_u64().expect("pid");
        assert!(!process_alive(pid), "agent process {pid} is still running");
    }
    let prefix = report["transport_prefix"].as_str().expect("prefix");
    assert!(prefix.starts_with("kestrel_"), "{prefix}");
    let left = kestrel::comm::services::leftover_files(prefix);
    assert!(left.is_empty(), "shared memory left behind: {left:?}");
}

fn rrds(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("run folder")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "rrd"))
        .collect();
    v.sort();
    v
}

#[test]
fn the_thesis_mission_runs_end_to_end_satisfying_both_tasks_safely() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let (code, report, wall) = run_to_end(&mission("thesis_two_agents.toml"), &out, &[]);
    assert_eq!(code, 0, "{report:#}");
    assert!(wall < Duration::from_secs(60), "took {wall:?}");
    assert_eq!(report["ok"], true, "{report:#}");
    let agents = report["agents"].as_array().expect("agents");
    assert_eq!(agents.len(), 2);
    let pids: BTreeSet<u64> = agents
        .iter()
        .map(|a| a["pid"].as_u64().expect("pid"))
        .collect();
    assert_eq!(pids.len(), 2, "one process per agent");
    assert!(!pids.contains(&u64::from(std::process::id())));
    for a in agents {
        let name = a["name"].as_str().expect("name");
        assert_eq!(a["satisfied"], true, "{name}: {a:#}");
        assert_eq!(a["cycles"], 2, "{name} flew the suffix cycle twice");
        assert!(a["distance_m"].as_f64().expect("distance") > 3.0);
        let sep = a["min_separation_m"].as_f64().expect("separation");
        assert!(sep >= a["required_separation_m"].as_f64().expect("required"));
        assert!(a["min_clearance_m"].as_f64().expect("clearance") >= 0.12);
        assert_eq!(a["exit"], "exit 0");
        // Every segment that moves is flown on a DMOC trajectory (the rest are hovers in place).
        let dmoc = a["dmoc_segments"].as_u64().expect("dmoc segments");
        assert!(dmoc >= 3, "{name}: only {dmoc} DMOC segments: {a:#}");
        assert!(
            a["warnings"].as_array().expect("warnings").is_empty(),
            "{name}: {a:#}"
        );
    }
    assert!(report["sim_time_s"].as_f64().expect("sim time") > 10.0);
    assert_released(&report);

    // Every process's recording decodes, with the run's recording id and the expected entities.
    let files = rrds(&out);
    assert_eq!(files.len(), 3, "{files:?}");
    let coordinator = read_rrd(&out.join("coordinator.rrd"));
    for e in [
        "/world/bounds",
        "/world/obstacles/table",
        "/world/regions/r0",
        "/messages/hl",
        "/messages/ll",
        "/report",
    ] {
        assert!(coordinator.recording_entities.contains(e), "{e} missing");
    }
    assert!(coordinator.blueprint_entities.contains("/viewport"));
    for agent in ["uav1", "uav2"] {
        let c = read_rrd(&out.join(format!("{agent}.rrd")));
        assert_eq!(c.app_ids, BTreeSet::from(["kestrel".to_string()]));
        assert!(c.timelines.contains("sim_time") && !c.timelines.contains("log_time"));
        for e in [
            format!("/agents/{agent}/body"),
            format!("/agents/{agent}/trail"),
            format!("/agents/{agent}/rotors/1"),
            format!("/agents/{agent}/altitude"),
            format!("/agents/{agent}/task/buchi"),
            format!("/agents/{agent}/task/state"),
            format!("/agents/{agent}/plan/prefix"),
            format!("/agents/{agent}/summary"),
            format!("/agents/{agent}/dmoc/001/result"),
            format!("/agents/{agent}/dmoc/001/kkt"),
            format!("/agents/{agent}/dmoc/001/flown"),
        ] {
            assert!(c.recording_entities.contains(&e), "{e} missing");
        }
        for prefix in ["bitrrt/", "dmoc/"] {
            let p = format!("/agents/{agent}/{prefix}");
            assert!(
                c.recording_entities.iter().any(|e| e.starts_with(&p)),
                "no {p} entities"
            );
        }
    }
}

#[test]
fn the_same_mission_and_seed_record_the_same_content() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for out in [&a, &b] {
        let (code, report, _) = run_to_end(
            &mission("thesis_two_agents.toml"),
            out,
            &["--recording-id", "determinism"],
        );
        assert_eq!(code, 0, "{report:#}");
    }
    for name in ["coordinator.rrd", "uav1.rrd", "uav2.rrd"] {
        let (x, y) = (
            std::fs::read(a.join(name)).expect("a"),
            std::fs::read(b.join(name)).expect("b"),
        );
        assert!(
            before_footer(&x) == before_footer(&y),
            "{name}: the two runs recorded different content"
        );
    }
}

fn spawn_realtime(mission: &str, out: &Path) -> Child {
    kestrel()
        .args(["run", mission, "--out", out.to_str().expect("utf-8")])
        .args(["--json", "-q", "--realtime", "--heartbeat-timeout", "1"])
        .args(["--on-agent-loss", "fail"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("kestrel runs")
}

fn wait_for_processes(out: &Path) -> Value {
    let file = out.join("processes.json");
    let started = Instant::now();
    loop {
        if let Ok(text) = std::fs::read_to_string(&file)
            && let Ok(v) = serde_json::from_str::<Value>(&text)
        {
            return v;
        }
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "no processes.json"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(pid: u64, sig: &str) {
    let status = std::process::Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success());
}

fn report_of(child: Child) -> (i32, Value) {
    let output = child.wait_with_output().expect("the coordinator ends");
    let report = serde_json::from_slice(&output.stdout).expect("a JSON report");
    (output.status.code().unwrap_or(-1), report)
}

#[test]
fn a_killed_agent_is_detected_reported_and_cleaned_up() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("killed");
    let child = spawn_realtime(&mission("thesis_two_agents.toml"), &out);
    let processes = wait_for_processes(&out);
    std::thread::sleep(Duration::from_secs(2));
    let victim = processes["agents"][1]["pid"].as_u64().expect("pid");
    let killed = Instant::now();
    signal(victim, "-KILL");
    let (code, report) = report_of(child);
    let detected = killed.elapsed();
    assert_eq!(code, 1, "{report:#}");
    assert!(
        detected < Duration::from_secs(2),
        "detection and shutdown took {detected:?}"
    );
    assert_eq!(report["ok"], false);
    let failures = report["failures"].to_string();
    assert!(
        failures.contains(&format!(
            "agent uav2 (pid {victim}) died: killed by signal 9"
        )),
        "{failures}"
    );
    assert_eq!(report["agents"][1]["exit"], "killed by signal 9");
    assert_eq!(
        report["agents"][0]["exit"], "exit 0",
        "the other agent was stopped"
    );
    assert_released(&report);
    // The survivors' recordings are complete (a SIGKILLed process cannot finalize its own).
    for name in ["coordinator.rrd", "uav1.rrd"] {
        before_footer(&std::fs::read(out.join(name)).expect("recording"));
        read_rrd(&out.join(name));
    }

    // After a SIGKILL of everything, a new run works.
    let stale = dir.path().join("stale");
    let child = spawn_realtime(&mission("thesis_two_agents.toml"), &stale);
    let processes = wait_for_processes(&stale);
    std::thread::sleep(Duration::from_millis(500));
    signal(processes["coordinator"].as_u64().expect("pid"), "-KILL");
    for a in processes["agents"].as_array().expect("agents") {
        signal(a["pid"].as_u64().expect("pid"), "-KILL");
    }
    let _ = child.wait_with_output();
    let prefix = processes["transport_prefix"].as_str().expect("prefix");
    let (code, report, _) = run_to_end(
        &mission("thesis_two_agents.toml"),
        &dir.path().join("again"),
        &[],
    );
    assert_eq!(code, 0, "{report:#}");
    assert_released(&report);
    let left = kestrel::comm::services::leftover_files(prefix);
    assert!(
        left.is_empty(),
        "the killed run's files were not cleaned: {left:?}"
    );
}

/// With `--on-agent-loss continue`, a SIGKILLed agent no longer ends the run: the other flies its
/// task to the end, and the report says whom it lost, when and how.
#[test]
fn with_on_agent_loss_continue_the_others_fly_on_after_an_agent_is_killed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("continued");
    let child = kestrel()
        .args([
            "run",
            &mission("thesis_two_agents.toml"),
            "--out",
            out.to_str().expect("utf-8"),
        ])
        .args(["--json", "-q", "--realtime", "--heartbeat-timeout", "1"])
        .args(["--on-agent-loss", "continue"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("kestrel runs");
    let processes = wait_for_processes(&out);
    std::thread::sleep(Duration::from_secs(2));
    let victim = processes["agents"][1]["pid"].as_u64().expect("pid");
    signal(victim, "-KILL");
    let (code, report) = report_of(child);
    assert_eq!(code, 1, "a task was not satisfied: {report:#}");
    assert_eq!(report["ok"], false);
    let failures: Vec<String> = report["failures"]
        .as_array()
        .expect("failures")
        .iter()
        .map(|f| f.as_str().unwrap_or_default().to_string())
        .collect();
    let lost = failures
        .iter()
        .find(|f| {
            f.starts_with(&format!(
                "agent uav2 (pid {victim}) died: killed by signal 9 at t = "
            ))
        })
        .unwrap_or_else(|| panic!("the loss is reported: {failures:?}"));
    assert!(
        lost.ends_with("the others fly on (--on-agent-loss continue) around its last trajectory"),
        "{lost}"
    );
    let at: f64 = lost
        .split("at t = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|t| t.parse().ok())
        .expect("the time of the loss");
    assert!((1.0..4.0).contains(&at), "lost at {at} s");
    // The survivor flew its whole task, past the loss, and kept its separation from where the lost
    // one was.
    let survivor = &report["agents"][0];
    assert_eq!(survivor["satisfied"], true, "{survivor:#}");
    assert_eq!(survivor["exit"], "exit 0");
    assert!(
        survivor["done_s"].as_f64().expect("done") > at + 10.0,
        "{survivor:#}"
    );
    assert!(survivor["min_separation_m"].as_f64() >= survivor["required_separation_m"].as_f64());
    assert!(report["sim_time_s"].as_f64().expect("s") > at + 10.0);
    let lost_agent = &report["agents"][1];
    assert_eq!(lost_agent["exit"], "killed by signal 9");
    assert_eq!(lost_agent["satisfied"], false);
    assert!(
        failures
            .iter()
            .any(|f| f == "uav2: task not satisfied by the executed trace"),
        "{failures:?}"
    );
    assert_released(&report);
    for name in ["coordinator.rrd", "uav1.rrd"] {
        read_rrd(&out.join(name));
    }
}

#[test]
fn a_killed_coordinator_leaves_what_kestrel_clean_releases_and_refinalizes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("headless");
    let child = spawn_realtime(&mission("thesis_two_agents.toml"), &out);
    let processes = wait_for_processes(&out);
    std::thread::sleep(Duration::from_secs(3));
    signal(processes["coordinator"].as_u64().expect("pid"), "-KILL");
    let _ = child.wait_with_output();
    // The agents notice the coordinator is gone and stop, finalizing their own recordings.
    let stopped = Instant::now();
    for a in processes["agents"].as_array().expect("agents") {
        let pid = a["pid"].as_u64().expect("pid");
        while process_alive(pid) {
            assert!(
                stopped.elapsed() < Duration::from_secs(10),
                "agent {pid} outlived its coordinator"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    // The coordinator's recording reached the disk up to the last second, without its footer.
    let coordinator = out.join("coordinator.rrd");
    let kept = std::panic::catch_unwind(|| {
        before_footer(&std::fs::read(&coordinator).expect("recording")).len()
    });
    assert!(
        kept.is_err(),
        "a SIGKILLed writer cannot have written its footer"
    );
    let before = read_rrd(&coordinator);
    let messages = message_count(&coordinator);
    assert!(
        before
            .recording_entities
            .iter()
            .any(|e| e.contains("messages")),
        "the messages of the first seconds were flushed: {:?}",
        before.recording_entities
    );

    let output = kestrel()
        .args(["clean", out.to_str().expect("utf-8")])
        .output()
        .expect("kestrel clean runs");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert_eq!(output.status.code(), Some(0), "{stdout}");
    assert!(
        stdout.contains("coordinator.rrd: had no footer"),
        "{stdout}"
    );
    for f in rrds(&out) {
        before_footer(&std::fs::read(&f).expect("recording"));
    }
    assert_eq!(read_rrd(&coordinator), before, "nothing was lost");
    assert_eq!(message_count(&coordinator), messages);
    let prefix = processes["transport_prefix"].as_str().expect("prefix");
    let left = kestrel::comm::services::leftover_files(prefix);
    assert!(left.is_empty(), "shared memory left behind: {left:?}");
    // Cleaning again finds nothing to do.
    let again = kestrel()
        .args(["clean", out.to_str().expect("utf-8")])
        .output()
        .expect("kestrel clean runs");
    assert!(String::from_utf8_lossy(&again.stdout).contains("0 re-finalized, 3 already complete"));
}

#[test]
fn a_frozen_agent_misses_its_heartbeats_and_is_reported() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("frozen");
    let child = spawn_realtime(&mission("thesis_two_agents.toml"), &out);
    let processes = wait_for_processes(&out);
    std::thread::sleep(Duration::from_secs(2));
    let frozen = processes["agents"][0]["pid"].as_u64().expect("pid");
    let stopped = Instant::now();
    signal(frozen, "-STOP");
    let (code, report) = report_of(child);
    assert_eq!(code, 1, "{report:#}");
    let failures = report["failures"].to_string();
    assert!(
        failures.contains(&format!(
            "agent uav1 (pid {frozen}) sent no heartbeat for 1."
        )),
        "{failures}"
    );
    // Detected after the 1 s timeout; the frozen process is killed after the 5 s grace for Stop.
    assert!(
        stopped.elapsed() < Duration::from_secs(8),
        "{:?}",
        stopped.elapsed()
    );
    assert_released(&report);
}

#[test]
fn sigterm_stops_the_run_and_finalizes_every_recording() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("terminated");
    let child = spawn_realtime(&mission("thesis_two_agents.toml"), &out);
    let processes = wait_for_processes(&out);
    std::thread::sleep(Duration::from_secs(2));
    signal(processes["coordinator"].as_u64().expect("pid"), "-TERM");
    let (code, report) = report_of(child);
    assert_eq!(code, 130, "{report:#}");
    assert!(report["failures"].to_string().contains("interrupted"));
    assert_released(&report);
    for f in rrds(&out) {
        before_footer(&std::fs::read(&f).expect("recording"));
        read_rrd(&f);
    }
}

#[test]
fn every_shipped_mission_runs_and_satisfies_its_tasks() {
    // The warehouse has three agents; the DMOC world's goal region is smaller than an octree leaf
    // (the plan's label, not the leaf centre, says where to stop); the bench worlds are one robot.
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, agents) in [
        ("warehouse_three_agents.toml", 3),
        ("dmoc_two_obstacles.toml", 1),
        ("bench_boxes.toml", 1),
        ("bench_wall.toml", 1),
    ] {
        let out = dir.path().join(name);
        let (code, report, _) = run_to_end(&mission(name), &out, &[]);
        assert_eq!(code, 0, "{name}: {report:#}");
        let list = report["agents"].as_array().expect("agents");
        assert_eq!(list.len(), agents, "{name}");
        for a in list {
            assert_eq!(a["satisfied"], true, "{name}: {a:#}");
            assert_eq!(
                a["warnings"].as_array().map(Vec::len),
                Some(0),
                "{name}: {a:#}"
            );
        }
        assert_released(&report);
        assert_eq!(rrds(&out).len(), agents + 1, "{name}");
    }
}

#[test]
fn an_agent_without_a_plan_fails_the_run_cleanly_with_the_reason() {
    // The thesis mission with r2 (which uav2 must visit) caged by six thin walls.
    let dir = tempfile::tempdir().expect("tempdir");
    let text = kestrel::mission::thesis::embedded_thesis_mission();
    let mut cage = String::new();
    for (i, (a, b)) in [
        ([4.7, 0.5, 0.7], [5.7, 1.5, 0.8]),
        ([4.7, 0.5, 1.6], [5.7, 1.5, 1.7]),
        ([4.7, 0.5, 0.7], [4.8, 1.5, 1.7]),
        ([5.6, 0.5, 0.7], [5.7, 1.5, 1.7]),
        ([4.7, 0.5, 0.7], [5.7, 0.6, 1.7]),
        ([4.7, 1.4, 0.7], [5.7, 1.5, 1.7]),
    ]
    .iter()
    .enumerate()
    {
        cage.push_str(&format!(
            "[[world.obstacles]]\nname = \"cage{i}\"\nshape = \"box\"\nmin = {a:?}\nmax = {b:?}\n\n"
        ));
    }
    let caged = text.replacen("[[world.regions]]", &format!("{cage}[[world.regions]]"), 1);
    let path = dir.path().join("caged.toml");
    std::fs::write(&path, caged).expect("write");
    let (code, report, _) = run_to_end(path.to_str().expect("utf-8"), &dir.path().join("run"), &[]);
    assert_eq!(code, 1, "{report:#}");
    assert_eq!(report["ok"], false);
    let failures = report["failures"].to_string();
    assert!(
        failures.contains("region r2 is unreachable from uav2's start"),
        "{failures}"
    );
    assert_released(&report);
}

#[test]
fn the_metrics_table_has_a_row_per_agent_per_tick_and_the_reports_minima() {
    // Two agents swapping sides through one gap: their separation is the interesting figure.
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let (code, report, _) = run_to_end(&mission("contention_swap_gap.toml"), &out, &[]);
    assert_eq!(code, 0, "{report:#}");
    let text = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("sim_time_s,agent,x_m,y_m,z_m,speed_m_s,phase,clearance_m,separation_m,nearest")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let ticks = report["ticks"].as_u64().expect("ticks") as usize;
    for a in report["agents"].as_array().expect("agents") {
        let name = a["name"].as_str().expect("name");
        let mine: Vec<&Vec<&str>> = rows.iter().filter(|r| r[1] == name).collect();
        assert_eq!(mine.len(), ticks, "{name}: a row per tick");
        let min = |col: usize| {
            mine.iter()
                .filter(|r| !r[col].is_empty())
                .map(|r| r[col].parse::<f64>().expect("a number"))
                .fold(f64::INFINITY, f64::min)
        };
        // The same figures as the report, to the last bit.
        assert_eq!(
            min(8),
            a["min_separation_m"].as_f64().expect("separation"),
            "{name}"
        );
        assert_eq!(
            min(7),
            a["min_clearance_m"].as_f64().unwrap_or(f64::INFINITY),
            "{name}"
        );
        // Times increase, phases are named, the nearest is another agent.
        assert!(
            mine.windows(2)
                .all(|w| w[0][0].parse::<f64>().ok() < w[1][0].parse::<f64>().ok())
        );
        assert!(mine.iter().all(|r| !r[6].is_empty() && r[9] != name));
    }
    let c = read_rrd(&out.join("coordinator.rrd"));
    for a in report["agents"].as_array().expect("agents") {
        let name = a["name"].as_str().expect("name");
        assert!(
            c.recording_entities
                .contains(&format!("/metrics/separation/{name}"))
        );
        assert!(
            c.recording_entities
                .contains(&format!("/metrics/speed/{name}"))
        );
        assert!(
            c.recording_entities
                .contains(&format!("/metrics/phase/{name}"))
        );
    }
    // The two swap through one gap: they come within the pair range, so their pair is recorded.
    assert!(
        c.recording_entities
            .iter()
            .any(|e| e.starts_with("/metrics/pairs/")),
        "{:?}",
        c.recording_entities
    );
}

/// A region closed mid-patrol, with real processes: `missions/revision_dock_closed.toml` closes
/// dock_a at 8 s while both agents are on their way to it. Both stop, plan again from where they
/// are (progress kept), share dock_b for the rest of their cycles, never enter dock_a again, keep
/// their separation, and satisfy their tasks; the event is on stderr and in each agent's recording.
#[test]
fn a_dock_closed_mid_patrol_is_flown_around_by_both_agents_planning_again() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let output = kestrel()
        .args(["run", &mission("revision_dock_closed.toml"), "--out"])
        .arg(&out)
        .arg("--json")
        .stdin(Stdio::null())
        .output()
        .expect("kestrel runs");
    let report: Value = serde_json::from_slice(&output.stdout).expect("a JSON report");
    assert_eq!(output.status.code(), Some(0), "{report:#}");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("event: `dock_a` closed at t = 8.00 s"),
        "{stderr}"
    );
    let dock = |x: f64, y: f64, z: f64, cy: f64| {
        ((x - 5.0).powi(2) + (y - cy).powi(2) + (z - 1.0).powi(2)).sqrt() < 0.3 + 0.1
    };
    let text = std::fs::read_to_string(out.join("metrics.csv")).expect("metrics.csv");
    for a in report["agents"].as_array().expect("agents") {
        let name = a["name"].as_str().expect("name");
        assert_eq!(a["satisfied"], true, "{a:#}");
        assert_eq!(a["cycles"], 2, "{a:#}");
        assert_eq!(a["revisions"], 1, "{a:#}");
        assert!(a["min_separation_m"].as_f64() >= a["required_separation_m"].as_f64());
        let (mut in_a_after, mut in_b_after) = (0, 0);
        for row in text
            .lines()
            .skip(1)
            .map(|l| l.split(',').collect::<Vec<_>>())
        {
            if row[1] != name {
                continue;
            }
            let v: Vec<f64> = row[..5].iter().filter_map(|s| s.parse().ok()).collect();
            let (t, x, y, z) = (v[0], v[1], v[2], v[3]);
            if t > 8.0 {
                in_a_after += usize::from(dock(x, y, z, 1.2));
                in_b_after += usize::from(dock(x, y, z, 3.2));
            }
        }
        assert_eq!(in_a_after, 0, "{name} entered dock_a after it closed");
        assert!(in_b_after > 0, "{name} never used dock_b");
        let rrd = read_rrd(&out.join(format!("{name}.rrd")));
        assert!(
            rrd.recording_entities
                .contains(&format!("/agents/{name}/events")),
            "{:?}",
            rrd.recording_entities
        );
    }
}

/// A `lost` event kills the agent's process at its time, as a crash would: with
/// `--on-agent-loss continue` the other flies its task to the end and the report says whom the run
/// lost and when; with `fail` the run fails at once, saying so; by default (`reassign`) the lost
/// task is offered to the survivor, which here cannot perform its action and says so.
#[test]
fn a_lost_event_kills_the_agent_and_the_loss_policy_decides_the_rest() {
    let dir = tempfile::tempdir().expect("tempdir");
    // The thesis mission's task files, found from the scratch folder.
    let text = std::fs::read_to_string(mission("thesis_two_agents.toml"))
        .expect("mission")
        .replace("../specs/", &format!("{}/specs/", repo().display()));
    let file = dir.path().join("lost.toml");
    std::fs::write(
        &file,
        format!("{text}\n[[events]]\nat = 3.0\nkind = \"lost\"\nagent = \"uav2\"\n"),
    )
    .expect("written");
    let file = file.to_str().expect("utf-8");
    let (code, report, _) = run_to_end(
        file,
        &dir.path().join("continued"),
        &["--on-agent-loss", "continue"],
    );
    assert_eq!(code, 1, "a task was not satisfied: {report:#}");
    let failures = report["failures"].as_array().expect("failures");
    assert!(
        failures.iter().any(|f| {
            let f = f.as_str().unwrap_or_default();
            f.contains("uav2") && f.contains("killed by signal 9 at t = 3.0")
        }),
        "{failures:?}"
    );
    assert_eq!(report["agents"][0]["satisfied"], true, "{report:#}");
    assert!(report["sim_time_s"].as_f64().expect("s") > 13.0);
    let (code, report, _) = run_to_end(
        file,
        &dir.path().join("failed"),
        &["--on-agent-loss", "fail"],
    );
    assert_eq!(code, 1);
    assert!(
        report["sim_time_s"].as_f64().expect("s") < 3.5,
        "the run ends at the loss: {report:#}"
    );
    let (code, report, _) = run_to_end(file, &dir.path().join("offered"), &[]);
    assert_eq!(code, 1, "uav2's task was not satisfied: {report:#}");
    let offer = &report["take_overs"][0];
    assert_eq!(offer["task_of"], "uav2");
    assert_eq!(offer["at_s"], 3.0);
    assert_eq!(offer["by"], Value::Null);
    assert_eq!(offer["outcome"], "nobody can take it over");
    assert_eq!(
        offer["bids"],
        serde_json::json!([{"agent": "uav1", "cost": null, "cannot": "it cannot perform observe"}])
    );
    assert!(
        report["losses"][0]
            .as_str()
            .is_some_and(|l| l.contains("killed by signal 9 at t = 3.00 s")),
        "{report:#}"
    );
    assert_eq!(
        report["failures"],
        serde_json::json!([
            "uav2: task not satisfied by the executed trace (lost with uav2 at t = 3.00 s: \
             nobody can take it over)"
        ])
    );
    assert_eq!(report["agents"][0]["satisfied"], true);
}

/// `take_over_patrol`: uav3, lost at 6 s by an event, patrols c1 after c2 and must never enter a1.
/// uav1, whose own patrol needs a1, cannot take its task over and says why; uav2 bids, takes it
/// over from the automaton state uav3's trace reached and satisfies both tasks: the run is OK,
/// with the loss and the take-over in the report and on the coordinator's timeline.
#[test]
fn a_lost_agents_task_is_taken_over_by_the_survivor_that_bids_least() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("taken");
    let output = kestrel()
        .args(["run", &mission("take_over_patrol.toml"), "--out"])
        .arg(&out)
        .arg("--json")
        .stdin(Stdio::null())
        .output()
        .expect("kestrel runs");
    let report: Value = serde_json::from_slice(&output.stdout).expect("a JSON report");
    assert_eq!(output.status.code(), Some(0), "{report:#}");
    assert_eq!(report["ok"], true);
    let offer = &report["take_overs"][0];
    assert_eq!(offer["task_of"], "uav3");
    assert_eq!(offer["from"], "uav3");
    assert_eq!(offer["by"], "uav2");
    assert_eq!(offer["satisfied"], true);
    assert!(offer["letters"].as_u64().expect("letters") >= 1);
    let bids = offer["bids"].as_array().expect("bids");
    assert_eq!(bids.len(), 2, "both survivors answer: {bids:?}");
    assert_eq!(
        bids[0]["cannot"],
        "no word satisfies what remains of its own task and of this one together"
    );
    assert!(bids[1]["cost"].as_f64().is_some_and(|c| c > 0.0));
    let taker = &report["agents"][1];
    let taken = &taker["taken_over"][0];
    assert_eq!(taken["task_of"], "uav3");
    assert_eq!(taken["satisfied"], true);
    assert_eq!(taken["verdict"]["formula_holds"], true);
    assert!(taker["revisions"].as_u64().expect("revisions") >= 1);
    let lost = &report["agents"][2];
    assert_eq!(lost["exit"], "killed by signal 9");
    assert_eq!(lost["satisfied"], false, "uav3 did not satisfy it itself");
    assert_eq!(lost["task_held_by"], "uav2");
    assert_eq!(lost["task_satisfied"], true);
    for a in report["agents"].as_array().expect("agents") {
        assert!(
            a["min_separation_m"].as_f64() >= a["required_separation_m"].as_f64(),
            "{a:#}"
        );
    }
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("uav3's task, held by uav3 at t = 6.00 s: uav2 takes it over (bid "),
        "{stderr}"
    );
    let recorded = read_rrd(&out.join("coordinator.rrd"));
    assert!(recorded.recording_entities.contains("/messages/hl"));
}

/// A survivor takes over the `G F` obligation of an agent SIGKILLed mid-mission (a real process
/// death, noticed by the coordinator, not an event), paced at 10× real time.
#[test]
fn a_sigkilled_agents_patrol_is_taken_over_and_satisfied() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("killed");
    let child = kestrel()
        .args([
            "run",
            &mission("take_over_patrol.toml"),
            "--out",
            out.to_str().expect("utf-8"),
        ])
        .args(["--json", "-q", "--speed", "10", "--heartbeat-timeout", "1"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("kestrel runs");
    let processes = wait_for_processes(&out);
    // Flying: the metrics table's first block is out (a few dozen ticks in). The event would end
    // uav3 at 6 s; it is killed before, by hand.
    let started = Instant::now();
    while std::fs::metadata(out.join("metrics.csv")).map_or(0, |m| m.len()) == 0 {
        assert!(started.elapsed() < Duration::from_secs(60), "never flew");
        std::thread::sleep(Duration::from_millis(20));
    }
    let victim = processes["agents"][2]["pid"].as_u64().expect("pid");
    signal(victim, "-KILL");
    let (code, report) = report_of(child);
    assert_eq!(code, 0, "{report:#}");
    let offer = &report["take_overs"][0];
    assert_eq!(offer["by"], "uav2", "{report:#}");
    assert_eq!(offer["satisfied"], true);
    assert!(
        report["losses"][0]
            .as_str()
            .is_some_and(|l| l.starts_with(&format!(
                "agent uav3 (pid {victim}) died: killed by signal 9"
            ))),
        "{report:#}"
    );
    assert_eq!(report["agents"][2]["task_satisfied"], true);
}
