//! DMOC on SO(3) × R³ with the Cayley map — the `so3xr3` transcription of the chapter-3 benchmark
//! (discrete Lagrange–d'Alembert–Pontryagin equations as equality constraints). This module holds the
//! problem, its trajectory variables and their residuals; the SQP that solves it is still to come.
//!
//! Nodes k = 0…N carry R_k, p_k, ω_k (body angular velocity on the interval before k) and v_k (world
//! velocity); controls u_k, k < N, are the four squared rotor speeds scaled by 1e-7. Per step, 18
//! equations: the discrete Euler–Poincaré equation multiplied by J⁻¹ (3), R_{k+1} = R_k cay(h ω_{k+1})
//! (9), the velocity update (3) and p_{k+1} = p_k + h v_{k+1} (3).

use nalgebra::{Matrix3, Vector3, Vector4};

use crate::dynamics::quadrotor::{G, QuadrotorParams};
use crate::geometry::lie::{cay, dcay_inv, vee};

/// Scale of the controls: u = 1e-7 × squared rotor speed (rpm²), so hover is about 2.
pub const CONTROL_SCALE: f64 = 1e7;

/// A spherical obstacle of the transcription, |p_k − c|² ≥ r².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereObstacle {
    pub center: Vector3<f64>,
    pub radius: f64,
}

/// The rest-to-rest problem.
#[derive(Debug, Clone, PartialEq)]
pub struct So3xr3Problem {
    pub vehicle: QuadrotorParams,
    /// Phases N.
    pub phases: usize,
    /// Final time T, s.
    pub duration: f64,
    pub start: Vector3<f64>,
    pub goal: Vector3<f64>,
    pub obstacles: Vec<SphereObstacle>,
}

/// Values of every variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub rotation: Vec<Matrix3<f64>>,
    pub position: Vec<Vector3<f64>>,
    pub angular_velocity: Vec<Vector3<f64>>,
    pub velocity: Vec<Vector3<f64>>,
    /// N controls (scaled squared speeds).
    pub controls: Vec<Vector4<f64>>,
}

/// Sizes of the nonlinear program.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dimensions {
    pub variables: usize,
    pub equalities: usize,
    pub inequalities: usize,
    pub bounds: usize,
}

impl So3xr3Problem {
    /// The chapter-3 scenario: Hummingbird, N = 100, T = 5.8 s, (0,0,0) → (9,9,10), two spheres.
    pub fn chapter3() -> Self {
        Self {
            vehicle: QuadrotorParams::hummingbird(),
            phases: 100,
            duration: 5.8,
            start: Vector3::zeros(),
            goal: Vector3::new(9.0, 9.0, 10.0),
            obstacles: vec![
                SphereObstacle {
                    center: Vector3::new(3.3, 2.7, 3.4),
                    radius: 1.5,
                },
                SphereObstacle {
                    center: Vector3::new(5.7, 6.3, 6.6),
                    radius: 1.5,
                },
            ],
        }
    }

    pub fn step(&self) -> f64 {
        self.duration / self.phases as f64
    }

    pub fn dimensions(&self) -> Dimensions {
        let n = self.phases;
        Dimensions {
            variables: 18 * (n + 1) + 4 * n,
            equalities: 18 * n + 18 + 12,
            inequalities: self.obstacles.len() * (n - 1),
            bounds: 4 * n,
        }
    }

    /// Control bounds (scaled): the rotor-speed limits squared.
    pub fn control_bounds(&self) -> (f64, f64) {
        let (lo, hi) = self.vehicle.squared_speed_limits();
        (lo / CONTROL_SCALE, hi / CONTROL_SCALE)
    }

    /// Thrust and body torques of scaled control u.
    fn wrench(&self, u: &Vector4<f64>) -> (f64, Vector3<f64>) {
        let w = self
            .vehicle
            .wrench_from_squared_speeds(&(u * CONTROL_SCALE));
        (w[0], Vector3::new(w[1], w[2], w[3]))
    }

    /// Every equality residual, in order: the 18 per step, the initial state (18), then the final
    /// position, angular velocity, velocity and attitude (vee of the skew part of R_N: 3 equations, not
    /// 9, which would make the constraints rank-deficient).
    pub fn equality_residuals(&self, x: &Trajectory) -> Vec<f64> {
        let h = self.step();
        let m = self.vehicle.mass;
        let j = Matrix3::from_diagonal(&self.vehicle.inertia);
        let j_inv = Matrix3::from_diagonal(&self.vehicle.inertia.map(|v| 1.0 / v));
        let mut r = Vec::with_capacity(self.dimensions().equalities);
        for k in 0..self.phases {
            let (w0, w1) = (x.angular_velocity[k], x.angular_velocity[k + 1]);
            let (thrust, torque) = self.wrench(&x.controls[k]);
            let momentum = dcay_inv(&(w1 * h)).transpose() * (j * w1)
                - dcay_inv(&(-w0 * h)).transpose() * (j * w0)
                - torque * h;
            r.extend((j_inv * momentum).iter());
            let rot = x.rotation[k + 1] - x.rotation[k] * cay(&(w1 * h));
            r.extend(rot.iter());
            let dv = x.velocity[k + 1]
                - x.velocity[k]
                - (x.rotation[k].column(2) * thrust - Vector3::z() * (m * G)) * (h / m);
            r.extend(dv.iter());
            let dp = x.position[k + 1] - x.position[k] - x.velocity[k + 1] * h;
            r.extend(dp.iter());
        }
        r.extend((x.rotation[0] - Matrix3::identity()).iter());
        r.extend((x.position[0] - self.start).iter());
        r.extend(x.angular_velocity[0].iter());
        r.extend(x.velocity[0].iter());
        let n = self.phases;
        r.extend((x.position[n] - self.goal).iter());
        r.extend(x.angular_velocity[n].iter());
        r.extend(x.velocity[n].iter());
        r.extend(vee(&x.rotation[n]).iter());
        r
    }

    /// |p_k − c|² − r² at the interior nodes, per obstacle (≥ 0 when feasible).
    pub fn obstacle_margins(&self, x: &Trajectory) -> Vec<f64> {
        (1..self.phases)
            .flat_map(|k| {
                self.obstacles
                    .iter()
                    .map(move |o| (x.position[k] - o.center).norm_squared() - o.radius * o.radius)
            })
            .collect()
    }

    /// Control energy h Σ |u_k|².
    pub fn energy(&self, x: &Trajectory) -> f64 {
        self.step() * x.controls.iter().map(|u| u.norm_squared()).sum::<f64>()
    }

    /// Angular-velocity objective h Σ |ω_k|².
    pub fn angular_velocity_cost(&self, x: &Trajectory) -> f64 {
        self.step()
            * x.angular_velocity
                .iter()
                .map(|w| w.norm_squared())
                .sum::<f64>()
    }

    /// The initial guess of the benchmark: the straight line at constant velocity, identity attitude,
    /// hover controls.
    pub fn initial_guess(&self) -> Trajectory {
        let n = self.phases;
        let hover = self.vehicle.hover_squared_speed() / CONTROL_SCALE;
        let velocity = (self.goal - self.start) / self.duration;
        Trajectory {
            rotation: vec![Matrix3::identity(); n + 1],
            position: (0..=n)
                .map(|k| self.start + (self.goal - self.start) * (k as f64 / n as f64))
                .collect(),
            angular_velocity: vec![Vector3::zeros(); n + 1],
            velocity: vec![velocity; n + 1],
            controls: vec![Vector4::repeat(hover); n],
        }
    }
}
