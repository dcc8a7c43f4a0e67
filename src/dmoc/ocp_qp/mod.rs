//! The stage-wise quadratic programs of DMOC on the group — 12 states (attitude increment, position,
//! angular velocity, velocity) and 4 rotor controls per stage, fixed at compile time — solved by a primal-dual
//! interior-point method (Mehrotra's predictor–corrector) whose Newton systems are solved by a Riccati
//! recursion, in O(N) per iteration instead of a sparse LDLᵀ of the whole KKT matrix (the approach of
//! HPIPM: Frison & Diehl, "HPIPM: a high-performance quadratic programming framework for model
//! predictive control", 2020). No Rust crate solves these QPs, so this one is written by hand.
//!
//!   min Σₖ ½ xₖᵀQₖxₖ + uₖᵀSₖxₖ + ½ uₖᵀRₖuₖ + qₖᵀxₖ + rₖᵀuₖ  +  ½ x_NᵀQ_N x_N + q_Nᵀx_N
//!   s.t. x₀ = x̄₀,  xₖ₊₁ = Aₖxₖ + Bₖuₖ + cₖ,  x_N = x̄_N (optional),  rows: d + aᵀxₖ + bᵀuₖ ≥ 0.
//!
//! The fixed final state is handled exactly by a terminal multiplier ν: the backward recursion carries
//! the value function's gradient as an affine function of ν and the forward pass gives x_N as one, so ν
//! solves one NX×NX system per factorization. The Riccati recursion also checks the inertia: it needs
//! Rₖ + BₖᵀPₖ₊₁Bₖ positive definite at every stage (the Hessian positive definite on the null space of
//! the dynamics), and reports the first stage where it is not, so the caller can regularize.

use nalgebra::{SMatrix, SVector};

mod interior;
mod per_row;
mod riccati;
#[cfg(test)]
mod tests;

use interior::{Outcome, Start, interior_point};

/// State dimension (attitude increment, position, angular velocity, velocity).
pub const NX: usize = 12;
/// Control dimension (four rotors).
pub const NU: usize = 4;

pub type StateVector = SVector<f64, NX>;
pub type ControlVector = SVector<f64, NU>;
pub type StateMatrix = SMatrix<f64, NX, NX>;
pub type ControlMatrix = SMatrix<f64, NU, NU>;
/// ∂x/∂u shaped (NX × NU).
pub type InputMatrix = SMatrix<f64, NX, NU>;
/// The u–x cross block of the Hessian (NU × NX).
pub type CrossMatrix = SMatrix<f64, NU, NX>;

/// One inequality row of a stage, feasible when `constant + x·xₖ + u·uₖ ≥ 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub constant: f64,
    pub x: StateVector,
    pub u: ControlVector,
    /// Elastic weight ν: the row may be violated by t ≥ 0 at the cost ν t (so it is never
    /// infeasible; its multiplier stays below ν). `None`: a hard row.
    pub elastic: Option<f64>,
}

impl Row {
    /// A hard row `constant + x·xₖ + u·uₖ ≥ 0`.
    pub fn hard(constant: f64, x: StateVector, u: ControlVector) -> Self {
        Self {
            constant,
            x,
            u,
            elastic: None,
        }
    }
}

/// Stage k < N: its cost, dynamics to k + 1 and rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Stage {
    pub q_xx: StateMatrix,
    pub q_ux: CrossMatrix,
    pub q_uu: ControlMatrix,
    pub q_x: StateVector,
    pub q_u: ControlVector,
    pub a: StateMatrix,
    pub b: InputMatrix,
    pub c: StateVector,
    pub rows: Vec<Row>,
}

impl Stage {
    /// A stage with zero cost, the given dynamics and no rows.
    pub fn new(a: StateMatrix, b: InputMatrix, c: StateVector) -> Self {
        Self {
            q_xx: StateMatrix::zeros(),
            q_ux: CrossMatrix::zeros(),
            q_uu: ControlMatrix::zeros(),
            q_x: StateVector::zeros(),
            q_u: ControlVector::zeros(),
            a,
            b,
            c,
            rows: Vec::new(),
        }
    }
}

/// The QP: N stages, the final cost and rows (on x_N; their `u` parts must be zero), the initial state
/// and optionally a fixed final state.
#[derive(Debug, Clone, PartialEq)]
pub struct OcpQp {
    pub stages: Vec<Stage>,
    pub final_xx: StateMatrix,
    pub final_x: StateVector,
    pub final_rows: Vec<Row>,
    pub initial: StateVector,
    pub terminal: Option<StateVector>,
}

/// Interior-point settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IpmSettings {
    /// Tolerance on the stationarity (relative to the largest multiplier, when that exceeds 1), the
    /// dynamics and row residuals and every complementarity product. Default 1e-9.
    pub tolerance: f64,
    /// Iterations. Default 60.
    pub max_iterations: u32,
    /// One step of iterative refinement per Newton direction once the mean complementarity gap is
    /// below this: the barrier weights of the active rows (λ/s) then grow large enough to cost
    /// digits. Default 1e-4.
    pub refine_below_gap: f64,
    /// When the iterations run out, the best iterate is still returned if its residual is below
    /// this (an inexact but useful QP step, as IPOPT's "acceptable" level). Default 1e-6.
    pub acceptable_tolerance: f64,
    /// Fraction of the step to the boundary. Default 0.995.
    pub boundary_fraction: f64,
    /// Weight ρ of the exact penalty ρ/2 |x_N − x̄_N|² added with a fixed final state: it leaves the
    /// solution unchanged and makes the free-final-state recursion well posed. Default 1e3.
    pub terminal_penalty: f64,
}

impl Default for IpmSettings {
    fn default() -> Self {
        Self {
            tolerance: 1e-9,
            max_iterations: 60,
            refine_below_gap: 1e-4,
            acceptable_tolerance: 1e-6,
            boundary_fraction: 0.995,
            terminal_penalty: 1e3,
        }
    }
}

/// The solution with its multipliers, in the convention L = cost + Σ πₖᵀ(Aₖxₖ + Bₖuₖ + cₖ − xₖ₊₁)
/// + νᵀ(x_N − x̄_N) − Σ λ·row.
#[derive(Debug, Clone, PartialEq)]
pub struct OcpSolution {
    pub x: Vec<StateVector>,
    pub u: Vec<ControlVector>,
    /// πₖ multiplies the dynamics from stage k to k + 1 (N entries).
    pub costate: Vec<StateVector>,
    /// ν, zero without a fixed final state.
    pub terminal_multiplier: StateVector,
    /// λ per row, stage by stage, the final rows last.
    pub row_multipliers: Vec<Vec<f64>>,
    /// The violation t of each row (zero for hard rows), in the same layout.
    pub elastic_slacks: Vec<Vec<f64>>,
    pub iterations: u32,
}

/// Why a QP was not solved.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RiccatiError {
    #[error("the Hessian is not positive definite on the dynamics' null space at stage {stage}")]
    Indefinite { stage: usize },
    #[error("the fixed final state is not reachable (singular terminal system)")]
    Unreachable,
    #[error(
        "the interior point did not converge in {iterations} iterations (residual {residual:.1e})"
    )]
    NotConverged { iterations: u32, residual: f64 },
}

/// A row's value at (x, u).
fn row_value(row: &Row, x: &StateVector, u: &ControlVector) -> f64 {
    row.constant + row.x.dot(x) + row.u.dot(u)
}

/// Solves `qp` from the zero trajectory.
pub fn solve(qp: &OcpQp, settings: &IpmSettings) -> Result<OcpSolution, RiccatiError> {
    match interior_point(qp, settings, None, None, 0.0)? {
        Outcome::Solved(solution) => Ok(solution),
        Outcome::Direction(_) => unreachable!("only a single step returns a direction"),
    }
}

/// One Newton step of the primal-dual barrier equations of a nonlinear program whose linearization
/// at the current point is `qp` (the QP's zero step is that point): the rows' slacks s and
/// multipliers λ are the program's own, and complementarity aims at sᵢλᵢ = `mu` (the barrier
/// parameter; Wächter & Biegler, "On the implementation of an interior-point filter line-search
/// algorithm for large-scale nonlinear programming", 2006, eq. 11). Rows must be hard.
/// `regularization` δ is added to the Hessian's diagonal at every free state (k > 0) and every
/// control (IPOPT's inertia correction), without copying the QP.
pub fn barrier_direction(
    qp: &OcpQp,
    settings: &IpmSettings,
    slacks: &[Vec<f64>],
    multipliers: &[Vec<f64>],
    mu: f64,
    regularization: f64,
) -> Result<BarrierDirection, RiccatiError> {
    let start = Start {
        slacks,
        multipliers,
    };
    match interior_point(qp, settings, Some(start), Some(mu), regularization)? {
        Outcome::Direction(d) => Ok(d),
        Outcome::Solved(_) => unreachable!("a single step never iterates to a solution"),
    }
}

/// The Newton step of [`barrier_direction`]: the primal step, the new equality multipliers (full
/// values, not increments), and the steps of the rows' slacks and multipliers.
#[derive(Debug, Clone, PartialEq)]
pub struct BarrierDirection {
    pub x: Vec<StateVector>,
    pub u: Vec<ControlVector>,
    pub costate: Vec<StateVector>,
    pub terminal_multiplier: StateVector,
    pub slack_step: Vec<Vec<f64>>,
    pub multiplier_step: Vec<Vec<f64>>,
}
