//! Shared helpers: paths and running the built binary.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use re_log_encoding::DecoderApp;
use rerun::external::re_log_types::{LogMsg, StoreKind};
use rerun::log::Chunk;

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn kestrel() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kestrel"))
}

/// Runs `kestrel ARGS` with no standard input and colour off.
pub fn run(args: &[&str]) -> Output {
    kestrel()
        .args(args)
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .output()
        .expect("the kestrel binary runs")
}

/// Runs `kestrel ARGS` like [`run`] and asserts that it succeeded (showing its standard error if not).
pub fn run_ok(args: &[&str]) -> Output {
    let res = run(args);
    assert!(
        res.status.success(),
        "kestrel {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&res.stderr)
    );
    res
}

/// Every `*.toml` directly inside `dir`, sorted.
pub fn tomls(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("folder exists")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    files
}

/// Entity paths per store kind, timelines seen, and application ids, from an `.rrd` file.
#[derive(Debug, PartialEq)]
pub struct Contents {
    pub recording_entities: BTreeSet<String>,
    pub blueprint_entities: BTreeSet<String>,
    pub timelines: BTreeSet<String>,
    pub app_ids: BTreeSet<String>,
    pub activations: usize,
}

pub fn read_rrd(path: &std::path::Path) -> Contents {
    let file = std::fs::File::open(path).expect("open rrd");
    let decoder = DecoderApp::decode_eager(std::io::BufReader::new(file)).expect("an rrd stream");
    let mut c = Contents {
        recording_entities: BTreeSet::new(),
        blueprint_entities: BTreeSet::new(),
        timelines: BTreeSet::new(),
        app_ids: BTreeSet::new(),
        activations: 0,
    };
    for msg in decoder {
        let msg = msg.expect("every message decodes");
        c.app_ids
            .insert(msg.store_id().application_id().to_string());
        match &msg {
            LogMsg::ArrowMsg(store, arrow) => {
                let chunk = Chunk::from_arrow_msg(arrow).expect("a chunk");
                let entity = chunk.entity_path().to_string();
                for t in chunk.timelines().keys() {
                    c.timelines.insert(t.to_string());
                }
                match store.kind() {
                    StoreKind::Recording => c.recording_entities.insert(entity),
                    StoreKind::Blueprint => c.blueprint_entities.insert(entity),
                };
            }
            LogMsg::BlueprintActivationCommand(_) => c.activations += 1,
            LogMsg::SetStoreInfo(_) => {}
        }
    }
    c
}

/// The stream up to Rerun's footer. The footer is an index of the frames before it that rerun 0.36.3
/// encodes in `HashMap` order, so its bytes vary from run to run while what it indexes does not.
/// Frames: a 12-byte stream header, then (kind: u64 LE, length: u64 LE, payload); kind 0 is the end.
/// How many messages of an `.rrd` file decode.
pub fn message_count(path: &std::path::Path) -> usize {
    let file = std::fs::File::open(path).expect("open rrd");
    DecoderApp::decode_lazy(std::io::BufReader::new(file))
        .filter(Result::is_ok)
        .count()
}

pub fn before_footer(bytes: &[u8]) -> &[u8] {
    let mut pos = 12;
    while pos + 16 <= bytes.len() {
        let kind = u64::from_le_bytes(bytes[pos..pos + 8].try_into().expect("8 bytes"));
        let len =
            u64::from_le_bytes(bytes[pos + 8..pos + 16].try_into().expect("8 bytes")) as usize;
        if kind == 0 {
            return &bytes[..pos];
        }
        pos += 16 + len;
    }
    panic!("no end-of-stream frame: the recording was not finalized");
}
