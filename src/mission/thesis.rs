//! The thesis's two-agent mission (ch. 6), built into the binary: `kestrel run` without a mission
//! flies it, and tests and benchmarks plan it.

use std::path::Path;

use super::Mission;

/// The shipped thesis mission, flown by `kestrel run` without arguments.
pub const THESIS_MISSION: &str = include_str!("../../missions/thesis_two_agents.toml");
const THESIS_PHI2: &str = include_str!("../../specs/phi2.ltl");

/// The thesis mission with its spec file inlined, so it can be written anywhere.
pub fn embedded_thesis_mission() -> String {
    super::inline_task_file(THESIS_MISSION, "../specs/phi2.ltl", THESIS_PHI2)
}

/// The thesis mission, built into the binary (`kestrel run` without a mission flies it); `Err` says
/// how many problems it has, which a test rules out.
pub fn thesis_mission() -> Result<Mission, String> {
    Mission::from_text(
        "thesis_two_agents",
        &embedded_thesis_mission(),
        Path::new("."),
    )
    .map_err(|d| format!("the embedded mission is invalid ({} problems)", d.len()))
}
