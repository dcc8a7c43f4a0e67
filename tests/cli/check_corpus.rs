//! `kestrel check`: every shipped mission is clean, and every broken mission of the corpus yields the
//! expected diagnostic at the exact line and column.

use std::collections::BTreeMap;

use kestrel::mission;

use crate::support::{repo, run, tomls};

#[test]
fn every_shipped_mission_checks_clean() {
    let missions = tomls(&repo().join("missions"));
    assert!(missions.len() >= 5, "missions/ holds the shipped missions");
    for path in &missions {
        // Editors find the schema from the first line (`schema/mission.schema.json`).
        let text = std::fs::read_to_string(path).expect("readable");
        assert!(
            text.starts_with("#:schema ../schema/mission.schema.json\n"),
            "{} does not start with its schema line",
            path.display()
        );
        let checked = mission::check_file(path).expect("readable");
        assert!(
            checked.diagnostics.is_empty(),
            "{}: {:#?}",
            path.display(),
            checked
                .diagnostics
                .iter()
                .map(|d| d.summary())
                .collect::<Vec<_>>()
        );
        assert!(checked.mission.is_some());
    }
    let mut args = vec!["check".to_string()];
    args.extend(missions.iter().map(|p| p.display().to_string()));
    let out = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `tests/data/invalid/expected.txt`: `file code line:column`, one line per broken mission.
fn expectations() -> BTreeMap<String, (String, usize, usize)> {
    let text = std::fs::read_to_string(repo().join("tests/data/invalid/expected.txt"))
        .expect("expected.txt");
    text.lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| {
            let parts: Vec<&str> = l.split_whitespace().collect();
            let (line, col) = parts[2].split_once(':').expect("line:col");
            (
                parts[0].to_string(),
                (
                    parts[1].to_string(),
                    line.parse().expect("line"),
                    col.parse().expect("col"),
                ),
            )
        })
        .collect()
}

#[test]
fn every_broken_mission_reports_the_expected_error_at_its_exact_place() {
    let expected = expectations();
    let files = tomls(&repo().join("tests/data/invalid"));
    assert!(
        files.len() >= 25,
        "the corpus holds at least 25 broken missions"
    );
    for path in &files {
        let name = path
            .file_name()
            .expect("name")
            .to_string_lossy()
            .into_owned();
        let (code, line, col) = expected
            .get(&name)
            .unwrap_or_else(|| panic!("{name} has no line in expected.txt"));
        let checked = mission::check_file(path).expect("readable");
        assert!(checked.mission.is_none(), "{name} must be invalid");
        let errors: Vec<_> = checked
            .diagnostics
            .iter()
            .filter(|d| d.is_error())
            .collect();
        let first = errors.first().unwrap_or_else(|| panic!("{name}: no error"));
        assert_eq!(
            (first.kind.code(), first.line_col()),
            (code.as_str(), (*line, *col)),
            "{name}: got {}",
            first.summary()
        );
    }
    assert_eq!(
        expected.len(),
        files.len(),
        "expected.txt names exactly the corpus files"
    );
}

#[test]
fn the_cli_prints_file_line_column_caret_and_hint_and_exits_1() {
    let path = repo().join("tests/data/invalid/task_unknown_proposition.toml");
    let out = run(&["check", path.to_str().expect("utf-8 path")]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("task_unknown_proposition.toml:39:22]"),
        "{stderr}"
    );
    assert!(stderr.contains("mission::unknown_proposition"), "{stderr}");
    assert!(stderr.contains("did you mean `pick`?"), "{stderr}");
    assert!(
        stderr.contains("task = 'F goal & G F pikc'"),
        "the source line is shown: {stderr}"
    );
    assert!(
        stderr.contains('┬') || stderr.contains('^'),
        "a caret marks the span: {stderr}"
    );
}

#[test]
fn several_problems_are_reported_at_once() {
    let text = std::fs::read_to_string(repo().join("tests/data/invalid/duplicate_agent.toml"))
        .expect("read");
    let text = text
        .replace("start = [3.0, 1.0, 0.5]", "start = [30.0, 1.0, 0.5]")
        .replace("regions = [\"goal\"]", "regions = [\"nowhere\"]");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("many.toml");
    std::fs::write(&path, text).expect("write");
    let checked = mission::check_file(&path).expect("readable");
    let kinds: Vec<&str> = checked.diagnostics.iter().map(|d| d.kind.code()).collect();
    for expected in [
        "mission::duplicate_name",
        "mission::start_outside_bounds",
        "mission::unknown_region",
    ] {
        assert!(
            kinds.contains(&expected),
            "{expected} missing from {kinds:?}"
        );
    }
}

#[test]
fn unknown_keys_do_not_hide_the_other_problems() {
    let text =
        std::fs::read_to_string(repo().join("tests/data/invalid/task_unknown_proposition.toml"))
            .expect("read");
    // A misspelled key in an agent, a whole misspelled table, a key of an inline table.
    let text = text
        .replace("safety_radius = 0.1", "saftey_radius = 0.12")
        .replace(
            "actions = [{ name = \"pick\", regions",
            "actions = [{ name = \"pick\", duraton = 2.0, regions",
        )
        + "\n[planner.bitrtt]\nrange = 0.5\n";
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("typos.toml");
    std::fs::write(&path, &text).expect("write");
    let checked = mission::check_file(&path).expect("readable");
    let found: Vec<(&str, (usize, usize))> = checked
        .diagnostics
        .iter()
        .map(|d| (d.kind.code(), d.line_col()))
        .collect();
    let line = |needle: &str| {
        1 + text[..text.find(needle).expect("in the text")]
            .matches('\n')
            .count()
    };
    assert_eq!(found.len(), 4, "{found:?}");
    for expected in [
        ("mission::unknown_field", (line("saftey"), 1)),
        ("mission::unknown_field", (line("duraton"), 29)),
        ("mission::unknown_field", (line("bitrtt"), 10)),
        ("mission::unknown_proposition", (39, 22)),
    ] {
        assert!(
            found.contains(&expected),
            "{expected:?} missing from {found:?}"
        );
    }
    let out = run(&["check", path.to_str().expect("utf-8 path")]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    for hint in [
        "did you mean `safety_radius`?",
        "did you mean `duration`?",
        "did you mean `bitrrt`?",
        "did you mean `pick`?",
    ] {
        assert!(stderr.contains(hint), "{hint} missing from {stderr}");
    }
}

/// A hand-written world whose cylinders are given as `center = [x, y]` and `z = [z0, z1]`, with bad
/// values in regions, agents, an inline action and the planner: every one is reported in one run,
/// with the checks the rest still allows, and nothing that only follows from a bad value.
#[test]
fn every_value_of_the_wrong_type_is_reported_at_once() {
    let path = repo().join("tests/data/invalid/many_broken_items.toml");
    let text = std::fs::read_to_string(&path).expect("read");
    let checked = mission::check_file(&path).expect("readable");
    assert!(checked.mission.is_none());
    let found: Vec<(&str, usize, &str)> = checked
        .diagnostics
        .iter()
        .map(|d| (d.kind.code(), d.line_col().0, &text[d.span.clone()]))
        .collect();
    // (code, line, the text under the caret)
    let expected: Vec<(&str, usize, &str)> = vec![
        ("mission::missing_field", 14, "\"cylinder\""),
        ("mission::invalid_type", 15, "[3.0, 3.0]"),
        ("mission::unknown_field", 16, "z"),
        ("mission::missing_field", 21, "\"cylinder\""),
        ("mission::invalid_type", 22, "[6.0, 3.0]"),
        ("mission::unknown_field", 23, "z"),
        ("mission::invalid_type", 30, "\"wide\""),
        ("mission::invalid_type", 43, "\"top\""),
        ("mission::invalid_type", 47, "[1.0, 1.0]"),
        ("mission::unknown_proposition", 55, "nowhere"),
        ("mission::invalid_type", 56, "\"big\""),
        ("mission::invalid_type", 57, "\"long\""),
        ("mission::invalid_value", 57, "0.0"),
        ("mission::invalid_type", 62, "7"),
        ("mission::invalid_value", 66, "-3"),
        ("mission::invalid_type", 67, "\"two\""),
    ];
    assert_eq!(found, expected);
    let messages: Vec<String> = checked
        .diagnostics
        .iter()
        .map(|d| d.message.clone())
        .collect();
    assert!(messages[0].contains("needs `height`"), "{messages:?}");
    assert!(messages[6].ends_with("expected a number"), "{messages:?}");
    assert!(
        messages[14].ends_with("expected a whole number, 0 or more"),
        "{messages:?}"
    );
    // Follow-ons of the blanked values are not reported: the `center`s and the `radius`, the `max`
    // of region `goal` and the region itself in a2's task, the dropped action's `duration`.
    for follow_on in [
        "needs `center`",
        "needs `radius`",
        "needs `max`",
        "`goal`",
        "missing field",
    ] {
        assert!(
            !messages.iter().any(|m| m.contains(follow_on)),
            "{follow_on} reported: {messages:?}"
        );
    }
}

/// Recovery never loses a problem the file had without it: each bad value, alone in a valid
/// mission, is reported at the same place as in the file of many.
#[test]
fn each_bad_value_alone_is_reported_where_the_many_report_it() {
    let shipped =
        std::fs::read_to_string(repo().join("tests/data/invalid/task_unknown_proposition.toml"))
            .expect("read");
    let valid = shipped.replace("pikc", "pick");
    assert!(mission::Mission::from_text("ok", &valid, std::path::Path::new(".")).is_ok());
    let cases = [
        (
            "start = [1.0, 1.0, 0.5]",
            "start = [1.0, 1.0]",
            "[1.0, 1.0]",
        ),
        ("safety_radius = 0.1", "safety_radius = \"big\"", "\"big\""),
        ("vehicle = \"crazyflie\"", "vehicle = 7", "7"),
        ("duration = 1.0", "duration = \"long\"", "\"long\""),
        ("resolution = 0.2", "resolution = \"fine\"", "\"fine\""),
    ];
    let mut all = valid.clone();
    for (good, bad, _) in cases {
        assert!(all.contains(good), "{good}");
        all = all.replacen(good, bad, 1);
    }
    let at = |text: &str| -> Vec<(String, String)> {
        let checked =
            mission::Mission::from_text("m", text, std::path::Path::new(".")).expect_err("invalid");
        checked
            .iter()
            .filter(|d| d.kind.code() == "mission::invalid_type")
            .map(|d| {
                (
                    text[d.span.clone()].to_string(),
                    format!("{:?}", d.line_col()),
                )
            })
            .collect()
    };
    let together = at(&all);
    assert_eq!(together.len(), cases.len(), "{together:?}");
    for (good, bad, caret) in cases {
        let alone = at(&valid.replacen(good, bad, 1));
        assert_eq!(alone.len(), 1, "{bad}: {alone:?}");
        assert_eq!(alone[0].0, caret);
        assert!(
            together.contains(&alone[0]),
            "{bad}: {alone:?} not in {together:?}"
        );
    }
}

#[test]
fn usage_and_io_errors_exit_2() {
    assert_eq!(
        run(&["check", "/no/such/mission.toml"]).status.code(),
        Some(2)
    );
    assert_eq!(run(&["check"]).status.code(), Some(2));
    assert_eq!(run(&["frobnicate"]).status.code(), Some(2));
    let dir = tempfile::tempdir().expect("tempdir");
    assert_eq!(
        run(&["check", dir.path().to_str().expect("utf-8")])
            .status
            .code(),
        Some(2)
    );
}

#[test]
fn the_mission_format_example_is_a_valid_mission() {
    let readme =
        std::fs::read_to_string(repo().join("docs/mission-format.md")).expect("mission format");
    let start = readme.find("```toml\n").expect("a toml block") + "```toml\n".len();
    let text = &readme[start..start + readme[start..].find("```").expect("closed block")];
    let source = mission::SourceFile::new("docs/mission-format.md", text);
    let checked =
        mission::check_source(&source, "example", &repo(), &mut |p| mission::read_text(p));
    assert!(
        checked.diagnostics.is_empty(),
        "{:?}",
        checked
            .diagnostics
            .iter()
            .map(|d| d.summary())
            .collect::<Vec<_>>()
    );
    let m = checked.mission.expect("valid");
    assert_eq!(m.agents.len(), 3);
    assert_eq!(
        m.events,
        vec![mission::MissionEvent {
            at_s: 40.0,
            change: mission::WorldChange::Close {
                region: m
                    .world
                    .regions
                    .iter()
                    .position(|r| r.name == "r4")
                    .expect("r4"),
            },
        }]
    );
    assert_eq!(m.agents[1].vehicle.mass, 0.5);
    let scout = m.agents[2].bug2().expect("an MF-BUG2 scout");
    assert_eq!(scout.goals.len(), 2);
    assert_eq!(m.agents[2].task.text, "F leak");
    assert_eq!(m.world.building.passages[0].floors, vec![0, 1]);
    assert_eq!(
        m.planner,
        mission::PlannerSettings::default(),
        "the mission format shows the defaults"
    );
}

#[test]
fn ltl_cli_prints_one_hoa_automaton_that_reads_back() {
    let out = run(&["ltl", "F r4 & G F grasp & F r0", "--hoa"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).expect("utf-8");
    assert!(text.starts_with("HOA: v1\n") && text.ends_with("--END--\n"));
    assert_eq!(text.matches("HOA: v1").count(), 1);
    let a = kestrel::ltl::hoa::read(&text).expect("reads back");
    assert_eq!(a.atoms, ["r4", "grasp", "r0"]);
    let stats = run(&["ltl", "G F a & G F b", "--stats", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&stats.stdout).expect("json");
    assert_eq!(v["states"], 3);
    assert_eq!(run(&["ltl", "F (a &"]).status.code(), Some(1));
}
