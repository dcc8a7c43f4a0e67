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

/// ∂cay(x)/∂x_m for m = 0, 1, 2.
fn dcay_dx(x: &Vector3<f64>) -> [Matrix3<f64>; 3] {
    let n = 4.0 + x.norm_squared();
    let alpha = 4.0 / n;
    let xh = hat(x);
    let base = xh + xh * xh * 0.5;
    std::array::from_fn(|m| {
        let e = hat(&Vector3::ith(m, 1.0));
        base * (-8.0 * x[m] / (n * n)) + (e + (e * xh + xh * e) * 0.5) * alpha
    })
}

/// ∂²cay(x)/∂x_m∂x_n, from cay(x) = I + α(x)(x̂ + x̂²/2) with α = 4/(4 + |x|²).
fn dcay_dxdx(x: &Vector3<f64>) -> [[Matrix3<f64>; 3]; 3] {
    let s = 4.0 + x.norm_squared();
    let alpha = 4.0 / s;
    let xh = hat(x);
    let base = xh + xh * xh * 0.5;
    let e: [Matrix3<f64>; 3] = std::array::from_fn(|m| hat(&Vector3::ith(m, 1.0)));
    let d_alpha = |m: usize| -8.0 * x[m] / (s * s);
    let first = |m: usize| e[m] + (e[m] * xh + xh * e[m]) * 0.5;
    std::array::from_fn(|m| {
        std::array::from_fn(|n| {
            let dd_alpha =
                -8.0 * f64::from(u8::from(m == n)) / (s * s) + 32.0 * x[m] * x[n] / (s * s * s);
            base * dd_alpha
                + first(n) * d_alpha(m)
                + first(m) * d_alpha(n)
                + (e[m] * e[n] + e[n] * e[m]) * (0.5 * alpha)
        })
    })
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

    /// Every equality residual, in order: the 18 per step, the initial state (18), then the final
    /// position, angular velocity, velocity and attitude (vee of the skew part of R_N: 3 equations, not
    /// 9, which would make the constraints rank-deficient).
    pub fn equality_residuals(&self, x: &DiscreteTrajectory) -> Vec<f64> {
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

    /// The Jacobian of [`So3xr3Problem::equality_residuals`] as (row, column, value) triplets, exact and
    /// analytic, in the variable order of [`VariableLayout`]. The structure (which triplets, in which order)
    /// does not depend on `x`: structural zeros are kept, so a solver can update values in place.
    pub fn equality_jacobian(&self, x: &DiscreteTrajectory) -> Vec<(usize, usize, f64)> {
        let h = self.step();
        let m = self.vehicle.mass;
        let j = Matrix3::from_diagonal(&self.vehicle.inertia);
        let j_inv = Matrix3::from_diagonal(&self.vehicle.inertia.map(|v| 1.0 / v));
        let lay = VariableLayout {
            phases: self.phases,
        };
        let (kt, km, l) = (
            self.vehicle.thrust_coefficient,
            self.vehicle.drag_coefficient,
            self.vehicle.arm_length,
        );
        // ∂τ/∂u and ∂F/∂u in scaled units.
        let s = CONTROL_SCALE;
        let dtau = nalgebra::Matrix3x4::new(
            0.0,
            -l * kt * s,
            0.0,
            l * kt * s, //
            -l * kt * s,
            0.0,
            l * kt * s,
            0.0, //
            km * s,
            -km * s,
            km * s,
            -km * s,
        );
        let df = kt * s;
        let mut t: Vec<(usize, usize, f64)> = Vec::new();
        let block = |t: &mut Vec<(usize, usize, f64)>,
                     row: usize,
                     col: usize,
                     b: &dyn Fn(usize, usize) -> f64,
                     rows: usize,
                     cols: usize| {
            for a in 0..rows {
                for c in 0..cols {
                    t.push((row + a, col + c, b(a, c)));
                }
            }
        };
        for k in 0..self.phases {
            let base = 18 * k;
            let (w0, w1) = (x.angular_velocity[k], x.angular_velocity[k + 1]);
            // Momentum (rows base..base+3).
            let (ax, ay) = dcay_inv_t_partials(&(w1 * h), &(j * w1));
            let d_w1 = j_inv * (ax * h + ay * j);
            let (bx, by) = dcay_inv_t_partials(&(-w0 * h), &(j * w0));
            let d_w0 = j_inv * (-(bx * -h + by * j));
            let d_u = j_inv * dtau * -h;
            block(
                &mut t,
                base,
                lay.angular_velocity(k + 1),
                &|a, c| d_w1[(a, c)],
                3,
                3,
            );
            block(
                &mut t,
                base,
                lay.angular_velocity(k),
                &|a, c| d_w0[(a, c)],
                3,
                3,
            );
            block(&mut t, base, lay.control(k), &|a, c| d_u[(a, c)], 3, 4);
            // Rotation (rows base+3..base+12, column-major entries of R_{k+1} − R_k C).
            let c_mat = cay(&(w1 * h));
            let dc = dcay_dx(&(w1 * h));
            let rk = x.rotation[k];
            for col in 0..3 {
                for row in 0..3 {
                    let r = base + 3 + 3 * col + row;
                    t.push((r, lay.rotation(k + 1, row, col), 1.0));
                    for q in 0..3 {
                        t.push((r, lay.rotation(k, row, q), -c_mat[(q, col)]));
                    }
                    for (mm, d) in dc.iter().enumerate() {
                        t.push((
                            r,
                            lay.angular_velocity(k + 1) + mm,
                            -(rk * d)[(row, col)] * h,
                        ));
                    }
                }
            }
            // Velocity (rows base+12..base+15).
            let (thrust, _) = self.wrench(&x.controls[k]);
            for i in 0..3 {
                let r = base + 12 + i;
                t.push((r, lay.velocity(k + 1) + i, 1.0));
                t.push((r, lay.velocity(k) + i, -1.0));
                t.push((r, lay.rotation(k, i, 2), -(h / m) * thrust));
                for c in 0..4 {
                    t.push((r, lay.control(k) + c, -(h / m) * rk[(i, 2)] * df));
                }
                // Position (rows base+15..base+18).
                let r = base + 15 + i;
                t.push((r, lay.position(k + 1) + i, 1.0));
                t.push((r, lay.position(k) + i, -1.0));
                t.push((r, lay.velocity(k + 1) + i, -h));
            }
        }
        let mut row = 18 * self.phases;
        for col in 0..3 {
            for r in 0..3 {
                t.push((row + 3 * col + r, lay.rotation(0, r, col), 1.0));
            }
        }
        row += 9;
        for (offset, var) in [
            (0, lay.position(0)),
            (3, lay.angular_velocity(0)),
            (6, lay.velocity(0)),
        ] {
            for i in 0..3 {
                t.push((row + offset + i, var + i, 1.0));
            }
        }
        row += 9;
        let n = self.phases;
        for (offset, var) in [
            (0, lay.position(n)),
            (3, lay.angular_velocity(n)),
            (6, lay.velocity(n)),
        ] {
            for i in 0..3 {
                t.push((row + offset + i, var + i, 1.0));
            }
        }
        row += 9;
        // vee(R) = ½ (R21 − R12, R02 − R20, R10 − R01).
        for (i, (a, b)) in [((2, 1), (1, 2)), ((0, 2), (2, 0)), ((1, 0), (0, 1))]
            .into_iter()
            .enumerate()
        {
            t.push((row + i, lay.rotation(n, a.0, a.1), 0.5));
            t.push((row + i, lay.rotation(n, b.0, b.1), -0.5));
        }
        t
    }

    /// |p_k − c|² − r² at the interior nodes, per obstacle (≥ 0 when feasible).
    pub fn obstacle_margins(&self, x: &DiscreteTrajectory) -> Vec<f64> {
        (1..self.phases)
            .flat_map(|k| {
                self.obstacles
                    .iter()
                    .map(move |o| (x.position[k] - o.center).norm_squared() - o.radius * o.radius)
            })
            .chain(
                self.corridor
                    .iter()
                    .map(|b| b.radius * b.radius - (x.position[b.node] - b.center).norm_squared()),
            )
            .collect()
    }

    /// sd(p_k) − margin at the interior nodes, per box or cylinder (≥ 0 when feasible).
    pub fn shaped_margins(&self, x: &DiscreteTrajectory) -> Vec<f64> {
        (1..self.phases)
            .flat_map(|k| {
                self.shaped
                    .iter()
                    .map(move |o| o.shape.signed_distance(&x.position[k]) - o.margin)
            })
            .collect()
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

    /// Jacobian of [`So3xr3Problem::obstacle_margins`]: 2(p_k − c)ᵀ on p_k, row (k − 1)·obstacles + j;
    /// then −2(p_node − c)ᵀ per corridor ball.
    pub fn obstacle_jacobian(&self, x: &DiscreteTrajectory) -> Vec<(usize, usize, f64)> {
        let lay = VariableLayout {
            phases: self.phases,
        };
        let mut t = Vec::new();
        for k in 1..self.phases {
            for (j, o) in self.obstacles.iter().enumerate() {
                let row = (k - 1) * self.obstacles.len() + j;
                let d = (x.position[k] - o.center) * 2.0;
                for i in 0..3 {
                    t.push((row, lay.position(k) + i, d[i]));
                }
            }
        }
        let first = self.obstacles.len() * (self.phases - 1);
        for (j, b) in self.corridor.iter().enumerate() {
            let d = (x.position[b.node] - b.center) * -2.0;
            for i in 0..3 {
                t.push((first + j, lay.position(b.node) + i, d[i]));
            }
        }
        t
    }

    /// The Hessian of the Lagrangian f + yᵀc − zᵀg (c the equalities, g the obstacle margins) as one
    /// dense block per step over (R_k, ω_k, ω_{k+1}, u_k) — the only variables that enter the step's
    /// equations nonlinearly — plus one 3×3 block per interior position with obstacles. Exact and
    /// analytic; every block keeps its structure for any x.
    pub fn lagrangian_hessian(
        &self,
        x: &DiscreteTrajectory,
        y: &[f64],
        z: &[f64],
        which: Objective,
    ) -> Vec<HessianBlock> {
        let h = self.step();
        let m = self.vehicle.mass;
        let j = Matrix3::from_diagonal(&self.vehicle.inertia);
        let lay = VariableLayout {
            phases: self.phases,
        };
        let df = self.vehicle.thrust_coefficient * CONTROL_SCALE;
        let n = self.phases;
        let mut blocks = Vec::with_capacity(2 * n);
        for k in 0..n {
            let base = 18 * k;
            let mut vars: Vec<usize> = Vec::with_capacity(19);
            for col in 0..3 {
                for row in 0..3 {
                    vars.push(lay.rotation(k, row, col));
                }
            }
            vars.extend((0..3).map(|i| lay.angular_velocity(k) + i));
            vars.extend((0..3).map(|i| lay.angular_velocity(k + 1) + i));
            vars.extend((0..4).map(|i| lay.control(k) + i));
            let mut hm = DMatrix::<f64>::zeros(19, 19);
            let (w0, w1) = (x.angular_velocity[k], x.angular_velocity[k + 1]);
            // Momentum: yᵀJ⁻¹(a(ω_{k+1}) − b(ω_k) − hτ(u)), τ linear in u.
            let mu = Vector3::new(y[base], y[base + 1], y[base + 2])
                .component_div(&self.vehicle.inertia);
            let h1 = momentum_hessian(&mu, &w1, &j, h, 1.0);
            let h0 = momentum_hessian(&mu, &w0, &j, h, -1.0);
            for a in 0..3 {
                for b in 0..3 {
                    hm[(12 + a, 12 + b)] += h1[(a, b)];
                    hm[(9 + a, 9 + b)] -= h0[(a, b)];
                }
            }
            // Rotation: Σ Y_rc (R_{k+1} − R_k C)_rc with C = cay(h ω_{k+1}).
            let ym = Matrix3::from_fn(|r, c| y[base + 3 + 3 * c + r]);
            let rk = x.rotation[k];
            let dc = dcay_dx(&(w1 * h));
            let ddc = dcay_dxdx(&(w1 * h));
            let w = rk.transpose() * ym;
            for mm in 0..3 {
                for nn in 0..3 {
                    hm[(12 + mm, 12 + nn)] -= h * h * w.component_mul(&ddc[mm][nn]).sum();
                }
                for r in 0..3 {
                    for q in 0..3 {
                        let v = -h * (0..3).map(|c| ym[(r, c)] * dc[mm][(q, c)]).sum::<f64>();
                        hm[(3 * q + r, 12 + mm)] += v;
                        hm[(12 + mm, 3 * q + r)] += v;
                    }
                }
            }
            // Velocity: −(h/m) y_vᵀ R_k e3 F(u).
            for i in 0..3 {
                let v = -(h / m) * y[base + 12 + i] * df;
                for c in 0..4 {
                    hm[(6 + i, 15 + c)] += v;
                    hm[(15 + c, 6 + i)] += v;
                }
            }
            match which {
                Objective::Energy => {
                    for c in 0..4 {
                        hm[(15 + c, 15 + c)] += 2.0 * h;
                    }
                }
                Objective::Angvel => {
                    for a in 0..3 {
                        hm[(9 + a, 9 + a)] += 2.0 * h;
                        if k + 1 == n {
                            hm[(12 + a, 12 + a)] += 2.0 * h;
                        }
                    }
                }
            }
            blocks.push(HessianBlock { vars, matrix: hm });
        }
        if !self.obstacles.is_empty() || !self.corridor.is_empty() {
            let first = self.obstacles.len() * (n - 1);
            for k in 1..n {
                let weight: f64 = (0..self.obstacles.len())
                    .map(|jj| z[(k - 1) * self.obstacles.len() + jj])
                    .sum::<f64>()
                    - self
                        .corridor
                        .iter()
                        .enumerate()
                        .filter(|(_, b)| b.node == k)
                        .map(|(jj, _)| z[first + jj])
                        .sum::<f64>();
                blocks.push(HessianBlock {
                    vars: (0..3).map(|i| lay.position(k) + i).collect(),
                    matrix: DMatrix::from_diagonal_element(3, 3, -2.0 * weight),
                });
            }
        }
        blocks
    }

    /// The Hessian blocks the SQP convexifies: per step k, every variable of the step's 18 equations
    /// (R_k, R_{k+1}, p_k, p_{k+1}, ω_k, ω_{k+1}, v_k, v_{k+1}, u_k), holding the exact Lagrangian
    /// Hessian of [`So3xr3Problem::lagrangian_hessian`] (obstacle terms go to the step of their node)
    /// plus ρ·A_kᵀA_k, A_k the Jacobian of the step's equations. On the QP's feasible set A d = −c the
    /// added term is the constant ρ|c|²/2, so the QP is unchanged — but it gives curvature to the
    /// directions the equations forbid, where the bilinear R–ω and R–u terms and the obstacles put
    /// negative curvature, so that clipping each block's negative eigenvalues discards far less.
    pub fn augmented_blocks(
        &self,
        x: &DiscreteTrajectory,
        y: &[f64],
        z: &[f64],
        which: Objective,
        rho: f64,
    ) -> Vec<HessianBlock> {
        let exact = self.lagrangian_hessian(x, y, z, which);
        let n = self.phases;
        let lay = VariableLayout { phases: n };
        let mut rows: Vec<Vec<(usize, f64)>> = vec![Vec::new(); 18 * n];
        for (r, c, v) in self.equality_jacobian(x) {
            if r < 18 * n {
                rows[r].push((c, v));
            }
        }
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let mut vars: Vec<usize> = exact[k].vars.clone();
            for col in 0..3 {
                for row in 0..3 {
                    vars.push(lay.rotation(k + 1, row, col));
                }
            }
            for node in [k, k + 1] {
                vars.extend((0..3).map(|i| lay.position(node) + i));
                vars.extend((0..3).map(|i| lay.velocity(node) + i));
            }
            let local = |v: usize| vars.iter().position(|&w| w == v);
            let mut m = DMatrix::<f64>::zeros(vars.len(), vars.len());
            let e = &exact[k].matrix;
            m.view_mut((0, 0), (e.nrows(), e.ncols())).copy_from(e);
            // The obstacle block of node k (k ≥ 1), which follows the n step blocks in order.
            if k >= 1
                && let Some(b) = exact.get(n + k - 1)
            {
                for (i, &vi) in b.vars.iter().enumerate() {
                    for (jj, &vj) in b.vars.iter().enumerate() {
                        if let (Some(a), Some(c)) = (local(vi), local(vj)) {
                            m[(a, c)] += b.matrix[(i, jj)];
                        }
                    }
                }
            }
            for row in &rows[18 * k..18 * k + 18] {
                for &(ca, va) in row {
                    for &(cb, vb) in row {
                        if let (Some(a), Some(c)) = (local(ca), local(cb)) {
                            m[(a, c)] += rho * va * vb;
                        }
                    }
                }
            }
            out.push(HessianBlock { vars, matrix: m });
        }
        out
    }

    /// Flies `controls` through the discrete dynamics from `start`'s first node: per step, Newton's
    /// method on the implicit momentum equation dcay⁻¹(hω_{k+1})ᵀJω_{k+1} = dcay⁻¹(−hω_k)ᵀJω_k + hτ(u_k)
    /// (to 1e-14), then R_{k+1} = R_k cay(hω_{k+1}) and the explicit velocity and position updates. The
    /// independent check of an optimized trajectory: its states must be what its controls produce.
    pub fn resimulate(
        &self,
        start: &DiscreteTrajectory,
        controls: &[Vector4<f64>],
    ) -> DiscreteTrajectory {
        let h = self.step();
        let m = self.vehicle.mass;
        let j = Matrix3::from_diagonal(&self.vehicle.inertia);
        let mut x = DiscreteTrajectory {
            rotation: vec![start.rotation[0]],
            position: vec![start.position[0]],
            angular_velocity: vec![start.angular_velocity[0]],
            velocity: vec![start.velocity[0]],
            controls: controls.to_vec(),
        };
        for (k, u) in controls.iter().enumerate() {
            let (thrust, torque) = self.wrench(u);
            let w0 = x.angular_velocity[k];
            let rhs = dcay_inv(&(-w0 * h)).transpose() * (j * w0) + torque * h;
            let mut w = w0;
            for _ in 0..50 {
                let residual = dcay_inv(&(w * h)).transpose() * (j * w) - rhs;
                if residual.norm() < 1e-14 {
                    break;
                }
                let (ax, ay) = dcay_inv_t_partials(&(w * h), &(j * w));
                let jac = ax * h + ay * j;
                match jac.lu().solve(&residual) {
                    Some(dw) => w -= dw,
                    None => break,
                }
            }
            let r = x.rotation[k] * cay(&(w * h));
            let v = x.velocity[k]
                + (x.rotation[k].column(2) * thrust - Vector3::z() * (m * G)) * (h / m);
            let p = x.position[k] + v * h;
            x.angular_velocity.push(w);
            x.rotation.push(r);
            x.velocity.push(v);
            x.position.push(p);
        }
        x
    }

    /// Flies trajectory `x` in the simulator (LGVI at 500 Hz, first-order motors, the geometric
    /// controller) from rest at its start, tracking its nodes as a flat-output reference — position
    /// interpolated between nodes, the discrete velocity v_{k+1} over step k and its difference as
    /// feed-forward acceleration — then holding the goal for 2 s. Measures how well the optimized
    /// motion can be flown and whether it clears the obstacles when flown.
    pub fn fly(&self, x: &DiscreteTrajectory) -> FlownCheck {
        self.fly_with(x, &|p| {
            self.shaped.iter().fold(
                self.obstacles
                    .iter()
                    .map(|o| (p - o.center).norm() - o.radius)
                    .fold(f64::INFINITY, f64::min),
                |m, o| m.min(o.shape.signed_distance(p) - o.margin),
            )
        })
    }

    /// [`So3xr3Problem::fly`] with the clearance of a point given by `clearance` (for worlds whose
    /// obstacles are not the problem's spheres).
    pub fn fly_with(
        &self,
        x: &DiscreteTrajectory,
        clearance: &dyn Fn(&Vector3<f64>) -> f64,
    ) -> FlownCheck {
        let h = self.step();
        let n = self.phases;
        let mut vehicle = Vehicle::hovering(
            self.vehicle.clone(),
            SimSettings::default(),
            x.position[0],
            0.0,
        );
        let reference_at = |t: f64| -> Reference {
            let s = (t / h).clamp(0.0, n as f64);
            let k = (s.floor() as usize).min(n - 1);
            let w = s - k as f64;
            let done = t >= self.duration;
            let velocity = if done {
                Vector3::zeros()
            } else {
                x.velocity[k + 1]
            };
            let acceleration = if done || k + 2 > n {
                Vector3::zeros()
            } else {
                (x.velocity[(k + 2).min(n)] - x.velocity[k + 1]) / h
            };
            Reference {
                position: x.position[k] * (1.0 - w) + x.position[k + 1] * w,
                velocity,
                acceleration,
                yaw: 0.0,
            }
        };
        let mut check = FlownCheck {
            max_tracking_error_m: 0.0,
            final_error_m: 0.0,
            min_clearance_m: f64::INFINITY,
        };
        while vehicle.time() < self.duration + 2.0 {
            let r = reference_at(vehicle.time());
            if vehicle.step(&r).is_err() {
                check.max_tracking_error_m = f64::INFINITY;
                return check;
            }
            let p = vehicle.state().position;
            let error = (p - reference_at(vehicle.time()).position).norm();
            check.max_tracking_error_m = check.max_tracking_error_m.max(error);
            check.min_clearance_m = check.min_clearance_m.min(clearance(&p));
            check.final_error_m = (p - self.goal).norm();
        }
        check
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

/// The transcription as a nonlinear program for [`crate::optim::sqp::solve`]: variables in [`VariableLayout`] order,
/// the control bounds, the obstacle margins as inequalities.
pub struct So3xr3Nlp<'a> {
    pub problem: &'a So3xr3Problem,
    pub objective: Objective,
    /// Weight ρ of the step-local augmented-Lagrangian term of [`So3xr3Problem::augmented_blocks`];
    /// 0 gives the exact Lagrangian Hessian blocks.
    pub augmentation: f64,
}

impl So3xr3Nlp<'_> {
    fn traj(&self, x: &[f64]) -> DiscreteTrajectory {
        VariableLayout {
            phases: self.problem.phases,
        }
        .unflatten(x)
    }
}

impl Nlp for So3xr3Nlp<'_> {
    fn variables(&self) -> usize {
        self.problem.dimensions().variables
    }
    fn equalities(&self) -> usize {
        self.problem.dimensions().equalities
    }
    fn inequalities(&self) -> usize {
        self.problem.dimensions().inequalities
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.variables();
        let lay = VariableLayout {
            phases: self.problem.phases,
        };
        let (lo, hi) = self.problem.control_bounds();
        let mut lb = vec![f64::NEG_INFINITY; n];
        let mut ub = vec![f64::INFINITY; n];
        for k in 0..self.problem.phases {
            for c in 0..4 {
                lb[lay.control(k) + c] = lo;
                ub[lay.control(k) + c] = hi;
            }
        }
        (lb, ub)
    }
    fn objective(&self, x: &[f64]) -> f64 {
        self.problem.objective(&self.traj(x), self.objective)
    }
    fn gradient(&self, x: &[f64]) -> Vec<f64> {
        let h = self.problem.step();
        let lay = VariableLayout {
            phases: self.problem.phases,
        };
        let mut g = vec![0.0; x.len()];
        match self.objective {
            Objective::Energy => {
                for k in 0..self.problem.phases {
                    for c in 0..4 {
                        let i = lay.control(k) + c;
                        g[i] = 2.0 * h * x[i];
                    }
                }
            }
            Objective::Angvel => {
                for k in 0..=self.problem.phases {
                    for a in 0..3 {
                        let i = lay.angular_velocity(k) + a;
                        g[i] = 2.0 * h * x[i];
                    }
                }
            }
        }
        g
    }
    fn equality_values(&self, x: &[f64]) -> Vec<f64> {
        self.problem.equality_residuals(&self.traj(x))
    }
    fn equality_jacobian(&self, x: &[f64]) -> Vec<(usize, usize, f64)> {
        self.problem.equality_jacobian(&self.traj(x))
    }
    fn inequality_values(&self, x: &[f64]) -> Vec<f64> {
        self.problem.obstacle_margins(&self.traj(x))
    }
    fn inequality_jacobian(&self, x: &[f64]) -> Vec<(usize, usize, f64)> {
        self.problem.obstacle_jacobian(&self.traj(x))
    }
    fn hessian_blocks(&self, x: &[f64], y: &[f64], z: &[f64]) -> Vec<HessianBlock> {
        if self.augmentation > 0.0 {
            self.problem
                .augmented_blocks(&self.traj(x), y, z, self.objective, self.augmentation)
        } else {
            self.problem
                .lagrangian_hessian(&self.traj(x), y, z, self.objective)
        }
    }
}
