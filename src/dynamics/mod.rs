//! Vehicle dynamics: the quadrotor model (thesis §3.3) and its parameters.

pub mod quadrotor;

pub use quadrotor::QuadrotorParams;
