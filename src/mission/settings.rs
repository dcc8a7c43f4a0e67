//! Planner settings (`[planner]` in a mission file): the planner's own keys, each with its documented
//! default, composing the settings that each algorithm defines beside itself.

use serde::{Deserialize, Serialize};

use crate::dmoc::settings::DmocSettings;
use crate::mf_bug2::bug2::Bug2Settings;
use crate::path::bitrrt::settings::BitrrtSettings;
use crate::servo::ServoSettings;

/// `[planner]`: how every agent plans. All fields are optional.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSettings {
    /// Seed of every random choice (sampling, noise); each agent derives its own stream from this seed and
    /// its name. Default 0.
    pub seed: u64,
    /// β in cost(prefix) + β·cost(suffix) (P_MAS_TG's weighting). Default 10.
    pub suffix_weight: f64,
    /// Times the suffix cycle is flown before the agent reports done. Default 2.
    pub cycles: u32,
    /// Extra cost per metre of transition-system edge close to obstacles, 1/m; 0 for pure path length.
    /// Default 0.
    pub clearance_penalty: f64,
    /// The path planner of each leg.
    pub bitrrt: BitrrtSettings,
    /// The trajectory optimizer of each leg (thesis ch. 3).
    pub dmoc: DmocSettings,
    /// The corridor navigator's law.
    pub servo: ServoSettings,
    /// The MF-BUG2 navigator's lower layer.
    pub bug2: Bug2Settings,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            suffix_weight: 10.0,
            cycles: 2,
            clearance_penalty: 0.0,
            bitrrt: BitrrtSettings::default(),
            dmoc: DmocSettings::default(),
            servo: ServoSettings::default(),
            bug2: Bug2Settings::default(),
        }
    }
}

impl PlannerSettings {
    /// Every out-of-range value, as (key path below `[planner]`, problem).
    pub fn validate(&self) -> Vec<(Vec<&'static str>, String)> {
        let mut out: Vec<(Vec<&'static str>, String)> = Vec::new();
        let nested = |table: &'static str, problems: Vec<crate::settings::SettingsProblem>| {
            problems
                .into_iter()
                .map(move |(key, p)| (vec![table, key], p))
        };
        out.extend(nested("bitrrt", self.bitrrt.validate()));
        out.extend(nested("dmoc", self.dmoc.validate()));
        out.extend(nested("servo", self.servo.validate()));
        out.extend(nested("bug2", self.bug2.validate()));
        if !(self.clearance_penalty.is_finite() && self.clearance_penalty >= 0.0) {
            out.push((vec!["clearance_penalty"], "must be zero or positive".into()));
        }
        if !(self.suffix_weight.is_finite() && self.suffix_weight >= 0.0) {
            out.push((
                vec!["suffix_weight"],
                format!("must be zero or positive, got {}", self.suffix_weight),
            ));
        }
        out
    }
}
