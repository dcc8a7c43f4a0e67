//! Writing missions: `kestrel new` templates that check and fly as written, shell completions that
//! parse, and manual pages that render.

use std::process::Command;

use crate::support::{run, run_ok};

const TEMPLATES: [&str; 5] = ["room", "warehouse", "building", "corridor", "fleet"];

#[test]
fn every_template_checks_and_flies_as_written_and_no_file_is_overwritten() {
    let dir = tempfile::tempdir().expect("tempdir");
    for template in TEMPLATES {
        let file = dir.path().join(format!("my_{template}.toml"));
        let f = file.to_str().expect("utf-8");
        run_ok(&["new", f, "--template", template]);
        let text = std::fs::read_to_string(&file).expect("written");
        // Editors are pointed at the schema written beside it, which is the current one.
        assert!(text.starts_with(&format!(
            "#:schema ./kestrel.schema.json\n# Written by `kestrel new --template {template}`"
        )));
        let schema =
            std::fs::read_to_string(dir.path().join("kestrel.schema.json")).expect("schema");
        assert_eq!(schema, kestrel::mission::schema::json_schema_text());
        // kestrel's header: up to the line that says what to run (the template's own comments follow).
        let end = text.find("`kestrel run` it.\n").expect("the header's end");
        let header: Vec<&str> = text[..end].lines().collect();
        assert!(
            header.iter().all(|l| l.chars().count() <= 100),
            "{template}: {header:?}"
        );
        assert!(
            text.contains(&format!("name = \"my_{template}\"")),
            "{template}: not renamed"
        );
        assert!(
            !text.contains("task_file"),
            "{template}: a task file left, which the copy cannot find"
        );
        let check = run(&["check", f]);
        assert_eq!(
            check.status.code(),
            Some(0),
            "{template}: {}",
            String::from_utf8_lossy(&check.stderr)
        );
        let out = dir.path().join(format!("run_{template}"));
        let (code, report, _) = crate::run_mission::run_to_end(f, &out, &[]);
        assert_eq!(code, 0, "{template} does not fly: {report:#}");
        // A second `new` on the same file is refused, and the file is left as it was.
        let again = run(&["new", f, "--template", "room"]);
        assert_eq!(again.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
        assert_eq!(std::fs::read_to_string(&file).expect("still there"), text);
    }
}

#[test]
fn a_schema_file_that_is_not_kestrels_is_left_alone() {
    let dir = tempfile::tempdir().expect("tempdir");
    let theirs = dir.path().join("kestrel.schema.json");
    std::fs::write(&theirs, "{\"title\": \"someone else's\"}\n").expect("write");
    let file = dir.path().join("m.toml");
    let out = run_ok(&["new", file.to_str().expect("utf-8")]);
    let out = String::from_utf8_lossy(&out.stdout);
    assert!(out.contains("without a schema line"), "{out}");
    let text = std::fs::read_to_string(&file).expect("written");
    assert!(text.starts_with("# Written by"), "{text}");
    assert_eq!(
        std::fs::read_to_string(&theirs).expect("kept"),
        "{\"title\": \"someone else's\"}\n"
    );
}

/// The visible commands, from `kestrel --help`.
fn commands() -> Vec<String> {
    let help = String::from_utf8(run_ok(&["--help"]).stdout).expect("UTF-8");
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

#[test]
fn completions_parse_in_their_shell_and_name_every_command() {
    let commands = commands();
    assert!(commands.len() >= 14, "{commands:?}");
    let dir = tempfile::tempdir().expect("tempdir");
    for shell in ["bash", "zsh", "fish"] {
        let script = String::from_utf8(run_ok(&["completions", shell]).stdout).expect("UTF-8");
        for c in &commands {
            assert!(script.contains(c.as_str()), "{shell}: no `{c}`");
        }
        let file = dir.path().join(format!("kestrel.{shell}"));
        std::fs::write(&file, &script).expect("write");
        // Parsed (not run) by the shell itself, where it is installed.
        if let Ok(out) = Command::new(shell).arg("-n").arg(&file).output() {
            assert!(
                out.status.success(),
                "{shell} -n: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
    assert_eq!(run(&["completions", "tcsh"]).status.code(), Some(2));
}

#[test]
fn every_command_has_a_manual_page_that_renders() {
    let dir = tempfile::tempdir().expect("tempdir");
    run_ok(&["man", "-o", dir.path().to_str().expect("utf-8")]);
    let mut pages = vec!["kestrel.1".to_string()];
    pages.extend(commands().iter().map(|c| format!("kestrel-{c}.1")));
    for page in &pages {
        let path = dir.path().join(page);
        let roff = std::fs::read_to_string(&path).unwrap_or_else(|_| panic!("{page} missing"));
        assert!(
            roff.contains(".TH") && roff.contains(".SH NAME"),
            "{page}: not a man page"
        );
        // Rendered by groff (UTF-8 input through preconv, as man does) with every warning on,
        // where it is installed.
        if let Ok(out) = Command::new("groff")
            .args(["-k", "-man", "-Tutf8", "-ww", "-P-cbou"])
            .arg(&path)
            .output()
        {
            assert!(
                out.status.success() && out.stderr.is_empty(),
                "{page}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let text = String::from_utf8_lossy(&out.stdout);
            assert!(
                text.contains("SYNOPSIS"),
                "{page} renders without a synopsis"
            );
        }
    }
    // Without -o, the top page on standard output.
    let top = String::from_utf8(run_ok(&["man"]).stdout).expect("UTF-8");
    assert!(top.contains(".TH kestrel"));
}
