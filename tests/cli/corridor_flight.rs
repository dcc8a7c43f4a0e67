//! Corridors flown by the camera alone (thesis ch. 5): `kestrel sim --corridor` from the study's
//! worst start converges to the axis without touching a wall and records the camera image, the
//! features and the commands; a corridor the mission does not have is a usage error.

use crate::run_mission::{assert_released, mission, run_to_end};
use crate::support::{read_rrd, repo, run, run_ok};

#[test]
fn an_l_turn_is_flown_by_the_camera_from_the_worst_start_and_recorded() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("l.rrd");
    let mission = repo().join("missions/corridor_l_turn.toml");
    let res = run_ok(&[
        "sim",
        mission.to_str().expect("utf-8"),
        "--corridor",
        "east_leg",
        "--offset",
        "-0.4",
        "--heading",
        "-30",
        "--duration",
        "120",
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(stdout.contains("east_leg → north_leg"), "{stdout}");
    assert!(stdout.contains("reached the exit"), "{stdout}");
    assert!(
        !stdout.contains("never") && !stdout.contains("WALL"),
        "{stdout}"
    );
    let exit = stdout
        .split("at the exit")
        .nth(1)
        .expect("the state at the exit");
    let at_exit = |key: &str| -> f64 {
        exit.split(key)
            .nth(1)
            .and_then(|s| s.trim_start().split([' ', '°', ';']).next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("{key} in {stdout}"))
    };
    assert!(at_exit("|y|") < 0.02, "{stdout}");
    assert!(at_exit("|ψ|") < 1.0, "{stdout}");
    let c = read_rrd(&out);
    for e in [
        "/agents/scout/camera/image/edge_pixels",
        "/agents/scout/camera/image/guidelines/floor",
        "/agents/scout/camera/image/features",
        "/agents/scout/servo/features/x_v",
        "/agents/scout/servo/features/x_m",
        "/agents/scout/servo/controls/yaw_rate",
        "/agents/scout/servo/controls/lateral",
        "/agents/scout/servo/truth/lateral",
        "/agents/scout/trail",
        "/world/obstacles/east_wall",
    ] {
        assert!(c.recording_entities.contains(e), "{e} missing");
    }
}

#[test]
fn generated_corridor_walls_are_obstacles_and_unknown_corridors_are_refused() {
    let mission = repo().join("missions/corridor_straight.toml");
    let m = mission.to_str().expect("utf-8");
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("s.rrd");
    run_ok(&["show", m, "-o", out.to_str().expect("utf-8")]);
    let c = read_rrd(&out);
    for e in [
        "/world/obstacles/hall_wall_left",
        "/world/obstacles/hall_wall_right",
    ] {
        assert!(c.recording_entities.contains(e), "{e} missing");
    }
    let res = run(&["sim", m, "--corridor", "attic"]);
    assert_eq!(res.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&res.stderr).contains("hall"));
    assert_eq!(
        run(&["sim", m, "--corridor", "hall", "--offset", "1.5"])
            .status
            .code(),
        Some(2)
    );
}

#[test]
fn the_default_time_limit_fits_the_corridor_and_a_short_one_is_said_in_words() {
    let mission = repo().join("missions/corridor_straight.toml");
    let m = mission.to_str().expect("utf-8");
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("hall.rrd");
    let o = out.to_str().expect("utf-8");
    // The README's command, as written: the 20 m hall from +0.4 m, +30°.
    let args = [
        "sim",
        m,
        "--corridor",
        "hall",
        "--offset",
        "0.4",
        "--heading",
        "30",
    ];
    let res = run_ok(&[&args[..], &["-o", o]].concat());
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(stdout.contains("reached the exit"), "{stdout}");
    let res = run(&[&args[..], &["--duration", "5", "-o", o]].concat());
    assert_eq!(res.status.code(), Some(1));
    let (stdout, stderr) = (
        String::from_utf8_lossy(&res.stdout),
        String::from_utf8_lossy(&res.stderr),
    );
    assert!(stdout.contains("did NOT reach the exit"), "{stdout}");
    assert!(stdout.contains("where it stopped"), "{stdout}");
    assert!(
        !stdout.contains("NaN") && !stdout.contains(" 0 of 0 "),
        "{stdout}"
    );
    let said = stderr
        .split("time limit 5 s reached ")
        .nth(1)
        .unwrap_or_else(|| panic!("no time-limit message: {stderr}"));
    let short: f64 = said
        .split(' ')
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{stderr}"));
    // Five seconds from rest at 0.8 m/s cover under 4 m of the 20 m hall.
    assert!((16.0..20.0).contains(&short), "{stderr}");
    assert!(
        said.contains("of `hall`; pass a longer --duration"),
        "{stderr}"
    );
}

#[test]
fn kestrel_run_flies_the_corridor_stretches_of_the_plan_by_the_camera() {
    // The plan of `F east` goes through the corridor there and back home: both stretches are
    // flown by the camera alone (the straight one), and both legs of the L-turn each way; two
    // agents swapping rooms through the one corridor take turns, each flying it by the camera.
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, stretches) in [
        ("corridor_straight.toml", 2),
        ("corridor_l_turn.toml", 4),
        ("contention_corridor_swap.toml", 2),
    ] {
        let out = dir.path().join(name);
        let (code, report, _) = run_to_end(&mission(name), &out, &[]);
        assert_eq!(code, 0, "{name}: {report:#}");
        for a in report["agents"].as_array().expect("agents") {
            let agent = a["name"].as_str().expect("name");
            assert_eq!(a["satisfied"], true, "{name}: {a:#}");
            assert_eq!(
                a["warnings"].as_array().map(Vec::len),
                Some(0),
                "{name}: {a:#}"
            );
            assert_eq!(a["camera_legs"], stretches, "{name}: {a:#}");
            // Each 10 m leg takes over 10 s at the cruise speed of 0.8 m/s.
            let camera_s = a["camera_s"].as_f64().expect("camera_s");
            assert!(camera_s > 10.0 * stretches as f64, "{name}: {camera_s}");
            // The camera flies where the others were told the agent would be.
            let strayed = a["camera_max_deviation_m"].as_f64().expect("deviation");
            assert!(strayed < 0.1, "{name}: {a:#}");
            let clearance = a["min_clearance_m"].as_f64().expect("clearance");
            assert!(
                clearance >= a["safety_radius_m"].as_f64().expect("radius"),
                "{name}: {a:#}"
            );
            if let Some(separation) = a["min_separation_m"].as_f64() {
                let needed = a["required_separation_m"].as_f64().expect("required");
                assert!(separation >= needed, "{name}: {a:#}");
            }
            let c = read_rrd(&out.join(format!("{agent}.rrd")));
            for e in [
                "camera/image/edge_pixels",
                "camera/image/features",
                "camera/log",
                "servo/features/x_v",
                "servo/truth/lateral",
            ] {
                let e = format!("/agents/{agent}/{e}");
                assert!(c.recording_entities.contains(&e), "{name}: {e} missing");
            }
        }
        assert_released(&report);
    }
}
