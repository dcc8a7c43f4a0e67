//! The Lie-group variational integrator of Lee, Leok and McClamroch (thesis §1.8.3, eqs 1.92–1.96) for a
//! rigid body under configuration-dependent loads, and a classic RK4 of the same continuous equations
//! for comparison. The LGVI keeps the attitude on SO(3) to round-off and, without loads, conserves the
//! angular momentum exactly and the energy without drift.

use nalgebra::{Matrix3, Vector3};

use super::rigid_body::{BodyState, RigidBody, Wrench};
use crate::geometry::lie::{cay, hat};

/// The implicit attitude equation could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LgviError {
    #[error(
        "the implicit attitude equation did not converge in {iterations} Newton iterations (residual {residual:e})"
    )]
    NewtonFailed { iterations: u32, residual: f64 },
}

/// Step size and solver settings of the LGVI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LgviSettings {
    /// Time step h, s.
    pub step: f64,
    /// Newton tolerance on the implicit equation (units of angular impulse, N·m·s). Default 1e-15 × |g|.
    pub relative_tolerance: f64,
    /// Newton iteration limit. Default 30.
    pub max_iterations: u32,
}

impl LgviSettings {
    pub fn new(step: f64) -> Self {
        Self {
            step,
            relative_tolerance: 1e-15,
            max_iterations: 30,
        }
    }
}

/// The LGVI for one rigid body.
#[derive(Debug, Clone, Copy)]
pub struct Lgvi {
    pub body: RigidBody,
    pub settings: LgviSettings,
    /// The nonstandard inertia J_d = ½ tr(J) I − J.
    nonstandard_inertia: Matrix3<f64>,
}

impl Lgvi {
    pub fn new(body: RigidBody, settings: LgviSettings) -> Self {
        Self {
            body,
            settings,
            nonstandard_inertia: Matrix3::identity() * (body.inertia.trace() / 2.0) - body.inertia,
        }
    }

    /// Solves h (JΩ)^ + h²/2 M̂ = F J_d − J_d Fᵀ for the relative rotation F, written F = cay(2f), by Newton's
    /// method on g + g × f + f (fᵀ g) − 2 J f = 0 with g = h J Ω + h²/2 M.
    pub fn relative_rotation(&self, g: &Vector3<f64>) -> Result<Matrix3<f64>, LgviError> {
        let j = self.body.inertia;
        let two_j = j * 2.0;
        let mut f = two_j.try_inverse().map_or(Vector3::zeros(), |inv| inv * g);
        let tolerance = self.settings.relative_tolerance * g.norm().max(f64::MIN_POSITIVE);
        let mut residual = f64::INFINITY;
        for _ in 0..self.settings.max_iterations {
            let phi = g + g.cross(&f) + f * f.dot(g) - two_j * f;
            residual = phi.norm();
            if residual <= tolerance {
                return Ok(cay(&(f * 2.0)));
            }
            let jacobian = hat(g) + Matrix3::identity() * f.dot(g) + f * g.transpose() - two_j;
            let Some(delta) = jacobian.lu().solve(&phi) else {
                break;
            };
            f -= delta;
        }
        // Converged to round-off without meeting a tolerance tighter than the arithmetic allows.
        let phi = g + g.cross(&f) + f * f.dot(g) - two_j * f;
        if phi.norm() <= 1e3 * tolerance {
            return Ok(cay(&(f * 2.0)));
        }
        Err(LgviError::NewtonFailed {
            iterations: self.settings.max_iterations,
            residual: residual.min(phi.norm()),
        })
    }

    /// One step from `s`; `loads(world_from_body, position)` gives the wrench at a configuration
    /// (controls are held over the step).
    pub fn step(
        &self,
        s: &BodyState,
        loads: &impl Fn(&Matrix3<f64>, &Vector3<f64>) -> Wrench,
    ) -> Result<BodyState, LgviError> {
        let h = self.settings.step;
        let (m, j) = (self.body.mass, self.body.inertia);
        let now = loads(&s.world_from_body, &s.position);
        let g = j * s.angular_velocity * h + now.torque * (h * h / 2.0);
        let f = self.relative_rotation(&g)?;
        let world_from_body = s.world_from_body * f;
        let position = s.position + s.velocity * h + now.force * (h * h / (2.0 * m));
        let next = loads(&world_from_body, &position);
        let momentum = f.transpose() * (j * s.angular_velocity + now.torque * (h / 2.0))
            + next.torque * (h / 2.0);
        let angular_velocity = j.lu().solve(&momentum).unwrap_or(s.angular_velocity);
        let velocity = s.velocity + (now.force + next.force) * (h / (2.0 * m));
        Ok(BodyState {
            world_from_body,
            angular_velocity,
            position,
            velocity,
        })
    }

    /// The residual of the discrete attitude equation for a computed F (for verification).
    pub fn attitude_residual(&self, g: &Vector3<f64>, f: &Matrix3<f64>) -> f64 {
        (hat(g) - (f * self.nonstandard_inertia - self.nonstandard_inertia * f.transpose())).norm()
    }
}

/// Classic fourth-order Runge–Kutta on the same continuous equations (the attitude leaves SO(3)).
pub fn rk4_step(
    body: &RigidBody,
    inertia_inv: &Matrix3<f64>,
    s: &BodyState,
    h: f64,
    loads: &impl Fn(&Matrix3<f64>, &Vector3<f64>) -> Wrench,
) -> BodyState {
    let d =
        |x: &BodyState| body.derivative(x, &loads(&x.world_from_body, &x.position), inertia_inv);
    let k1 = d(s);
    let k2 = d(&s.add_scaled(&k1, h / 2.0));
    let k3 = d(&s.add_scaled(&k2, h / 2.0));
    let k4 = d(&s.add_scaled(&k3, h));
    s.add_scaled(&k1, h / 6.0)
        .add_scaled(&k2, h / 3.0)
        .add_scaled(&k3, h / 3.0)
        .add_scaled(&k4, h / 6.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The benchmark's tumbling body, also translating.
    fn tumbling_body() -> (RigidBody, BodyState) {
        let (body, mut s) = crate::dynamics::rigid_body::tumbling_body();
        s.velocity = Vector3::new(0.3, 0.0, 0.0);
        (body, s)
    }

    fn free(_: &Matrix3<f64>, _: &Vector3<f64>) -> Wrench {
        Wrench::default()
    }

    #[test]
    fn the_implicit_equation_is_solved_to_round_off() {
        let (body, s) = tumbling_body();
        let lgvi = Lgvi::new(body, LgviSettings::new(0.05));
        let g = body.inertia * s.angular_velocity * 0.05 + Vector3::new(0.01, -0.02, 0.03);
        let f = lgvi.relative_rotation(&g).expect("converges");
        assert!(
            lgvi.attitude_residual(&g, &f) < 1e-14,
            "{}",
            lgvi.attitude_residual(&g, &f)
        );
        assert!((f.transpose() * f - Matrix3::identity()).norm() < 1e-14);
    }

    #[test]
    fn torque_free_tumbling_conserves_momentum_and_stays_on_so3_while_rk4_drifts() {
        let (body, s0) = tumbling_body();
        let h = 0.05;
        let lgvi = Lgvi::new(body, LgviSettings::new(h));
        let inv = body.inertia.try_inverse().expect("invertible");
        let (e0, pi0) = (body.kinetic_energy(&s0), body.spatial_angular_momentum(&s0));
        let (mut a, mut b) = (s0, s0);
        let mut max_energy_lgvi: f64 = 0.0;
        let mut max_momentum_lgvi: f64 = 0.0;
        for _ in 0..20_000 {
            a = lgvi.step(&a, &free).expect("steps");
            b = rk4_step(&body, &inv, &b, h, &free);
            max_energy_lgvi = max_energy_lgvi.max(((body.kinetic_energy(&a) - e0) / e0).abs());
            max_momentum_lgvi =
                max_momentum_lgvi.max((body.spatial_angular_momentum(&a) - pi0).norm());
        }
        assert!(
            a.orthogonality_error() < 1e-12,
            "{}",
            a.orthogonality_error()
        );
        assert!(max_momentum_lgvi < 1e-11, "{max_momentum_lgvi}");
        assert!(
            max_energy_lgvi < 1e-2,
            "bounded energy error {max_energy_lgvi}"
        );
        assert!(
            b.orthogonality_error() > 1e-8,
            "RK4 leaves SO(3): {}",
            b.orthogonality_error()
        );
        // Free translation is exact.
        assert!((a.position - s0.velocity * (h * 20_000.0)).norm() < 1e-9);
    }

    #[test]
    fn free_fall_under_gravity_is_exact() {
        let body = RigidBody {
            mass: 0.5,
            inertia: Matrix3::from_diagonal(&Vector3::new(2.32e-3, 2.32e-3, 4.41e-3)),
        };
        let lgvi = Lgvi::new(body, LgviSettings::new(0.002));
        let gravity = |_: &Matrix3<f64>, _: &Vector3<f64>| Wrench {
            force: Vector3::new(0.0, 0.0, -9.81 * 0.5),
            torque: Vector3::zeros(),
        };
        let mut s = BodyState::at_rest(Vector3::new(0.0, 0.0, 10.0), Matrix3::identity());
        s.velocity = Vector3::new(1.0, 0.0, 2.0);
        for _ in 0..500 {
            s = lgvi.step(&s, &gravity).expect("steps");
        }
        let t = 1.0;
        let expected = Vector3::new(t, 0.0, 10.0 + 2.0 * t - 0.5 * 9.81 * t * t);
        assert!(
            (s.position - expected).norm() < 1e-10,
            "{}",
            (s.position - expected).norm()
        );
        assert!((s.velocity - Vector3::new(1.0, 0.0, 2.0 - 9.81 * t)).norm() < 1e-10);
    }
}
