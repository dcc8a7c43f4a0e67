//! Discrete mechanics and optimal control of the quadrotor (thesis ch. 3): the problem and its
//! transcriptions, the SQP that keeps the attitude on the Lie group (the solver `kestrel run` uses:
//! a segment → `on_group` → `ocp_qp`), the free final time, executive segments, and the
//! settings of `[planner.dmoc]`.
//!
//! - `so3xr3`: the problem, its trajectory variables and the 9-entry form's residuals (the NLP that
//!   `optim::sqp` solves with Clarabel); re-simulation and the flight check.
//! - `on_group`: the same problem with R ← R cay(δ), stage-wise QPs for `ocp_qp`; `on_group::se3`
//!   the thesis's SE(3) transcription (eqs 3.30–3.31).
//! - `free_time`: the final time optimized in an outer golden-section search (eq 3.24).
//! - `segment`: one executive segment along a BiTRRT path, kept in balls of free space.
//! - `ocp_qp`: the stage-wise QPs of the program on the group — 12 states, 4 rotor controls —
//!   by an interior point whose Newton systems are one Riccati recursion (`stage_kernels` holds its
//!   fixed-size block products).

pub mod free_time;
pub mod objective;
pub mod ocp_qp;
pub mod on_group;
pub mod segment;
pub mod settings;
pub mod so3xr3;
mod stage_kernels;

pub use objective::Objective;
pub use settings::{DmocSettings, Transcription};
