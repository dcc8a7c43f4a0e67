//! Agents that contend for the same space: the shipped contention missions end to end, and seeded
//! random missions in the style users write, and crowded ones. Safety (separation, clearance) and liveness (every task
//! satisfied, no cycle of waits) must both hold.

use kestrel::bench::coordination::{self, GeneratedMission};
use serde_json::Value;

use crate::run_mission::{assert_released, mission, run_to_end};
use crate::support::read_rrd;

/// Asserts that every agent of `report` satisfied its task at its separation and clearance, with
/// no failure; returns the agents.
fn assert_live_and_safe(name: &str, code: i32, report: &Value) -> Vec<Value> {
    assert_eq!(code, 0, "{name}: {report:#}");
    assert_eq!(report["ok"], true, "{name}: {report:#}");
    assert_eq!(
        report["failures"].as_array().map(Vec::len),
        Some(0),
        "{name}"
    );
    let agents = report["agents"].as_array().expect("agents").clone();
    for a in &agents {
        let agent = a["name"].as_str().expect("name");
        assert_eq!(a["satisfied"], true, "{name}/{agent}: {a:#}");
        let separation = a["min_separation_m"].as_f64().expect("separation");
        let required = a["required_separation_m"].as_f64().expect("required");
        assert!(
            separation >= required,
            "{name}/{agent}: {separation} < {required}"
        );
        // JSON has no infinity: a world without obstacles reports its clearance as null.
        let clearance = a["min_clearance_m"].as_f64().unwrap_or(f64::INFINITY);
        let radius = a["safety_radius_m"].as_f64().expect("radius");
        assert!(
            clearance >= radius,
            "{name}/{agent}: clearance {clearance} < {radius}"
        );
    }
    agents
}

fn count(agents: &[Value], key: &str) -> u64 {
    agents.iter().map(|a| a[key].as_u64().expect(key)).sum()
}

#[test]
fn contention_missions_end_with_every_task_satisfied_by_yielding_and_waiting() {
    // (mission, agents, whether someone must move aside): without yielding, the swap, the corridor
    // and the ring end in a cycle of waits ("blocked by"). The shared dock has its own test.
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, n, must_yield) in [
        ("contention_swap_gap.toml", 2, true),
        ("contention_home_in_corridor.toml", 2, true),
        ("contention_ring.toml", 3, true),
        ("contention_same_action_region.toml", 2, false),
    ] {
        let out = dir.path().join(name);
        let (code, report, _) = run_to_end(&mission(name), &out, &[]);
        let agents = assert_live_and_safe(name, code, &report);
        assert_eq!(agents.len(), n, "{name}");
        if must_yield {
            assert!(
                count(&agents, "yields") >= 1,
                "{name}: nobody yielded: {report:#}"
            );
        }
        // The time lost to the others is reported, and is there whenever someone waited.
        for a in &agents {
            let lost = a["lost_s"].as_f64().expect("lost_s");
            assert!(lost >= 0.0);
            if a["waits"].as_u64() > Some(0) {
                assert!(lost > 0.0, "{name}: {a:#}");
            }
        }
        assert_released(&report);
    }
}

#[test]
fn without_intents_the_coordinator_breaks_each_cycle_of_waits_and_shows_it() {
    // Yielding to intents off: the swap and the ring form cycles of waits at once, and only the
    // coordinator's backstop — the lowest-priority agent of the cycle moves aside — resolves them.
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, cycle) in [
        ("contention_swap_gap.toml", "uav1 → uav2 → uav1"),
        ("contention_ring.toml", "uav1 → uav2 → uav3 → uav1"),
    ] {
        let out = dir.path().join(name);
        let (code, report, _) = run_to_end(&mission(name), &out, &["--no-intent-yielding"]);
        let agents = assert_live_and_safe(name, code, &report);
        let deadlocks: Vec<&str> = report["deadlocks"]
            .as_array()
            .expect("deadlocks")
            .iter()
            .filter_map(Value::as_str)
            .collect();
        assert!(
            deadlocks.iter().any(|d| d.contains(cycle)),
            "{name}: {deadlocks:?}"
        );
        let last = agents.last().expect("agents");
        assert!(last["yields"].as_u64() >= Some(1), "{name}: {last:#}");
        // The break is on the coordinator's timeline for a user to see.
        let recorded = read_rrd(&out.join("coordinator.rrd"));
        assert!(
            recorded
                .recording_entities
                .iter()
                .any(|e| e.contains("messages/coordination")),
            "{name}: {:?}",
            recorded.recording_entities
        );
        assert_released(&report);
    }
}

#[test]
fn the_shared_dock_is_visited_in_turns_by_all_four_agents() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("dock");
    let name = "contention_shared_dock.toml";
    let (code, report, _) = run_to_end(&mission(name), &out, &[]);
    let agents = assert_live_and_safe(name, code, &report);
    for a in &agents {
        assert_eq!(a["cycles"], 2, "{a:#}");
    }
    // They could not all be there at once: some waited their turn.
    assert!(count(&agents, "waits") >= 1, "{report:#}");
}

#[test]
fn fleets_of_8_and_16_agents_patrol_the_pillared_hall_to_the_end() {
    // Before yielding, 16 agents in this hall ended with no task satisfied: a ring of "blocked by".
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, n) in [("fleet_hall_8.toml", 8), ("fleet_hall_16.toml", 16)] {
        let out = dir.path().join(name);
        // With the default settings: sixteen processes starting and planning at once on two
        // cores, beside the other tests, must not look like dead agents.
        let (code, report, _) = run_to_end(&mission(name), &out, &[]);
        let agents = assert_live_and_safe(name, code, &report);
        assert_eq!(agents.len(), n);
        for a in &agents {
            assert_eq!(a["cycles"], 1, "{name}: {a:#}");
        }
        assert_released(&report);
    }
}

#[test]
fn a_hall_of_32_agents_with_drawn_patrols_flies_every_task_with_the_default_settings() {
    // Patrol tasks drawn (regions shared unevenly, five to eight agents per region), agents 0.58 m
    // apart in one row: before goals were settled again in their regions and agents planned around
    // each other in space and time, halls like this one ended 21/32 ("blocked by" chains).
    let dir = tempfile::tempdir().expect("tempdir");
    let hall = coordination::fleet_hall_drawn(32, 1);
    let file = dir.path().join(format!("{}.toml", hall.name));
    std::fs::write(&file, &hall.text).expect("write the mission");
    let out = dir.path().join("run");
    let (code, report, _) = run_to_end(file.to_str().expect("utf-8"), &out, &[]);
    let agents = assert_live_and_safe(&hall.name, code, &report);
    assert_eq!(agents.len(), 32);
    for a in &agents {
        assert_eq!(a["cycles"], 1, "{a:#}");
    }
    assert_released(&report);
    // The same run for 32 Crazyflies: several need more pieces than one upload holds.
    crate::export::assert_exports_to_crazyswarm2(&file, &out, &report);
}

#[test]
fn thirty_two_agents_in_the_rooms_of_the_movingai_benchmark_all_reach_their_goals() {
    // room-32-32-4 (rooms joined by one-cell doors), scenario random-101: 30/32 before agents
    // planned around each other in space and time (a13 and a27 each waiting for the other until
    // both failed).
    let dir = tempfile::tempdir().expect("tempdir");
    let file = movingai_mission(
        dir.path(),
        "room-32-32-4.map",
        "room-32-32-4-random-101.scen",
        32,
    );
    let out = dir.path().join("run");
    let (code, report, _) = run_to_end(&file, &out, &[]);
    let agents = assert_live_and_safe("room-32-32-4-32", code, &report);
    assert_eq!(agents.len(), 32);
    assert_released(&report);
}

/// Flies a generated mission end to end: no cycle of waits, every task satisfied, separation and
/// clearance kept.
fn fly_generated(dir: &std::path::Path, generated: &GeneratedMission) {
    let file = dir.join(format!("{}.toml", generated.name));
    std::fs::write(&file, &generated.text).expect("write the mission");
    let out = dir.join(&generated.name);
    let (code, report, _) = run_to_end(file.to_str().expect("utf-8"), &out, &[]);
    let failures: Vec<&str> = report["failures"]
        .as_array()
        .expect("failures")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert!(
        !failures.iter().any(|f| f.contains("blocked by")),
        "{} deadlocked: {failures:?}\n{}",
        generated.name,
        generated.text
    );
    assert_live_and_safe(&generated.name, code, &report);
}

#[test]
fn random_missions_never_deadlock_nor_lose_separation() {
    let dir = tempfile::tempdir().expect("tempdir");
    for seed in 0..30 {
        fly_generated(dir.path(), &coordination::random_mission(seed));
    }
}

/// Agents at home in regions the others need, small regions, long actions: the baseline before
/// yielding (b8a511b) deadlocked on 6 of these 15 (seeds 0, 3, 4, 6, 8, 10).
#[test]
fn crowded_missions_never_deadlock_nor_lose_separation() {
    let dir = tempfile::tempdir().expect("tempdir");
    for seed in 0..15 {
        fly_generated(dir.path(), &coordination::crowded_mission(seed));
    }
}

/// The MovingAI benchmark instance `map` with the first `agents` agents of `scen`, as a mission
/// file in `dir` (the conversion `kestrel bench coordination --movingai` flies).
fn movingai_mission(dir: &std::path::Path, map: &str, scen: &str, agents: usize) -> String {
    let data = crate::support::repo().join("tests/data/movingai");
    let read = |f: &str| std::fs::read_to_string(data.join(f)).expect("benchmark data");
    let grid = kestrel::movingai::GridMap::parse(&read(map)).expect("a map");
    let scenario = kestrel::movingai::parse_scenario(&read(scen)).expect("a scenario");
    let stem = map.trim_end_matches(".map");
    let (name, text) =
        kestrel::movingai::mission(stem, &grid, &scenario, agents).expect("a mission");
    let file = dir.join(format!("{name}.toml"));
    std::fs::write(&file, text).expect("write the mission");
    file.to_str().expect("utf-8").to_string()
}

#[test]
fn thirty_two_agents_of_the_movingai_benchmark_reach_their_goals_with_the_default_settings() {
    // random-32-32-10, scenario "random 1": 32 processes starting, planning and flying at once
    // on two cores (beside the other tests) with no flag — no healthy agent declared dead, every
    // goal reached, every agent staying there, separation and clearance kept.
    let dir = tempfile::tempdir().expect("tempdir");
    let file = movingai_mission(
        dir.path(),
        "random-32-32-10.map",
        "random-32-32-10-random-1.scen",
        32,
    );
    let out = dir.path().join("run");
    let (code, report, _) = run_to_end(&file, &out, &[]);
    let agents = assert_live_and_safe("random-32-32-10-32", code, &report);
    assert_eq!(agents.len(), 32);
    assert!(
        report["first_tick_s"].as_f64().is_some_and(|t| t > 0.0),
        "the time to the first tick is reported: {report:#}"
    );
    for a in &agents {
        assert!(a["goals_reached"].as_u64() >= Some(1), "{a:#}");
        assert!(a["done_s"].as_f64().is_some_and(|t| t > 0.0), "{a:#}");
    }
    assert_released(&report);
}
