//! Vehicle dynamics: rigid bodies on SO(3) × R³, the Lie-group variational integrator (and RK4 for
//! comparison), and the quadrotor model (thesis §3.3).

pub mod controller;
pub mod lgvi;
pub mod quadrotor;
pub mod rigid_body;
pub mod sim;

pub use quadrotor::QuadrotorParams;
