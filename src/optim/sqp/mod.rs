//! Sequential quadratic programming: one globalization ([`globalization`]: ℓ1 merit, penalty
//! update, nonmonotone Armijo line search, second-order correction, elastic mode) driving any
//! [`SqpStep`] — the Euclidean step with sparse Clarabel QPs here ([`clarabel`]), the on-group step
//! with stage-wise Riccati QPs in `dmoc::on_group`.

pub mod clarabel;
pub mod globalization;

pub use clarabel::{HessianBlock, Nlp, SqpResult, SqpSettings, solve};
pub use globalization::{
    Correction, DualUpdate, Globalization, Linearized, QpFailure, QpMode, QpOutcome, QpStep,
    SqpRun, SqpStep,
};

/// How the solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SqpStatus {
    Solved,
    MaxIterations,
    LineSearchFailed,
    QpFailed,
    /// Locally infeasible: the elastic QPs stopped reducing the constraint violation (the
    /// constraints cannot all hold near this point).
    Infeasible,
}

/// One major iteration, for convergence plots.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SqpIteration {
    pub objective: f64,
    pub constraint_violation: f64,
    pub kkt_residual: f64,
    pub step: f64,
    pub qp_iterations: u32,
    pub second_order_correction: bool,
    pub elastic: bool,
    /// δ added to the Hessian's diagonal so the QP is convex on the dynamics' null space (0: none).
    pub regularization: f64,
    /// An iteration of the interior point on the program itself (one Newton step, no QP), not of
    /// the SQP; `qp_iterations` then counts its factorizations (inertia-correction retries
    /// included).
    pub interior_point: bool,
}
