//! MF-BUG2 through multi-floor buildings (thesis ch. 4): `kestrel sim` finds the cue of each shipped
//! building — on the top floor from the ground floor, and on the ground floor from the top — and
//! records the search; `kestrel run` flies two MF-BUG2 scouts and a map-based courier in one
//! building, each in its own process, apart and to the end, with the same report every time; the
//! noise study keeps its success at σ = 2 cm.

use crate::run_mission::{assert_released, mission, run_to_end};
use crate::support::{read_rrd, repo, run_ok};

/// The number after `key` in `text` (up to the next space, comma or semicolon).
fn number_after(text: &str, key: &str) -> f64 {
    text.split(key)
        .nth(1)
        .and_then(|s| s.trim_start().split([' ', ',', ';']).next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{key} in {text}"))
}

#[test]
fn each_shipped_building_is_searched_to_its_cue_and_recorded() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, floors) in [("building_offices", 3), ("building_labs", 3)] {
        let out = dir.path().join(format!("{name}.rrd"));
        let mission = repo().join(format!("missions/{name}.toml"));
        let res = run_ok(&[
            "sim",
            mission.to_str().expect("utf-8"),
            "-o",
            out.to_str().expect("utf-8"),
        ]);
        let stdout = String::from_utf8_lossy(&res.stdout);
        assert!(stdout.contains("cue_found (success)"), "{name}: {stdout}");
        assert!(!stdout.contains("CONTACT"), "{name}: {stdout}");
        assert_eq!(
            number_after(&stdout, "floors visited") as usize,
            floors,
            "{name}: {stdout}"
        );
        assert!(number_after(&stdout, "min clearance") > 0.3, "{stdout}");
        // A search, not a walk: longer than the straight line from start to cue, yet bounded.
        let path = number_after(&stdout, "path");
        assert!(path > 25.0 && path < 150.0, "{name}: {stdout}");
        let c = read_rrd(&out);
        for e in [
            "bug2/scan",
            "bug2/mline",
            "bug2/hits",
            "bug2/leaves",
            "bug2/mode",
            "bug2/log",
            "bug2/route",
            "bug2/passage_graph/vertical",
            "bug2/passage_graph/nodes",
            "bug2/cue_detections",
            "trail",
        ] {
            let e = format!("/agents/scout/{e}");
            assert!(c.recording_entities.contains(&e), "{name}: {e} missing");
        }
        assert!(
            c.recording_entities
                .iter()
                .any(|e| e.starts_with("/world/obstacles/first_slab_")),
            "{name}: the slabs are obstacles"
        );
    }
}

#[test]
fn two_scouts_and_a_courier_share_one_building() {
    // The courier's task crosses the ground floor's corridor, which both scouts pass through: one
    // searching up from the ground floor, one down from the top.
    let dir = tempfile::tempdir().expect("tempdir");
    let mut reports = Vec::new();
    for run in ["a", "b"] {
        let out = dir.path().join(run);
        let (code, report, _) = run_to_end(&mission("building_team.toml"), &out, &[]);
        assert_eq!(code, 0, "{report:#}");
        assert_eq!(report["ok"], true, "{report:#}");
        let agents = report["agents"].as_array().expect("agents");
        assert_eq!(agents.len(), 3);
        for a in agents {
            let name = a["name"].as_str().expect("name");
            assert_eq!(a["satisfied"], true, "{a:#}");
            let clearance = a["min_clearance_m"].as_f64().expect("clearance");
            assert!(
                clearance >= a["safety_radius_m"].as_f64().expect("radius"),
                "{a:#}"
            );
            let separation = a["min_separation_m"].as_f64().expect("separation");
            let needed = a["required_separation_m"].as_f64().expect("required");
            assert!(separation >= needed, "{a:#}");
            if name.starts_with("scout") {
                assert_eq!(a["hl_planning_s"], 0.0, "MF-BUG2 plans nothing: {a:#}");
                let c = read_rrd(&out.join(format!("{name}.rrd")));
                for e in ["bug2/scan", "bug2/mode", "bug2/log"] {
                    let e = format!("/agents/{name}/{e}");
                    assert!(c.recording_entities.contains(&e), "{e} missing");
                }
            }
        }
        assert_eq!(agents[0]["task"], "F leak");
        assert_eq!(agents[1]["task"], "F beacon");
        assert_released(&report);
        reports.push(report);
    }
    // Deterministic: the same mission and seed fly the same.
    for (a, b) in reports[0]["agents"]
        .as_array()
        .expect("agents")
        .iter()
        .zip(reports[1]["agents"].as_array().expect("agents"))
    {
        for key in ["distance_m", "min_separation_m", "min_clearance_m"] {
            assert_eq!(a[key], b[key], "{key} of {}", a["name"]);
        }
    }
    assert_eq!(reports[0]["sim_time_s"], reports[1]["sim_time_s"]);
}

#[test]
fn the_noise_study_keeps_its_success_at_two_centimetres() {
    let res = run_ok(&[
        "bench",
        "bug2",
        "--json",
        "--runs",
        "12",
        "--sigmas",
        "0.02",
        "--dropouts",
        "0,0.05",
    ]);
    let report: serde_json::Value = serde_json::from_slice(&res.stdout).expect("JSON");
    let cells = report["cells"].as_array().expect("cells");
    assert_eq!(cells.len(), 2);
    for c in cells {
        assert_eq!(c["runs"], 12, "{c:#}");
        assert!(c["successes"].as_u64().expect("successes") >= 11, "{c:#}");
        assert_eq!(c["collisions"], 0, "{c:#}");
        let ratio = c["path_ratio_median"].as_f64().expect("ratio");
        assert!((1.0..2.0).contains(&ratio), "{c:#}");
    }
    assert!(report["memory_bytes"].as_u64().expect("memory") <= 128);
}
