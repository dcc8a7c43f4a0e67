//! What the README and `docs/` show runs as written: every `kestrel …` line of their shell blocks and
//! every complete `kestrel <command> …` in their text, by `sh` in a scratch folder (where `missions/`
//! and `specs/` are the repository's and `kestrel` is the built binary), except the slow or
//! two-host ones listed in [`NOT_RUN`]; and the README's example mission is the shipped one.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::repo;

/// Documented commands this test does not run, and why. Each must still appear in the documents, so
/// the list cannot outlive what it excuses.
const NOT_RUN: &[(&str, &str)] = &[
    (
        "kestrel run missions/thesis_two_agents.toml --remote uav2 --zenoh zenoh-ground.json5",
        "a second host; tests/cli/multi_host.rs flies the same over Zenoh on loopback",
    ),
    (
        "kestrel serve missions/thesis_two_agents.toml --agents uav2 --zenoh zenoh-uav2.json5",
        "a second host; tests/cli/multi_host.rs flies the same over Zenoh on loopback",
    ),
    (
        "kestrel bench coordination",
        "300 missions and the fleet halls: about an hour",
    ),
    ("kestrel bench bug2", "1 800 searches: about 80 s here"),
    (
        "kestrel bench revision",
        "600 runs of 200 missions: about 6.5 min here",
    ),
    (
        "kestrel bench pbvs",
        "2 400 corridor flights: about 19 s here",
    ),
    (
        "kestrel bench plan",
        "planner rooms up to 3·10⁶ product states: about 21 s here",
    ),
    (
        "kestrel bench run --hosts 2",
        "the thesis mission 10 times on one host and on two over Zenoh (about 12 s); \
         tests/cli/multi_host.rs flies the two-host case",
    ),
];

/// The commands of the binary, to tell a command (`kestrel dmoc missions/…`) from a name in prose.
const COMMANDS: &[&str] = &[
    "check",
    "ltl",
    "bench",
    "bitrrt",
    "sim",
    "plan",
    "run",
    "serve",
    "dmoc",
    "show",
    "clean",
    "export",
    "fly",
    "new",
    "completions",
    "man",
    "schema",
];

/// How long one documented command may take here before the test calls it slow.
const LIMIT: Duration = Duration::from_secs(120);

fn documents() -> Vec<PathBuf> {
    let mut files = vec![repo().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(repo().join("docs"))
        .expect("docs/ exists")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// The commands a markdown text shows: each line of a `sh` block that runs kestrel (`cargo run
/// --release -- ARGS` is `kestrel ARGS`), trailing comments cut; and each inline code span that is a
/// whole `kestrel <command> ARGS` without placeholders (`MISSION.toml`, `[--json]`, `<suite>`, `…`).
fn shown_commands(text: &str) -> Vec<String> {
    let mut found = Vec::new();
    let mut in_sh = false;
    let mut prose = String::new();
    for line in text.lines() {
        if let Some(tag) = line.strip_prefix("```") {
            in_sh = !in_sh && matches!(tag.trim(), "sh" | "bash" | "shell");
            continue;
        }
        if in_sh {
            let line = line.split(" #").next().unwrap_or("").trim();
            let line = match line.strip_prefix("cargo run --release -- ") {
                Some(args) => format!("kestrel {args}"),
                None => line.to_string(),
            };
            if line.starts_with("kestrel ") {
                found.push(line);
            }
        } else {
            prose.push_str(line);
            prose.push('\n');
        }
    }
    for span in prose.split('`').skip(1).step_by(2) {
        let words: Vec<&str> = span.split_whitespace().collect();
        // A placeholder word is written in capitals (`MISSION.toml`, `FILE.rrd`, `REGION`).
        let capitals = |w: &&str| {
            let stem = w.trim_matches(|c: char| !c.is_alphanumeric());
            let stem = stem.split('.').next().unwrap_or("");
            stem.len() > 1
                && stem.contains(|c: char| c.is_ascii_uppercase())
                && stem
                    .chars()
                    .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
        };
        let placeholder = span.contains(['[', ']', '<', '>', '…', '|'])
            || span.contains("...")
            || words.iter().any(capitals);
        if words.len() >= 3 && words[0] == "kestrel" && COMMANDS.contains(&words[1]) && !placeholder
        {
            found.push(words.join(" "));
        }
    }
    found
}

/// A scratch folder that looks like the repository to a command, with `kestrel` on the path.
fn scratch() -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().expect("a scratch folder");
    for name in ["missions", "specs", "tests"] {
        std::os::unix::fs::symlink(repo().join(name), dir.path().join(name)).expect("linked");
    }
    let bin = dir.path().join("bin");
    std::fs::create_dir(&bin).expect("bin/");
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_kestrel"), bin.join("kestrel")).expect("linked");
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    (dir, path)
}

/// Runs `line` by `sh` in `dir`, killed after [`LIMIT`]; its status, and its output on failure.
fn run_as_written(line: &str, dir: &Path, path: &str) -> Result<Duration, String> {
    let started = Instant::now();
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(line)
        .current_dir(dir)
        .env("PATH", path)
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("sh did not start: {e}"))?;
    loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            let out = child.wait_with_output().map_err(|e| e.to_string())?;
            return if status.success() {
                Ok(started.elapsed())
            } else {
                Err(format!(
                    "{status}\n{}{}",
                    String::from_utf8_lossy(&out.stdout),
                    String::from_utf8_lossy(&out.stderr)
                ))
            };
        }
        if started.elapsed() > LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "still running after {} s: list it in NOT_RUN or shorten it",
                LIMIT.as_secs()
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn every_documented_command_runs_as_written() {
    let mut shown = Vec::new();
    for file in documents() {
        let text = std::fs::read_to_string(&file).expect("readable");
        for line in shown_commands(&text) {
            shown.push((file.clone(), line));
        }
    }
    for (excused, why) in NOT_RUN {
        assert!(
            shown.iter().any(|(_, l)| l == excused),
            "NOT_RUN lists `{excused}` ({why}), which no document shows any more"
        );
    }
    let (dir, path) = scratch();
    let mut ran = std::collections::BTreeSet::new();
    let mut failures = Vec::new();
    for (file, line) in &shown {
        if NOT_RUN.iter().any(|(l, _)| l == line) || !ran.insert(line.clone()) {
            continue;
        }
        match run_as_written(line, dir.path(), &path) {
            Ok(took) => eprintln!("ran `{line}` in {:.1} s", took.as_secs_f64()),
            Err(why) => failures.push(format!("{}: `{line}`: {why}", file.display())),
        }
    }
    assert!(
        ran.len() >= 10,
        "the documents show {} runnable commands: the extraction broke",
        ran.len()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn the_commands_shown_are_found_and_placeholders_are_not() {
    let text = "Run it:\n\n```sh\ncargo run --release -- run missions/a.toml   # fly it\n\
                pip install x\nkestrel check missions/*.toml\n```\n\n\
                See `kestrel dmoc missions/b.toml --json`, `kestrel plan MISSION.toml`, \
                `kestrel ltl 'FORMULA' --stats`, `kestrel ltl 'G F a' --stats`, \
                `kestrel bench <suite>`, `kestrel serve` and `kestrel bench coordination`.\n";
    assert_eq!(
        shown_commands(text),
        [
            "kestrel run missions/a.toml",
            "kestrel check missions/*.toml",
            "kestrel dmoc missions/b.toml --json",
            "kestrel ltl 'G F a' --stats",
            "kestrel bench coordination",
        ]
    );
}

#[test]
fn the_readme_mission_is_the_shipped_one() {
    let readme = std::fs::read_to_string(repo().join("README.md")).expect("readable");
    let start = readme
        .find("```toml\n")
        .expect("the README shows a mission")
        + "```toml\n".len();
    let block = &readme[start..];
    let block = &block[..block.find("```").expect("the block ends")];
    let shipped = std::fs::read_to_string(repo().join("missions/two_rooms.toml")).expect("shipped");
    assert_eq!(
        block, shipped,
        "the README's mission and missions/two_rooms.toml differ"
    );
}
