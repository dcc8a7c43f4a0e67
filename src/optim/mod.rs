//! Numerical optimization, independent of any robot: convex QPs behind one interface (Clarabel), the
//! SQP (one globalization behind a step trait; the Euclidean step for nonlinear programs given as
//! stage blocks), and trapezoidal collocation of the
//! thesis's chapter-2 example. (The stage-wise Riccati interior point, whose dimensions are the
//! quadrotor's, is `dmoc::ocp_qp`.)

pub mod collocation;
pub mod qp;
pub mod sqp;
