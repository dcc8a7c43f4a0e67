//! Where a run's agents fly: which of them other hosts serve, what the coordinator tells those hosts
//! about the run, and the digest by which both sides make sure they fly the same mission.

use std::path::{Path, PathBuf};

use super::RunSettings;
use crate::mission::Mission;
use crate::seed::Fnv1a;

/// Which agents fly on other hosts, served there by `kestrel serve`, and how this host's link
/// reaches them.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Deployment {
    /// Indices of the agents that run on other hosts (empty: every agent runs here).
    pub remote: Vec<usize>,
    /// The Zenoh configuration (JSON5) of this host's link; None: Zenoh's defaults.
    pub zenoh_config: Option<PathBuf>,
}

/// The coordinator's announcement of a run to the hosts that serve agents, repeated until they are
/// all ready (a host may join after the coordinator started).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Announcement {
    /// The mission's name.
    pub mission: String,
    /// [`mission_digest`] of the coordinator's mission.
    pub digest: String,
    /// The run's recording id: every host's recordings carry it, so they merge in the viewer.
    pub recording_id: String,
    pub settings: RunSettings,
    /// Indices of the agents that other hosts run.
    pub remote: Vec<usize>,
}

/// A digest of what the agents fly: the mission file's bytes and every agent's task as loaded
/// (tasks may come from spec files beside it). 64-bit FNV-1a, in hexadecimal: a check that two hosts
/// hold the same files, not a security measure.
pub fn mission_digest(file: &Path, mission: &Mission) -> String {
    let mut hash = Fnv1a::default();
    hash.feed(&std::fs::read(file).unwrap_or_default());
    for agent in &mission.agents {
        hash.feed(agent.name.as_bytes())
            .feed(&[0])
            .feed(agent.task.display().as_bytes())
            .feed(&[0]);
    }
    format!("{:016x}", hash.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_digest_changes_with_the_file_and_with_a_task() {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let text = crate::mission::thesis::embedded_thesis_mission();
        let a = dir.path().join("a.toml");
        std::fs::write(&a, &text).expect("written");
        let mission = crate::mission::load(&a).expect("the thesis mission loads");
        let same = mission_digest(&a, &mission);
        assert_eq!(same, mission_digest(&a, &mission));
        assert_eq!(same.len(), 16);
        let b = dir.path().join("b.toml");
        std::fs::write(&b, format!("{text}\n# another host's copy\n")).expect("written");
        assert_ne!(same, mission_digest(&b, &mission));
        let mut other = mission.clone();
        other.agents.swap(0, 1);
        assert_ne!(same, mission_digest(&a, &other));
    }
}
