//! Numerical optimization, independent of any robot: convex QPs behind one interface (Clarabel), the
//! sparse SQP for nonlinear programs given as stage blocks, the stage-wise interior point whose Newton
//! systems are solved by a Riccati recursion (`ocp_qp`, its fixed-size block products in
//! `stage_kernels`), and trapezoidal collocation of the thesis's chapter-2 example.

pub mod collocation;
pub mod ocp_qp;
pub mod qp;
pub mod sqp;
mod stage_kernels;
