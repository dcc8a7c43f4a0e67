//! Physical parameters of a '+'-configuration quadrotor (thesis §3.3) and the shipped presets.

use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

use super::rigid_body::RigidBody;

/// Standard gravity, m/s² (the world frame is z up: gravity is −G e3).
pub const G: f64 = 9.81;

/// Physical parameters of a quadrotor. Rotor i produces thrust `kt ωᵢ²` and reaction torque `km ωᵢ²`
/// with ωᵢ in rpm, as in the thesis's control matrix (eq 3.14).
#[derive(Debug, Clone, PartialEq)]
pub struct QuadrotorParams {
    /// Mass, kg.
    pub mass: f64,
    /// Principal moments of inertia (diagonal of J in the body frame), kg·m².
    pub inertia: Vector3<f64>,
    /// Distance from the centre of mass to each rotor axis, m.
    pub arm_length: f64,
    /// Thrust coefficient kt, N/rpm².
    pub thrust_coefficient: f64,
    /// Drag (reaction-torque) coefficient km, N·m/rpm².
    pub drag_coefficient: f64,
    /// Lowest commanded rotor speed, rpm.
    pub rotor_speed_min: f64,
    /// Highest rotor speed, rpm.
    pub rotor_speed_max: f64,
    /// Time constant of the first-order motor model, s; `None` for instantaneous motors.
    pub motor_time_constant: Option<f64>,
}

impl QuadrotorParams {
    /// Bitcraze Crazyflie 2.x: mass and inertia from Förster's system identification (ETH Zürich, 2015),
    /// thrust and drag coefficients as identified by Landry (MIT, 2015), 46 mm arms, motor speeds from
    /// idle (4070 rpm) to full PWM (21 702 rpm).
    pub fn crazyflie() -> Self {
        Self {
            mass: 0.027,
            inertia: Vector3::new(1.395e-5, 1.436e-5, 2.173e-5),
            arm_length: 0.046,
            thrust_coefficient: 3.16e-10,
            drag_coefficient: 7.94e-12,
            rotor_speed_min: 4070.0,
            rotor_speed_max: 21702.0,
            motor_time_constant: Some(0.05),
        }
    }

    /// AscTec Hummingbird as in the thesis's chapter 3 (§3.5).
    pub fn hummingbird() -> Self {
        Self {
            mass: 0.5,
            inertia: Vector3::new(2.32e-3, 2.32e-3, 4.41e-3),
            arm_length: 0.171,
            thrust_coefficient: 6.107e-8,
            drag_coefficient: 2.7207e-9,
            rotor_speed_min: 1200.0,
            rotor_speed_max: 7800.0,
            motor_time_constant: None,
        }
    }

    /// A preset by its mission-file name.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "crazyflie" => Some(Self::crazyflie()),
            "hummingbird" => Some(Self::hummingbird()),
            _ => None,
        }
    }

    /// Names accepted by [`QuadrotorParams::preset`].
    pub const PRESETS: [&'static str; 2] = ["crazyflie", "hummingbird"];

    /// Weight m g, N.
    pub fn weight(&self) -> f64 {
        self.mass * G
    }

    /// Total thrust with every rotor at full speed, N.
    pub fn max_thrust(&self) -> f64 {
        4.0 * self.thrust_coefficient * self.rotor_speed_max * self.rotor_speed_max
    }

    /// The control matrix of eq 3.14 (mapped to z up, see [`QuadrotorParams::wrench_from_squared_speeds`]).
    pub fn control_matrix(&self) -> Matrix4<f64> {
        let (kt, km, l) = (
            self.thrust_coefficient,
            self.drag_coefficient,
            self.arm_length,
        );
        Matrix4::new(
            kt,
            kt,
            kt,
            kt, //
            0.0,
            -l * kt,
            0.0,
            l * kt, //
            -l * kt,
            0.0,
            l * kt,
            0.0, //
            km,
            -km,
            km,
            -km,
        )
    }

    /// (thrust F, body torques τx, τy, τz) from squared rotor speeds u (rpm²): F = kt Σu,
    /// τx = l kt (u4 − u2), τy = l kt (u3 − u1), τz = km (u1 − u2 + u3 − u4).
    ///
    /// Frames: the thesis writes the quadrotor z down (NED, thrust along −b3). kestrel's body frame is
    /// x forward, z up along the thrust, with rotor 1 on +x, 2 on −y, 3 on −x and 4 on +y, and the world
    /// z up with gravity −9.81 e3. The thesis's equations map over by flipping the y and z body axes
    /// (a rotation by π about x): thrust becomes +F b3, gravity −m g e3, and eq 3.14 becomes this matrix.
    pub fn wrench_from_squared_speeds(&self, u: &Vector4<f64>) -> Vector4<f64> {
        self.control_matrix() * u
    }

    /// The squared rotor speeds producing (F, τ), unsaturated (the control matrix is invertible for
    /// positive coefficients).
    pub fn squared_speeds_for(&self, wrench: &Vector4<f64>) -> Vector4<f64> {
        let (kt, km, l) = (
            self.thrust_coefficient,
            self.drag_coefficient,
            self.arm_length,
        );
        let (f, tx, ty, tz) = (wrench[0], wrench[1], wrench[2], wrench[3]);
        // Closed-form inverse of the control matrix.
        let a = f / (4.0 * kt);
        let b = tz / (4.0 * km);
        Vector4::new(
            a - ty / (2.0 * l * kt) + b,
            a - tx / (2.0 * l * kt) - b,
            a + ty / (2.0 * l * kt) + b,
            a + tx / (2.0 * l * kt) - b,
        )
    }

    /// Squared speed limits (rpm²).
    pub fn squared_speed_limits(&self) -> (f64, f64) {
        (
            self.rotor_speed_min * self.rotor_speed_min,
            self.rotor_speed_max * self.rotor_speed_max,
        )
    }

    /// Squared rotor speed at hover, rpm².
    pub fn hover_squared_speed(&self) -> f64 {
        self.weight() / (4.0 * self.thrust_coefficient)
    }

    /// The rigid body of the vehicle.
    pub fn rigid_body(&self) -> RigidBody {
        RigidBody {
            mass: self.mass,
            inertia: Matrix3::from_diagonal(&self.inertia),
        }
    }

    /// Every physical inconsistency, as (parameter, problem) pairs; empty when the vehicle can fly.
    pub fn problems(&self) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.mass) {
            out.push((
                "mass",
                format!("mass must be positive, got {} kg", self.mass),
            ));
        }
        if !(0..3).all(|i| positive(self.inertia[i])) {
            out.push((
                "inertia",
                format!(
                    "every principal moment of inertia must be positive, got [{}, {}, {}] kg·m²",
                    self.inertia.x, self.inertia.y, self.inertia.z
                ),
            ));
        } else {
            let j = self.inertia;
            if j.x + j.y < j.z || j.y + j.z < j.x || j.z + j.x < j.y {
                out.push((
                    "inertia",
                    "the principal moments violate the triangle inequality (no rigid body has them)".to_string(),
                ));
            }
        }
        if !positive(self.arm_length) {
            out.push((
                "arm_length",
                format!("arm length must be positive, got {} m", self.arm_length),
            ));
        }
        if !positive(self.thrust_coefficient) {
            out.push((
                "thrust_coefficient",
                "the thrust coefficient must be positive".to_string(),
            ));
        }
        if !positive(self.drag_coefficient) {
            out.push((
                "drag_coefficient",
                "the drag coefficient must be positive".to_string(),
            ));
        }
        let speeds_ordered = self.rotor_speed_min.is_finite()
            && self.rotor_speed_min >= 0.0
            && positive(self.rotor_speed_max)
            && self.rotor_speed_min < self.rotor_speed_max;
        if !speeds_ordered {
            out.push((
                "rotor_speed",
                format!(
                    "rotor speeds must satisfy 0 ≤ min < max, got [{}, {}] rpm",
                    self.rotor_speed_min, self.rotor_speed_max
                ),
            ));
        }
        if let Some(tau) = self.motor_time_constant
            && !(tau.is_finite() && tau >= 0.0)
        {
            out.push((
                "motor_time_constant",
                "the motor time constant must be non-negative".to_string(),
            ));
        }
        if out.is_empty() && self.max_thrust() <= self.weight() {
            out.push((
                "thrust_coefficient",
                format!(
                    "maximum thrust {:.4} N does not exceed the weight {:.4} N: the vehicle cannot lift off",
                    self.max_thrust(),
                    self.weight()
                ),
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_can_hover_with_margin() {
        for name in QuadrotorParams::PRESETS {
            let p = QuadrotorParams::preset(name).expect("preset");
            assert!(p.problems().is_empty(), "{name}: {:?}", p.problems());
            assert!(
                p.max_thrust() > 1.5 * p.weight(),
                "{name} thrust-to-weight too low"
            );
        }
    }

    #[test]
    fn hummingbird_hover_control_matches_the_dmoc_benchmark() {
        let p = QuadrotorParams::hummingbird();
        let hover_sq_speed = p.weight() / (4.0 * p.thrust_coefficient);
        assert!((hover_sq_speed * 1e-7 - 2.008).abs() < 1e-3);
    }

    #[test]
    fn control_matrix_and_its_inverse_agree() {
        for p in [QuadrotorParams::crazyflie(), QuadrotorParams::hummingbird()] {
            let u = Vector4::new(1.1, 0.9, 1.05, 0.97) * p.hover_squared_speed();
            let w = p.wrench_from_squared_speeds(&u);
            let back = p.squared_speeds_for(&w);
            assert!(((back - u).norm() / u.norm()) < 1e-12);
            let inv = p.control_matrix().try_inverse().expect("invertible");
            assert!(((inv * w - u).norm() / u.norm()) < 1e-9);
        }
        let p = QuadrotorParams::hummingbird();
        let hover = Vector4::repeat(p.hover_squared_speed());
        let w = p.wrench_from_squared_speeds(&hover);
        assert!((w[0] - p.weight()).abs() < 1e-12 && w.fixed_rows::<3>(1).norm() < 1e-12);
        // Speeding up rotor 4 (on +y) rolls the vehicle about +x, as the DMOC transcription says.
        let mut u = hover;
        u[3] *= 1.1;
        assert!(p.wrench_from_squared_speeds(&u)[1] > 0.0);
    }

    #[test]
    fn weak_motors_are_reported() {
        let mut p = QuadrotorParams::hummingbird();
        p.rotor_speed_max = 2000.0;
        assert!(p.problems().iter().any(|(k, _)| *k == "thrust_coefficient"));
    }
}
