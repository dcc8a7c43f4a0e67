//! `kestrel sim`: a figure-eight flown by the geometric controller is tracked closely and recorded on
//! `sim_time` with the body pose, trail, reference and rotor speeds.

use crate::support::{read_rrd, repo, run, run_ok};

#[test]
fn a_figure_eight_is_tracked_and_recorded() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("sim.rrd");
    let mission = repo().join("missions/thesis_two_agents.toml");
    let res = run_ok(&[
        "sim",
        mission.to_str().expect("utf-8"),
        "--agent",
        "uav2",
        "--maneuver",
        "figure8",
        "--duration",
        "10",
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    let stdout = String::from_utf8_lossy(&res.stdout);
    let max_error: f64 = stdout
        .split("tracking error max ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .expect("the summary reports the tracking error");
    assert!(max_error < 0.1, "{stdout}");
    let c = read_rrd(&out);
    assert!(c.timelines.contains("sim_time"), "{:?}", c.timelines);
    for e in [
        "/agents/uav2/body",
        "/agents/uav2/trail",
        "/agents/uav2/reference",
        "/agents/uav2/reference_path",
        "/agents/uav2/rotors/1",
        "/agents/uav2/rotors/4",
        "/agents/uav2/tracking_error",
        "/world/obstacles/table",
    ] {
        assert!(c.recording_entities.contains(e), "{e} missing");
    }
    assert_eq!(c.activations, 1);
}

#[test]
fn sim_rejects_unknown_agents_and_maneuvers() {
    let mission = repo().join("missions/thesis_two_agents.toml");
    let m = mission.to_str().expect("utf-8");
    assert_eq!(run(&["sim", m, "--agent", "nobody"]).status.code(), Some(2));
    assert_eq!(
        run(&["sim", m, "--maneuver", "loop"]).status.code(),
        Some(2)
    );
    assert_eq!(run(&["sim", m, "--duration", "-1"]).status.code(), Some(2));
}
