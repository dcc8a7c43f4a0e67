//! The program at an iterate: the discrete dynamics' residuals and Jacobians per step (and their
//! inverse in the state of the next node), the boundary and obstacle rows, the objective's gradient
//! and the exact Hessian of the Lagrangian.

use super::*;

/// The problem's constants: step, mass, inertia and the scaled-control wrench map.
pub(super) struct Constants {
    pub(super) h: f64,
    pub(super) m: f64,
    pub(super) j: Matrix3<f64>,
    pub(super) j_inv: Matrix3<f64>,
    /// (F, τ) = W u for scaled controls u.
    pub(super) wrench: Matrix4<f64>,
    pub(super) lo: f64,
    pub(super) hi: f64,
    pub(super) form: GroupTranscription,
}

impl Constants {
    pub(super) fn of(problem: &So3xr3Problem, form: GroupTranscription) -> Self {
        let (lo, hi) = problem.control_bounds();
        Self {
            h: problem.step(),
            m: problem.vehicle.mass,
            j: Matrix3::from_diagonal(&problem.vehicle.inertia),
            j_inv: Matrix3::from_diagonal(&problem.vehicle.inertia.map(|v| 1.0 / v)),
            wrench: problem.vehicle.control_matrix() * CONTROL_SCALE,
            lo,
            hi,
            form,
        }
    }

    pub(super) fn thrust_row(&self) -> Vector4<f64> {
        self.wrench.row(0).transpose()
    }

    pub(super) fn torque_map(&self) -> SMatrix<f64, 3, 4> {
        self.wrench.fixed_rows::<3>(1).into_owned()
    }
}

/// The residuals of step k on the group.
pub(super) fn step_residual(c: &Constants, x: &DiscreteTrajectory, k: usize) -> StateVector {
    if let GroupTranscription::Thesis { linearized } = c.form {
        return se3::step_residual(c, x, k, linearized);
    }
    let (h, m) = (c.h, c.m);
    let (w0, w1) = (x.angular_velocity[k], x.angular_velocity[k + 1]);
    let u = x.controls[k];
    let wrench = c.wrench * u;
    let torque = Vector3::new(wrench[1], wrench[2], wrench[3]);
    let g = |xv: Vector3<f64>, y: Vector3<f64>| y + xv.cross(&y) * 0.5 + xv * (xv.dot(&y) * 0.25);
    let mom = c.j_inv * (g(w1 * h, c.j * w1) - g(-w0 * h, c.j * w0) - torque * h);
    let q = x.rotation[k].transpose() * x.rotation[k + 1];
    let rot = vee(&q) * (4.0 / (1.0 + q.trace())) - w1 * h;
    let vel = x.velocity[k + 1]
        - x.velocity[k]
        - (x.rotation[k].column(2) * wrench[0] - Vector3::z() * (m * G)) * (h / m);
    let pos = x.position[k + 1] - x.position[k] - x.velocity[k + 1] * h;
    let mut r = StateVector::zeros();
    r.fixed_rows_mut::<3>(R_MOM).copy_from(&mom);
    r.fixed_rows_mut::<3>(R_ROT).copy_from(&rot);
    r.fixed_rows_mut::<3>(R_VEL).copy_from(&vel);
    r.fixed_rows_mut::<3>(R_POS).copy_from(&pos);
    r
}

pub(super) fn step_linearization(
    c: &Constants,
    x: &DiscreteTrajectory,
    k: usize,
) -> StepLinearization {
    if let GroupTranscription::Thesis { linearized } = c.form {
        return se3::step_linearization(c, x, k, linearized);
    }
    let (h, m) = (c.h, c.m);
    let (w0, w1) = (x.angular_velocity[k], x.angular_velocity[k + 1]);
    let u = x.controls[k];
    let thrust = c.thrust_row().dot(&u);
    let rk = x.rotation[k];
    let q = rk.transpose() * x.rotation[k + 1];
    let mut a = StateMatrix::zeros();
    let mut b = InputMatrix::zeros();
    let mut ee = StateMatrix::zeros();
    // Momentum.
    let (ax1, ay1) = dcay_inv_t_partials(&(w1 * h), &(c.j * w1));
    let (ax0, ay0) = dcay_inv_t_partials(&(-w0 * h), &(c.j * w0));
    ee.fixed_view_mut::<3, 3>(R_MOM, ANG)
        .copy_from(&(c.j_inv * (ax1 * h + ay1 * c.j)));
    a.fixed_view_mut::<3, 3>(R_MOM, ANG)
        .copy_from(&(-c.j_inv * (ax0 * (-h) + ay0 * c.j)));
    b.fixed_view_mut::<3, 4>(R_MOM, 0)
        .copy_from(&(-c.j_inv * c.torque_map() * h));
    // Rotation on the group.
    let (da, db) = rotation_jacobians(&q);
    a.fixed_view_mut::<3, 3>(R_ROT, ATT).copy_from(&da);
    ee.fixed_view_mut::<3, 3>(R_ROT, ATT).copy_from(&db);
    ee.fixed_view_mut::<3, 3>(R_ROT, ANG)
        .copy_from(&(-Matrix3::identity() * h));
    // Velocity.
    a.fixed_view_mut::<3, 3>(R_VEL, ATT)
        .copy_from(&(rk * hat(&Vector3::z()) * (h / m * thrust)));
    a.fixed_view_mut::<3, 3>(R_VEL, VEL)
        .copy_from(&(-Matrix3::identity()));
    ee.fixed_view_mut::<3, 3>(R_VEL, VEL)
        .copy_from(&Matrix3::identity());
    b.fixed_view_mut::<3, 4>(R_VEL, 0)
        .copy_from(&(-(rk.column(2) * c.thrust_row().transpose()) * (h / m)));
    // Position.
    a.fixed_view_mut::<3, 3>(R_POS, POS)
        .copy_from(&(-Matrix3::identity()));
    ee.fixed_view_mut::<3, 3>(R_POS, POS)
        .copy_from(&Matrix3::identity());
    ee.fixed_view_mut::<3, 3>(R_POS, VEL)
        .copy_from(&(-Matrix3::identity() * h));
    StepLinearization {
        residual: step_residual(c, x, k),
        a,
        b,
        e: ee,
    }
}

/// How [`build_qp`] inverts each step's E_k: by a 12×12 LU, or by [`StepInverse`] where the form
/// allows. The SQP keeps the LU: its infeasible-corridor path in elastic mode is sensitive to the
/// last bits (with the block inverse it ends on an indefinite QP instead of reporting the problem
/// infeasible).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum StepInversion {
    Lu,
    Blocks,
}

/// E_k⁻¹ of a so3xr3 step by its block structure: E has the momentum block M on ω, the rotation
/// blocks D on δ and −hI on ω, and identities on v and p with −hI from p's row on v, so
/// E z = r is solved by two 3×3 inverses, z_ω = M⁻¹r_mom, z_v = r_vel, z_δ = D⁻¹(r_rot + h z_ω),
/// z_p = r_pos + h z_v, instead of a 12×12 LU (and applied in 3×3 blocks, not 12×12 products).
pub(super) struct StepInverse {
    pub(super) momentum: Matrix3<f64>,
    pub(super) rotation: Matrix3<f64>,
    pub(super) h: f64,
}

impl StepInverse {
    /// `None` for the thesis form or a singular block.
    pub(super) fn of(c: &Constants, s: &StepLinearization) -> Option<Self> {
        if c.form != GroupTranscription::So3xr3 {
            return None;
        }
        Some(Self {
            momentum: s
                .e
                .fixed_view::<3, 3>(R_MOM, ANG)
                .into_owned()
                .try_inverse()?,
            rotation: s
                .e
                .fixed_view::<3, 3>(R_ROT, ATT)
                .into_owned()
                .try_inverse()?,
            h: c.h,
        })
    }

    /// E⁻¹ r for every column of r.
    pub(super) fn apply<const C: usize>(&self, r: &SMatrix<f64, 12, C>) -> SMatrix<f64, 12, C> {
        self.apply_signed(r, 1.0)
    }

    /// sign · E⁻¹ r, sign = ±1 (exact), column by column on 3-vectors: no 12-row temporaries.
    #[inline(always)]
    pub(super) fn apply_signed<const C: usize>(
        &self,
        r: &SMatrix<f64, 12, C>,
        sign: f64,
    ) -> SMatrix<f64, 12, C> {
        let mut z = SMatrix::<f64, 12, C>::zeros();
        for j in 0..C {
            let block = |at: usize| Vector3::new(r[(at, j)], r[(at + 1, j)], r[(at + 2, j)]);
            let w = self.momentum * block(R_MOM);
            let v = block(R_VEL);
            let d = self.rotation * (block(R_ROT) + w * self.h);
            let p = block(R_POS) + v * self.h;
            for i in 0..3 {
                z[(ATT + i, j)] = sign * d[i];
                z[(POS + i, j)] = sign * p[i];
                z[(ANG + i, j)] = sign * w[i];
                z[(VEL + i, j)] = sign * v[i];
            }
        }
        z
    }
}

/// The initial conditions on the group: cay⁻¹(R_0) (zero at R_0 = I; its linearization
/// R_0 cay(δ) = I is exact at δ = −cay⁻¹(R_0)), p_0 − start, ω_0, v_0 — the rest state at the start.
pub(super) fn initial_residual(problem: &So3xr3Problem, x: &DiscreteTrajectory) -> StateVector {
    let mut t = StateVector::zeros();
    t.fixed_rows_mut::<3>(ATT)
        .copy_from(&crate::geometry::lie::cay_inv(&x.rotation[0]));
    t.fixed_rows_mut::<3>(POS)
        .copy_from(&(x.position[0] - problem.start));
    t.fixed_rows_mut::<3>(ANG).copy_from(&x.angular_velocity[0]);
    t.fixed_rows_mut::<3>(VEL).copy_from(&x.velocity[0]);
    t
}

/// The final conditions: vee(skew R_N), p_N − goal, ω_N, v_N.
pub(super) fn terminal_residual(problem: &So3xr3Problem, x: &DiscreteTrajectory) -> StateVector {
    let n = problem.phases;
    let mut t = StateVector::zeros();
    t.fixed_rows_mut::<3>(ATT).copy_from(&vee(&x.rotation[n]));
    t.fixed_rows_mut::<3>(POS)
        .copy_from(&(x.position[n] - problem.goal));
    t.fixed_rows_mut::<3>(ANG).copy_from(&x.angular_velocity[n]);
    t.fixed_rows_mut::<3>(VEL).copy_from(&x.velocity[n]);
    t
}

pub(super) fn terminal_jacobian(x: &DiscreteTrajectory) -> StateMatrix {
    let rn = x.rotation[x.rotation.len() - 1];
    let e = basis();
    let mut c = StateMatrix::identity();
    for (i, ei) in e.iter().enumerate() {
        c.fixed_view_mut::<3, 1>(ATT, ATT + i)
            .copy_from(&vee(&(rn * ei)));
    }
    c
}

pub(super) fn obstacle_rows(problem: &So3xr3Problem, x: &DiscreteTrajectory) -> Vec<ObstacleRow> {
    (1..problem.phases)
        .flat_map(|k| {
            problem.obstacles.iter().map(move |o| {
                let d = x.position[k] - o.center;
                ObstacleRow {
                    node: k,
                    value: d.norm_squared() - o.radius * o.radius,
                    gradient: d * 2.0,
                    hessian: Matrix3::identity() * 2.0,
                }
            })
        })
        .chain((1..problem.phases).flat_map(|k| {
            problem.shaped.iter().map(move |o| {
                let (sd, gradient) = o.shape.signed_distance_gradient(&x.position[k]);
                // The distance's curvature is left out: it jumps between the face, edge and corner
                // regions (the distance is only C¹), and with it the SQP needed inertia correction at
                // every iteration and crept to a KKT residual of 1e-5 in 200; without, 15 to 1e-8.
                ObstacleRow {
                    node: k,
                    value: sd - o.margin,
                    gradient,
                    hessian: Matrix3::zeros(),
                }
            })
        }))
        .chain(problem.corridor.iter().map(|b| {
            let d = x.position[b.node] - b.center;
            ObstacleRow {
                node: b.node,
                value: b.radius * b.radius - d.norm_squared(),
                gradient: d * -2.0,
                hessian: Matrix3::identity() * -2.0,
            }
        }))
        .collect()
}

#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn linearize(
    problem: &So3xr3Problem,
    c: &Constants,
    x: &DiscreteTrajectory,
) -> Linearization {
    Linearization {
        steps: (0..problem.phases)
            .map(|k| step_linearization(c, x, k))
            .collect(),
        terminal: terminal_residual(problem, x),
        terminal_jacobian: terminal_jacobian(x),
        obstacles: obstacle_rows(problem, x),
    }
}

/// Every constraint's residual at x.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn residuals(problem: &So3xr3Problem, c: &Constants, x: &DiscreteTrajectory) -> Offsets {
    Offsets {
        initial: initial_residual(problem, x),
        steps: (0..problem.phases)
            .map(|k| step_residual(c, x, k))
            .collect(),
        terminal: terminal_residual(problem, x),
        obstacles: obstacle_rows(problem, x).iter().map(|r| r.value).collect(),
    }
}

/// The objective's gradient at node k (in x_k's layout) and at control k.
pub(super) fn objective_gradient(
    objective: Objective,
    h: f64,
    x: &DiscreteTrajectory,
) -> (Vec<StateVector>, Vec<ControlVector>) {
    let mut gx = vec![StateVector::zeros(); x.rotation.len()];
    let mut gu = vec![ControlVector::zeros(); x.controls.len()];
    match objective {
        Objective::Energy => {
            for (g, u) in gu.iter_mut().zip(&x.controls) {
                *g = u * (2.0 * h);
            }
        }
        Objective::Angvel => {
            for (g, w) in gx.iter_mut().zip(&x.angular_velocity) {
                g.fixed_rows_mut::<3>(ANG).copy_from(&(w * (2.0 * h)));
            }
        }
    }
    (gx, gu)
}

/// The pulled-back Lagrangian Hessian: per node an NX×NX block, per step the u–x block of node k and
/// the u–u block, and the δ_k–δ_{k+1} coupling of the rotation equation.
pub(super) struct Hessian {
    pub(super) node: Vec<StateMatrix>,
    pub(super) cross: Vec<CrossMatrix>,
    pub(super) control: Vec<ControlMatrix>,
    pub(super) coupling: Vec<Matrix3<f64>>,
}

#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn hessian(
    problem: &So3xr3Problem,
    c: &Constants,
    objective: Objective,
    x: &DiscreteTrajectory,
    y: &Multipliers,
    obstacles: &[ObstacleRow],
) -> Hessian {
    let n = problem.phases;
    let h = c.h;
    let mut hs = Hessian {
        node: vec![StateMatrix::zeros(); n + 1],
        cross: vec![CrossMatrix::zeros(); n],
        control: vec![ControlMatrix::zeros(); n],
        coupling: vec![Matrix3::zeros(); n],
    };
    let e3 = Vector3::z();
    for k in 0..n {
        let yk = &y.steps[k];
        if let GroupTranscription::Thesis { linearized } = c.form {
            se3::add_step_hessian(c, x, k, yk, linearized, &mut hs);
            continue;
        }
        // Momentum: μ'ᵀ(g(hω₁, Jω₁) − g(−hω₀, Jω₀)) with μ' = J⁻¹μ.
        let mu = c.j_inv * block3(yk, R_MOM);
        let h1 = momentum_hessian(&mu, &x.angular_velocity[k + 1], &c.j, h, 1.0);
        let h0 = momentum_hessian(&mu, &x.angular_velocity[k], &c.j, h, -1.0);
        let mut b = hs.node[k + 1].fixed_view_mut::<3, 3>(ANG, ANG);
        b += h1;
        let mut b = hs.node[k].fixed_view_mut::<3, 3>(ANG, ANG);
        b -= h0;
        add_rotation_hessian(&mut hs, x, k, &block3(yk, R_ROT));
        // Velocity: −(h/m) μᵀ R_k cay(δ) e3 F(u).
        let mu = block3(yk, R_VEL);
        let rk = x.rotation[k];
        let thrust = c.thrust_row().dot(&x.controls[k]);
        let att = second_order_in_attitude(|s| -(h / c.m) * thrust * mu.dot(&(rk * s * e3)));
        let mut b = hs.node[k].fixed_view_mut::<3, 3>(ATT, ATT);
        b += att;
        let lever = (rk * hat(&e3)).transpose() * mu * (h / c.m);
        for col in 0..4 {
            for i in 0..3 {
                hs.cross[k][(col, ATT + i)] += lever[i] * c.thrust_row()[col];
            }
        }
    }
    // Final attitude: μᵀ vee(R_N cay(δ)).
    let rn = x.rotation[n];
    let mu = block3(&y.terminal, ATT);
    let att = second_order_in_attitude(|s| mu.dot(&vee(&(rn * s))));
    let mut b = hs.node[n].fixed_view_mut::<3, 3>(ATT, ATT);
    b += att;
    // Obstacles and corridor balls: −z ∇²g on p.
    for (row, z) in obstacles.iter().zip(&y.obstacles) {
        let mut b = hs.node[row.node].fixed_view_mut::<3, 3>(POS, POS);
        b -= row.hessian * *z;
    }
    match objective {
        Objective::Energy => {
            for r in &mut hs.control {
                *r += ControlMatrix::identity() * (2.0 * h);
            }
        }
        Objective::Angvel => {
            for node in &mut hs.node {
                let mut b = node.fixed_view_mut::<3, 3>(ANG, ANG);
                b += Matrix3::identity() * (2.0 * h);
            }
        }
    }
    hs
}
