//! A run's life on this host: its iceoryx2 configuration under a fresh prefix, its release, and the
//! shared memory of runs whose processes are all dead.

use super::*;

/// A new run on this host: its token (unique among the runs of this machine: the process id and the
/// clock), after releasing what earlier runs that died left behind, and its configuration.
pub fn new_run() -> Result<(String, Config), CommError> {
    let token = format!(
        "{:x}{:x}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos())
    );
    clean_stale_runs(&token);
    let config = run_config(&token)?;
    Ok((token, config))
}

/// Removes what is left of a run once none of its processes is alive: the stale resources of dead
/// nodes (through iceoryx2's API), then iceoryx2's per-prefix management segment, which outlives the
/// last node by design. Returns whether the run is now fully released.
pub fn release_run(config: &Config) -> bool {
    let mut alive = 0;
    let _ = Node::<Ipc>::list(config, |state| {
        match state {
            NodeState::Alive(_) | NodeState::Inaccessible(_) => alive += 1,
            NodeState::Dead(view) => {
                let _ = view.try_remove_stale_resources();
            }
            NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    });
    if alive > 0 {
        return false;
    }
    // SAFETY: no process of this run is alive (checked just above), and the prefix is the run's own,
    // so nothing else can be using the segment. iceoryx2 exposes its removal only in `testing`.
    unsafe { iceoryx2::testing::remove_global_mgmt_segment::<Ipc>(config) }.is_ok()
}

/// iceoryx2's root directory for this process (see [`ROOT_VARIABLE`]).
pub fn root_dir() -> std::path::PathBuf {
    let config = base_config().unwrap_or_default();
    let root_bytes = config.global.root_path().as_bytes().to_vec();
    std::path::PathBuf::from(String::from_utf8_lossy(&root_bytes).to_string())
}

/// Where iceoryx2 keeps a run's files: its root directory (nodes, services) and POSIX shared memory.
pub(super) fn transport_dirs() -> Vec<std::path::PathBuf> {
    transport_dirs_under(&root_dir())
}

pub(super) fn transport_dirs_under(root: &std::path::Path) -> Vec<std::path::PathBuf> {
    let root = root.to_path_buf();
    vec![
        root.join("nodes"),
        root.join("services"),
        root,
        std::path::PathBuf::from("/dev/shm"),
    ]
}

/// Every file iceoryx2 holds for the run with `prefix` (tests use this to prove nothing is left).
pub fn leftover_files(prefix: &str) -> Vec<std::path::PathBuf> {
    leftover_files_under(&root_dir(), prefix)
}

/// [`leftover_files`] of the domain whose iceoryx2 root is `root`.
pub fn leftover_files_under(root: &std::path::Path, prefix: &str) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for dir in transport_dirs_under(root) {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(prefix) {
                out.push(e.path());
            }
        }
    }
    out
}

/// Releases every earlier kestrel run whose processes are all dead (e.g. after a SIGKILL of
/// everything); runs still alive are left alone. Returns how many runs were released.
pub fn clean_stale_runs(own_token: &str) -> usize {
    let mut tokens: Vec<String> = Vec::new();
    for dir in transport_dirs() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if let Some(rest) = name.strip_prefix(PREFIX_STEM)
                && let Some(token) = rest.split('_').next()
                && token != own_token
                && !token.is_empty()
                && !tokens.iter().any(|t| t == token)
            {
                tokens.push(token.to_string());
            }
        }
    }
    tokens
        .iter()
        .filter(|token| run_config(token).is_ok_and(|config| release_run(&config)))
        .count()
}
