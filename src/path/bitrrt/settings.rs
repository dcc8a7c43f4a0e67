//! `[planner.bitrrt]`: the settings of the BiTRRT path planner, with their documented defaults.

use serde::{Deserialize, Serialize};

use crate::settings::{SettingsProblem, positive};

/// `[planner.bitrrt]`: the low-level path planner (Devaurs, Siméon, Cortés 2013).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct BitrrtSettings {
    /// Steering step, m; default 3.5 % of the world's diagonal (OMPL's choice).
    pub range: Option<f64>,
    /// Iteration budget per query. Default 5 000 000 (the time limit usually ends a query first).
    pub max_iterations: u64,
    /// Budget per query, s of computation. Default 5.
    pub time_limit_s: f64,
    /// Initial temperature of the transition test. Default 100 (OMPL).
    pub init_temperature: f64,
    /// Factor by which the temperature rises after a rejected uphill move and falls after an accepted
    /// one. Default 0.1 (OMPL).
    pub temp_change_factor: f64,
    /// Extensions shorter than this (m) count as refinement; default 1 % of the world's diagonal (OMPL).
    pub frontier_threshold: Option<f64>,
    /// Accepted ratio of refinement to frontier nodes. Default 0.1 (OMPL).
    pub frontier_node_ratio: f64,
    /// Use the clearance cost 1 / (clearance + 0.1); false gives a plain bidirectional RRT. Default true.
    pub clearance_cost: bool,
    /// Shortcut and smooth the raw path. Default true.
    pub smoothing: bool,
    /// How the transition test accepts a climb of Δc at temperature T. Default `"metropolis"`.
    pub transition_rule: TransitionRule,
    /// Iterations of the first pair of trees before a restart with fresh trees; each restart doubles
    /// the budget. Default 10 000 (about the median on the wall benchmark); 0: no restarts.
    pub restart_iterations: u64,
}

impl Default for BitrrtSettings {
    fn default() -> Self {
        Self {
            range: None,
            max_iterations: 5_000_000,
            time_limit_s: 5.0,
            init_temperature: 100.0,
            temp_change_factor: 0.1,
            frontier_threshold: None,
            frontier_node_ratio: 0.1,
            clearance_cost: true,
            smoothing: true,
            transition_rule: TransitionRule::Metropolis,
            restart_iterations: 10_000,
        }
    }
}

/// The acceptance rule of T-RRT's transition test for a cost increase Δc at temperature T.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum TransitionRule {
    /// Accept with probability exp(−Δc/T), as in the T-RRT and BiTRRT papers (Jaillet et al. 2010,
    /// Devaurs et al. 2013).
    Metropolis,
    /// Accept when exp(−Δc/T) > 0.5, OMPL's deterministic variant (kept for comparison with it).
    Threshold,
}

impl BitrrtSettings {
    /// Every out-of-range value, as (key below `[planner.bitrrt]`, problem).
    pub fn validate(&self) -> Vec<SettingsProblem> {
        let mut out = Vec::new();
        positive(&mut out, "time_limit_s", self.time_limit_s, "seconds");
        positive(
            &mut out,
            "init_temperature",
            self.init_temperature,
            "cost units",
        );
        positive(
            &mut out,
            "temp_change_factor",
            self.temp_change_factor,
            "(a ratio)",
        );
        positive(
            &mut out,
            "frontier_node_ratio",
            self.frontier_node_ratio,
            "(a ratio)",
        );
        if let Some(r) = self.range {
            positive(&mut out, "range", r, "metres");
        }
        if let Some(t) = self.frontier_threshold {
            positive(&mut out, "frontier_threshold", t, "metres");
        }
        if self.max_iterations == 0 {
            out.push(("max_iterations", "must be at least 1".into()));
        }
        out
    }
}
