//! `[planner.dmoc]`: the settings of trajectory optimization (thesis chapter 3), with their documented
//! defaults.

use serde::{Deserialize, Serialize};

pub use super::objective::Objective;
use super::on_group::{GroupMethod, GroupSqpSettings, GroupTranscription};
use super::segment::SegmentSettings;
use crate::settings::{SettingsProblem, positive};

/// Which DMOC transcription to solve.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, clap::ValueEnum, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Transcription {
    /// SO(3)×R³ with the Cayley map (the side-by-side benchmark with IPOPT).
    So3xr3,
    /// The thesis's SE(3) form (eqs 3.30–3.31).
    Thesis,
}

/// `[planner.dmoc]`: trajectory optimization (thesis chapter 3).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct DmocSettings {
    /// Default `so3xr3`.
    pub transcription: Transcription,
    /// Default `energy`.
    pub objective: Objective,
    /// With the `thesis` transcription, Ξ linearized as I − ½ ad_ξ (eq 3.36) instead of Ξ_cay
    /// (eq 3.34). Default false.
    pub linearized_xi: bool,
    /// Number of discretization phases N of `kestrel dmoc`, and the most an executive segment gets.
    /// Default 100.
    pub phases: u32,
    /// Spacing of the nodes of an executive segment, s (N = its duration / this, at least 8 and at
    /// most `phases`). Default 0.1.
    pub step_s: f64,
    /// Duration of a segment, s; default from the path length at `cruise_speed`.
    pub duration_s: Option<f64>,
    /// Speed used to allot time to a segment, m/s. Default 1.
    pub cruise_speed: f64,
    /// Let the final time of `kestrel dmoc` be optimized (thesis eq 3.24), within half to twice the
    /// nominal duration. Executive segments keep their timed duration. Default false.
    pub free_final_time: bool,
    /// Termination tolerance on the KKT residual of `kestrel dmoc`. Default 1e-8.
    pub kkt_tolerance: f64,
    /// Termination tolerance on the KKT residual of an executive segment (the controller tracks the
    /// result; a tighter solve only costs time). Default 1e-6.
    pub segment_kkt_tolerance: f64,
    /// SQP iteration budget. Default 200.
    pub max_iterations: u32,
    /// `interior_point` (IPOPT's algorithm on the program, one Riccati factorization per iteration,
    /// the SQP as its fallback) or `sqp` (the SQP alone, a whole QP per iteration). Default
    /// `interior_point`.
    pub method: GroupMethod,
}

impl Default for DmocSettings {
    fn default() -> Self {
        Self {
            transcription: Transcription::So3xr3,
            objective: Objective::Energy,
            linearized_xi: false,
            phases: 100,
            step_s: 0.1,
            duration_s: None,
            cruise_speed: 1.0,
            free_final_time: false,
            kkt_tolerance: 1e-8,
            segment_kkt_tolerance: 1e-6,
            max_iterations: 200,
            method: GroupMethod::InteriorPoint,
        }
    }
}

impl DmocSettings {
    /// The on-group SQP's form of `transcription` (the mission's, or one a command line chose), with
    /// this table's `linearized_xi`.
    pub fn group_transcription(&self, transcription: Transcription) -> GroupTranscription {
        match transcription {
            Transcription::So3xr3 => GroupTranscription::So3xr3,
            Transcription::Thesis => GroupTranscription::Thesis {
                linearized: self.linearized_xi,
            },
        }
    }

    /// The on-group SQP with this table's iteration budget, solved to the KKT residual `tolerance`.
    pub fn sqp_settings(
        &self,
        transcription: GroupTranscription,
        tolerance: f64,
    ) -> GroupSqpSettings {
        GroupSqpSettings {
            method: self.method,
            tolerance,
            max_iterations: self.max_iterations,
            transcription,
            ..GroupSqpSettings::default()
        }
    }

    /// A segment along a path (the executive's, or `kestrel dmoc --corridor`): nodes every `step_s`,
    /// at most `phases` of them.
    pub fn segment_settings(
        &self,
        objective: Objective,
        transcription: GroupTranscription,
        tolerance: f64,
    ) -> SegmentSettings {
        SegmentSettings {
            step_s: self.step_s,
            max_phases: self.phases as usize,
            objective,
            sqp: self.sqp_settings(transcription, tolerance),
            ..SegmentSettings::default()
        }
    }

    /// Every out-of-range value, as (key below `[planner.dmoc]`, problem).
    pub fn validate(&self) -> Vec<SettingsProblem> {
        let mut out = Vec::new();
        positive(&mut out, "cruise_speed", self.cruise_speed, "m/s");
        positive(&mut out, "step_s", self.step_s, "seconds");
        positive(
            &mut out,
            "kkt_tolerance",
            self.kkt_tolerance,
            "(a tolerance)",
        );
        positive(
            &mut out,
            "segment_kkt_tolerance",
            self.segment_kkt_tolerance,
            "(a tolerance)",
        );
        if let Some(t) = self.duration_s {
            positive(&mut out, "duration_s", t, "seconds");
        }
        if self.phases < 2 {
            out.push((
                "phases",
                format!("needs at least 2 phases, got {}", self.phases),
            ));
        }
        if self.max_iterations == 0 {
            out.push(("max_iterations", "must be at least 1".into()));
        }
        out
    }
}
