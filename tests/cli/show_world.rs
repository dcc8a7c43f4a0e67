//! `kestrel show`: a deterministic world recording with the expected entities and a blueprint.

use std::collections::BTreeSet;

use crate::support::{before_footer, read_rrd as read, repo, run, run_ok};

#[test]
fn show_writes_the_world_deterministically_with_a_blueprint() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mission = repo().join("missions/thesis_two_agents.toml");
    let a = dir.path().join("a.rrd");
    let b = dir.path().join("b.rrd");
    for out in [&a, &b] {
        run_ok(&[
            "show",
            mission.to_str().expect("utf-8"),
            "-o",
            out.to_str().expect("utf-8"),
        ]);
    }
    let (bytes_a, bytes_b) = (std::fs::read(&a).expect("a"), std::fs::read(&b).expect("b"));
    assert!(
        before_footer(&bytes_a) == before_footer(&bytes_b),
        "the same mission gives the same header and data frames"
    );

    let c = read(&a);
    assert_eq!(c.app_ids, BTreeSet::from(["kestrel".to_string()]));
    assert!(
        !c.timelines.contains("log_time") && !c.timelines.contains("log_tick"),
        "{:?}",
        c.timelines
    );
    for entity in [
        "/world/bounds",
        "/world/obstacles/table",
        "/world/obstacles/pillar",
        "/world/obstacles/lamp",
        "/world/regions/r0",
        "/world/regions/r4",
        "/agents/uav1/body",
        "/agents/uav1/body/marker",
        "/agents/uav2/body",
        "/mission",
    ] {
        assert!(
            c.recording_entities.contains(entity),
            "{entity} missing from {:?}",
            c.recording_entities
        );
    }
    assert!(
        c.blueprint_entities.contains("/viewport"),
        "{:?}",
        c.blueprint_entities
    );
    assert!(
        c.blueprint_entities.iter().any(|e| e.starts_with("/view/")),
        "a view is laid out"
    );
    assert_eq!(c.activations, 1, "the blueprint is activated");
}

#[test]
fn show_refuses_an_invalid_mission() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("x.rrd");
    let broken = repo().join("tests/data/invalid/duplicate_region.toml");
    let res = run(&[
        "show",
        broken.to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(res.status.code(), Some(1));
    assert!(!out.exists(), "no recording for an invalid mission");
}
