//! What a DMOC problem minimises (thesis ch. 3): the cost that every transcription and solver
//! evaluates, chosen in `[planner.dmoc]`.

use serde::{Deserialize, Serialize};

/// What DMOC minimises.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, clap::ValueEnum, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// Control energy h Σ |u_k|².
    Energy,
    /// Angular velocity h Σ |ω_k|².
    Angvel,
}

impl Objective {
    /// The name a mission and the reports use.
    pub fn name(self) -> &'static str {
        match self {
            Objective::Energy => "energy",
            Objective::Angvel => "angvel",
        }
    }
}
