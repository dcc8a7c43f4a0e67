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
use crate::geometry::lie::{cay, dcay_inv, hat, vee};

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

/// Index of each variable in the flat vector: node k's R (9, column-major), p, ω, v at 18k…18k+17, then
/// the controls at 18(N + 1) + 4k.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub phases: usize,
}

impl Layout {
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
    pub fn flatten(&self, x: &Trajectory) -> Vec<f64> {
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

    /// The inverse of [`Layout::flatten`].
    pub fn unflatten(&self, z: &[f64]) -> Trajectory {
        let v3 = |o: usize| Vector3::new(z[o], z[o + 1], z[o + 2]);
        Trajectory {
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
fn dcay_inv_t_partials(x: &Vector3<f64>, y: &Vector3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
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

    /// The Jacobian of [`So3xr3Problem::equality_residuals`] as (row, column, value) triplets, exact and
    /// analytic, in the variable order of [`Layout`].
    pub fn equality_jacobian(&self, x: &Trajectory) -> Vec<(usize, usize, f64)> {
        let h = self.step();
        let m = self.vehicle.mass;
        let j = Matrix3::from_diagonal(&self.vehicle.inertia);
        let j_inv = Matrix3::from_diagonal(&self.vehicle.inertia.map(|v| 1.0 / v));
        let lay = Layout {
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
                    let v = b(a, c);
                    if v != 0.0 {
                        t.push((row + a, col + c, v));
                    }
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
                        let v = -c_mat[(q, col)];
                        if v != 0.0 {
                            t.push((r, lay.rotation(k, row, q), v));
                        }
                    }
                    for (mm, d) in dc.iter().enumerate() {
                        let v = -(rk * d)[(row, col)] * h;
                        if v != 0.0 {
                            t.push((r, lay.angular_velocity(k + 1) + mm, v));
                        }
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
                    let v = -(h / m) * rk[(i, 2)] * df;
                    if v != 0.0 {
                        t.push((r, lay.control(k) + c, v));
                    }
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
