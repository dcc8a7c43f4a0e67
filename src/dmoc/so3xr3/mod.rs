//! DMOC on SO(3) × R³ with the Cayley map — the `so3xr3` transcription of the chapter-3 benchmark
//! (discrete Lagrange–d'Alembert–Pontryagin equations as equality constraints). This module holds the
//! problem, its trajectory variables, their residuals in the 9-entry form with exact derivatives (the
//! nonlinear program [`So3xr3Nlp`] for the sparse SQP of [`crate::optim::sqp`]), the re-simulation and the
//! flight check; [`super::on_group`] solves the same problem with the attitude on the group.
//!
//! Nodes k = 0…N carry R_k, p_k, ω_k (body angular velocity on the interval before k) and v_k (world
//! velocity); controls u_k, k < N, are the four squared rotor speeds scaled by 1e-7. Per step, 18
//! equations: the discrete Euler–Poincaré equation multiplied by J⁻¹ (3), R_{k+1} = R_k cay(h ω_{k+1})
//! (9), the velocity update (3) and p_{k+1} = p_k + h v_{k+1} (3).

use nalgebra::{DMatrix, Matrix3, Vector3, Vector4};

use crate::dmoc::objective::Objective;
use crate::dynamics::controller::Reference;
use crate::dynamics::quadrotor::{G, QuadrotorParams};
use crate::dynamics::sim::{SimSettings, Vehicle};
use crate::geometry::lie::{cay, dcay_inv, hat, vee};
use crate::geometry::shapes::Shape;
use crate::optim::sqp::{HessianBlock, Nlp};

mod derivatives;
mod flight;
mod nlp;

pub use nlp::So3xr3Nlp;

/// Scale of the controls: u = 1e-7 × squared rotor speed (rpm²), so hover is about 2.
pub const CONTROL_SCALE: f64 = 1e7;

/// A box or cylinder obstacle: sd(p_k) ≥ `margin` at the interior nodes, with sd the exact signed
/// distance to `shape` ([`Shape::signed_distance_gradient`]: C¹ outside the shape, where the row can
/// be active).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeObstacle {
    pub shape: Shape,
    /// m (the vehicle's safety radius).
    pub margin: f64,
}

/// A spherical obstacle of the transcription, |p_k − c|² ≥ r².
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereObstacle {
    pub center: Vector3<f64>,
    pub radius: f64,
}

/// A ball node `node` (1 ≤ node < N) must stay in, |p_node − c|² ≤ r²: a corridor around a planned
/// path is a chain of balls of free space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorridorBall {
    pub node: usize,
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
    /// Balls the interior nodes must stay in (empty: no corridor).
    pub corridor: Vec<CorridorBall>,
    /// Boxes and cylinders, kept away from the interior nodes through their exact signed distance
    /// (solved on the group only; the flat form and `--qp clarabel` take spheres).
    pub shaped: Vec<ShapeObstacle>,
}

/// Values of every variable.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteTrajectory {
    pub rotation: Vec<Matrix3<f64>>,
    pub position: Vec<Vector3<f64>>,
    pub angular_velocity: Vec<Vector3<f64>>,
    pub velocity: Vec<Vector3<f64>>,
    /// N controls (scaled squared speeds).
    pub controls: Vec<Vector4<f64>>,
}

/// Index of each variable in the flat vector: node k's R (9, column-major), p, ω, v at 18k…18k+17, then
/// the controls at 18(N + 1) + 4k.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VariableLayout {
    pub phases: usize,
}

impl VariableLayout {
    /// R_k entry (row i, column j).
    pub fn rotation(&self, k: usize, i: usize, j: usize) -> usize {
        18 * k + 3 * j + i
    }
    pub fn position(&self, k: usize) -> usize {
        18 * k + 9
    }
    pub fn angular_velocity(&self, k: usize) -> usize {
        18 * k + 12
    }
    pub fn velocity(&self, k: usize) -> usize {
        18 * k + 15
    }
    pub fn control(&self, k: usize) -> usize {
        18 * (self.phases + 1) + 4 * k
    }
    pub fn len(&self) -> usize {
        self.control(self.phases)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The trajectory as a flat vector.
    pub fn flatten(&self, x: &DiscreteTrajectory) -> Vec<f64> {
        let mut z = vec![0.0; self.len()];
        for k in 0..=self.phases {
            for j in 0..3 {
                for i in 0..3 {
                    z[self.rotation(k, i, j)] = x.rotation[k][(i, j)];
                }
                z[self.position(k) + j] = x.position[k][j];
                z[self.angular_velocity(k) + j] = x.angular_velocity[k][j];
                z[self.velocity(k) + j] = x.velocity[k][j];
            }
        }
        for k in 0..self.phases {
            for i in 0..4 {
                z[self.control(k) + i] = x.controls[k][i];
            }
        }
        z
    }

    /// The inverse of [`VariableLayout::flatten`].
    pub fn unflatten(&self, z: &[f64]) -> DiscreteTrajectory {
        let v3 = |o: usize| Vector3::new(z[o], z[o + 1], z[o + 2]);
        DiscreteTrajectory {
            rotation: (0..=self.phases)
                .map(|k| Matrix3::from_fn(|i, j| z[self.rotation(k, i, j)]))
                .collect(),
            position: (0..=self.phases).map(|k| v3(self.position(k))).collect(),
            angular_velocity: (0..=self.phases)
                .map(|k| v3(self.angular_velocity(k)))
                .collect(),
            velocity: (0..=self.phases).map(|k| v3(self.velocity(k))).collect(),
            controls: (0..self.phases)
                .map(|k| Vector4::from_fn(|i, _| z[self.control(k) + i]))
                .collect(),
        }
    }
}

/// ∂/∂x and ∂/∂y of g(x, y) = dcay⁻¹(x)ᵀ y = y + ½ x × y + ¼ x (xᵀy).
pub(super) fn dcay_inv_t_partials(
    x: &Vector3<f64>,
    y: &Vector3<f64>,
) -> (Matrix3<f64>, Matrix3<f64>) {
    let dx = -hat(y) * 0.5 + (x * y.transpose() + Matrix3::identity() * x.dot(y)) * 0.25;
    let dy = Matrix3::identity() + hat(x) * 0.5 + x * x.transpose() * 0.25;
    (dx, dy)
}

/// Hessian of μᵀ(Jω + σ (h/2) ω×Jω + (h²/4) ω ωᵀJω) in ω: σ = +1 for dcay⁻¹(hω)ᵀJω, −1 for
/// dcay⁻¹(−hω)ᵀJω (the two momenta of the discrete Euler–Poincaré equation).
pub(super) fn momentum_hessian(
    mu: &Vector3<f64>,
    w: &Vector3<f64>,
    j: &Matrix3<f64>,
    h: f64,
    sigma: f64,
) -> Matrix3<f64> {
    // μ·(ω × Jω) = ωᵀAω with A = −μ̂J.
    let a = -hat(mu) * j;
    let jw = j * w;
    (a + a.transpose()) * (sigma * h / 2.0)
        + (mu * jw.transpose() + jw * mu.transpose() + j * mu.dot(w)) * (h * h / 2.0)
}

/// What flying an optimized trajectory in the simulator showed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FlownCheck {
    /// Largest distance between the vehicle and the reference, m.
    pub max_tracking_error_m: f64,
    /// Distance to the goal 2 s after the end, m.
    pub final_error_m: f64,
    /// Smallest distance from the vehicle's centre to an obstacle's surface, m (negative: inside).
    pub min_clearance_m: f64,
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
            corridor: Vec::new(),
            shaped: Vec::new(),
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
            inequalities: (self.obstacles.len() + self.shaped.len()) * (n - 1)
                + self.corridor.len(),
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

    /// Control energy h Σ |u_k|².
    pub fn energy(&self, x: &DiscreteTrajectory) -> f64 {
        self.step() * x.controls.iter().map(|u| u.norm_squared()).sum::<f64>()
    }

    /// Angular-velocity objective h Σ |ω_k|².
    pub fn angular_velocity_cost(&self, x: &DiscreteTrajectory) -> f64 {
        self.step()
            * x.angular_velocity
                .iter()
                .map(|w| w.norm_squared())
                .sum::<f64>()
    }

    /// The objective `which` at x.
    pub fn objective(&self, x: &DiscreteTrajectory, which: Objective) -> f64 {
        match which {
            Objective::Energy => self.energy(x),
            Objective::Angvel => self.angular_velocity_cost(x),
        }
    }

    /// The initial guess of the benchmark: the straight line at constant velocity, identity attitude,
    /// hover controls.
    pub fn initial_guess(&self) -> DiscreteTrajectory {
        let n = self.phases;
        let hover = self.vehicle.hover_squared_speed() / CONTROL_SCALE;
        let velocity = (self.goal - self.start) / self.duration;
        DiscreteTrajectory {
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
