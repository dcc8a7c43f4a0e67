//! Rigid-body state and the continuous equations of motion on SO(3) × R³ (thesis §1.8): world-frame
//! position and velocity, body-frame angular velocity, `world_from_body` attitude.

use nalgebra::{Matrix3, Vector3};

use crate::geometry::lie::hat;

/// Mass properties of a rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// kg.
    pub mass: f64,
    /// Inertia about the centre of mass in the body frame, kg·m².
    pub inertia: Matrix3<f64>,
}

/// The state of a rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Attitude: maps body-frame vectors to the world frame.
    pub world_from_body: Matrix3<f64>,
    /// Angular velocity in the body frame, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Position of the centre of mass in the world frame, m.
    pub position: Vector3<f64>,
    /// Velocity in the world frame, m/s.
    pub velocity: Vector3<f64>,
}

/// External loads at a configuration: force in the world frame (N), torque in the body frame (N·m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    pub force: Vector3<f64>,
    pub torque: Vector3<f64>,
}

impl RigidBody {
    /// Kinetic energy ½ Ωᵀ J Ω + ½ m |v|², J.
    pub fn kinetic_energy(&self, s: &BodyState) -> f64 {
        0.5 * s.angular_velocity.dot(&(self.inertia * s.angular_velocity))
            + 0.5 * self.mass * s.velocity.norm_squared()
    }

    /// Angular momentum about the centre of mass in the world frame, R J Ω, conserved without torque.
    pub fn spatial_angular_momentum(&self, s: &BodyState) -> Vector3<f64> {
        s.world_from_body * (self.inertia * s.angular_velocity)
    }

    /// Time derivative of the state under `wrench` (Ṙ = R Ω̂, J Ω̇ = J Ω × Ω + M, ẋ = v, m v̇ = f).
    pub fn derivative(
        &self,
        s: &BodyState,
        wrench: &Wrench,
        inertia_inv: &Matrix3<f64>,
    ) -> BodyState {
        let jw = self.inertia * s.angular_velocity;
        BodyState {
            world_from_body: s.world_from_body * hat(&s.angular_velocity),
            angular_velocity: inertia_inv * (jw.cross(&s.angular_velocity) + wrench.torque),
            position: s.velocity,
            velocity: wrench.force / self.mass,
        }
    }
}

impl BodyState {
    /// At rest at `position` with attitude `world_from_body`.
    pub fn at_rest(position: Vector3<f64>, world_from_body: Matrix3<f64>) -> Self {
        Self {
            world_from_body,
            angular_velocity: Vector3::zeros(),
            position,
            velocity: Vector3::zeros(),
        }
    }

    /// ‖RᵀR − I‖ (Frobenius): how far the attitude has left SO(3).
    pub fn orthogonality_error(&self) -> f64 {
        (self.world_from_body.transpose() * self.world_from_body - Matrix3::identity()).norm()
    }

    /// `self + k · d` componentwise (for Runge–Kutta stages; leaves SO(3)).
    pub fn add_scaled(&self, d: &BodyState, k: f64) -> BodyState {
        BodyState {
            world_from_body: self.world_from_body + d.world_from_body * k,
            angular_velocity: self.angular_velocity + d.angular_velocity * k,
            position: self.position + d.position * k,
            velocity: self.velocity + d.velocity * k,
        }
    }
}

/// The LGVI benchmark's body (`kestrel bench lgvi`): J = diag(1, 2.8, 3.2) kg·m², spun near its unstable intermediate axis.
pub fn tumbling_body() -> (RigidBody, BodyState) {
    let body = RigidBody {
        mass: 1.0,
        inertia: Matrix3::from_diagonal(&Vector3::new(1.0, 2.8, 3.2)),
    };
    let s = BodyState {
        world_from_body: Matrix3::identity(),
        angular_velocity: Vector3::new(0.1, 2.0, 0.1),
        position: Vector3::zeros(),
        velocity: Vector3::zeros(),
    };
    (body, s)
}
