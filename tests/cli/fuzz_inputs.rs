//! Hostile inputs: random bytes, random mutations of real missions, huge and deeply nested files. The
//! checker must never panic; garbage must be rejected.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use kestrel::mission::{self, SourceFile};

use crate::support::{repo, run};

/// Checks `text` through the library; a panic fails the test.
fn check_text(text: &str) -> bool {
    let source = SourceFile::new("fuzz.toml", text);
    let checked = mission::check_source(&source, "fuzz", &repo().join("missions"), &mut |p| {
        mission::read_text(p)
    });
    for d in &checked.diagnostics {
        // Rendering must not panic either, whatever the span.
        let _ = d.render(false);
        let _ = d.line_col();
    }
    checked.mission.is_some()
}

fn mutate(rng: &mut ChaCha8Rng, text: &str) -> String {
    let mut bytes = text.as_bytes().to_vec();
    let tokens: [&[u8]; 12] = [
        b"[", b"]", b"=", b"\"", b"'", b"{", b"}", b",", b"\n", b"-1e999", b"nan", b"#",
    ];
    for _ in 0..rng.random_range(1..6) {
        if bytes.is_empty() {
            bytes.push(b'x');
        }
        let last = bytes.len() - 1;
        let at = rng.random_range(0..bytes.len());
        match rng.random_range(0..4) {
            0 => {
                bytes.remove(at);
            }
            1 => {
                let t = tokens[rng.random_range(0..tokens.len())];
                bytes.splice(at..at, t.iter().copied());
            }
            2 => bytes[at.min(last)] = rng.random(),
            _ => {
                let end = (at + rng.random_range(1..40)).min(bytes.len());
                let piece = bytes[at..end].to_vec();
                let to = rng.random_range(0..bytes.len());
                bytes.splice(to..to, piece);
            }
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

#[test]
fn random_bytes_and_mutated_missions_never_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x6b657374);
    for _ in 0..2000 {
        let len = rng.random_range(0..400);
        let bytes: Vec<u8> = (0..len).map(|_| rng.random()).collect();
        assert!(
            !check_text(&String::from_utf8_lossy(&bytes)),
            "random bytes are not a mission"
        );
    }
    let originals: Vec<String> = crate::support::tomls(&repo().join("missions"))
        .iter()
        .map(|p| std::fs::read_to_string(p).expect("read"))
        .collect();
    for i in 0..3000 {
        let text = mutate(&mut rng, &originals[i % originals.len()]);
        check_text(&text);
    }
}

#[test]
fn the_binary_rejects_garbage_with_a_nonzero_exit_and_no_panic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let original =
        std::fs::read_to_string(repo().join("missions/thesis_two_agents.toml")).expect("read");
    for i in 0..40 {
        let path = dir.path().join(format!("case{i}.toml"));
        let garbage = i % 2 == 0;
        if garbage {
            let bytes: Vec<u8> = (0..rng.random_range(1..2000))
                .map(|_| rng.random())
                .collect();
            std::fs::write(&path, bytes).expect("write");
        } else {
            std::fs::write(&path, mutate(&mut rng, &original)).expect("write");
        }
        let out = run(&["check", path.to_str().expect("utf-8")]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "case {i}: {stderr}");
        let code = out.status.code().expect("exited");
        if garbage {
            assert!(code == 1 || code == 2, "case {i}: exit {code}");
        } else {
            assert!(code <= 1, "case {i}: exit {code}");
        }
    }
}

#[test]
fn empty_huge_and_deeply_nested_files_are_rejected_cleanly() {
    assert!(!check_text(""));
    let deep = format!(
        "schema_version = 1\nx = {}1{}\n",
        "[".repeat(100_000),
        "]".repeat(100_000)
    );
    assert!(!check_text(&deep));
    let deep_tables = format!(
        "schema_version = 1\nx = {}1{}\n",
        "{a = ".repeat(50_000),
        "}".repeat(50_000)
    );
    assert!(!check_text(&deep_tables));
    let long_key = format!("schema_version = 1\n{} = 1\n", "a.".repeat(100_000) + "b");
    assert!(!check_text(&long_key));

    let dir = tempfile::tempdir().expect("tempdir");
    let big = dir.path().join("big.toml");
    let mut text = std::fs::read_to_string(repo().join("missions/bench_boxes.toml")).expect("read");
    while text.len() < 10 * 1024 * 1024 {
        text.push_str(
            "# padding comment line to make a ten megabyte file ...............................\n",
        );
    }
    text.push_str("unknown_key_at_the_end = 1\n");
    std::fs::write(&big, &text).expect("write");
    let out = run(&["check", big.to_str().expect("utf-8")]);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let empty = dir.path().join("empty.toml");
    std::fs::write(&empty, "").expect("write");
    assert_eq!(
        run(&["check", empty.to_str().expect("utf-8")])
            .status
            .code(),
        Some(1)
    );
}

#[test]
fn a_file_that_is_not_utf8_is_an_invalid_mission_shown_at_its_first_bad_byte() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("latin1.toml");
    // "é" in Latin-1 (0xe9) on line 3, column 12, inside a string.
    let mut bytes = b"schema_version = 1\nname = \"x\"\ndesc = \"caf".to_vec();
    bytes.extend_from_slice(&[0xe9, b'"', b'\n']);
    std::fs::write(&path, &bytes).expect("write");
    let checked = kestrel::mission::check_file(&path).expect("the file was read");
    assert!(checked.mission.is_none());
    let [d] = checked.diagnostics.as_slice() else {
        panic!("one diagnostic: {:?}", checked.diagnostics)
    };
    assert_eq!(d.kind, kestrel::mission::DiagnosticKind::Encoding);
    assert_eq!(d.line_col(), (3, 12));
    assert!(d.message.contains("0xe9"), "{}", d.message);
    let out = run(&["check", path.to_str().expect("utf-8")]);
    assert_eq!(
        out.status.code(),
        Some(1),
        "an invalid mission, not an I/O error"
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("not UTF-8") && stderr.contains("latin1.toml:3:12"),
        "{stderr}"
    );
}
