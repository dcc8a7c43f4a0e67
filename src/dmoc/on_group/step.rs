//! One SQP step: the stage-wise QP assembled from the linearization, solved with inertia
//! correction, the multipliers recovered, and the KKT residual that judges convergence.

use super::*;

/// Constants of the linearized constraints: F_k, T and the obstacle values (the residuals at x, or
/// for a second-order correction those at x ⊕ d minus their linear prediction).
pub(super) struct Offsets {
    /// The initial conditions: the QP's x_0 is their negation.
    pub(super) initial: StateVector,
    pub(super) steps: Vec<StateVector>,
    pub(super) terminal: StateVector,
    pub(super) obstacles: Vec<f64>,
}

impl Offsets {
    /// ℓ1 norm θ of the violation these residuals show: equalities, end conditions, rows.
    pub(super) fn l1_violation(&self) -> f64 {
        self.equality_l1() + self.obstacles.iter().map(|g| (-g).max(0.0)).sum::<f64>()
    }

    /// ℓ1 norm of the equality residuals alone: initial, terminal and step conditions.
    pub(super) fn equality_l1(&self) -> f64 {
        self.initial.abs().sum()
            + self.terminal.abs().sum()
            + self.steps.iter().map(|r| r.abs().sum()).sum::<f64>()
    }
}

/// The stage-wise QP of one iteration, with the explicit dynamics dx_{k+1} = −E⁻¹(A dx + B du + F)
/// and the rotation coupling δ_kᵀM δ_{k+1} rewritten through them (exact on the QP's feasible set).
/// With `elastic`, the obstacle and corridor rows may be violated at that cost per unit (the bounds
/// stay hard). Also returns E_k⁻¹ for recovering the multipliers.
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn build_qp(
    problem: &So3xr3Problem,
    c: &Constants,
    x: &DiscreteTrajectory,
    lin: &Linearization,
    hess: &Hessian,
    offsets: &Offsets,
    gradient: &(Vec<StateVector>, Vec<ControlVector>),
    regularization: f64,
    elastic: Option<f64>,
    inversion: StepInversion,
) -> (OcpQp, Vec<StateMatrix>) {
    let n = problem.phases;
    let mut stages = Vec::with_capacity(n);
    let mut e_inv = Vec::with_capacity(n);
    let mut rows_at: Vec<Vec<Row>> = vec![Vec::new(); n + 1];
    for (row, value) in lin.obstacles.iter().zip(&offsets.obstacles) {
        let mut gx = StateVector::zeros();
        gx.fixed_rows_mut::<3>(POS).copy_from(&row.gradient);
        rows_at[row.node].push(Row {
            constant: *value,
            x: gx,
            u: ControlVector::zeros(),
            elastic,
        });
    }
    for (k, (s, rows)) in lin.steps.iter().zip(&mut rows_at).enumerate() {
        let blocks = match inversion {
            StepInversion::Blocks => StepInverse::of(c, s),
            StepInversion::Lu => None,
        };
        let (inv, a, b, cc) = match blocks {
            Some(si) => (
                si.apply(&StateMatrix::identity()),
                si.apply_signed(&s.a, -1.0),
                si.apply_signed(&s.b, -1.0),
                si.apply_signed(&offsets.steps[k], -1.0),
            ),
            None => {
                let inv = s.e.try_inverse().unwrap_or_else(StateMatrix::identity);
                (inv, -inv * s.a, -inv * s.b, -inv * offsets.steps[k])
            }
        };
        let mut st = Stage::new(a, b, cc);
        st.rows.reserve_exact(8 + rows.len());
        // M (the coupling, nonzero only on δ_k × δ_{k+1}) times the rows of a, b, c that give
        // δ_{k+1}: 3×3 blocks added to the attitude rows, then columns (the same sums as with
        // zero-padded 12×12 products, without forming them).
        let m = &hess.coupling[k];
        let ma = m * a.fixed_rows::<3>(ATT);
        let mb = m * b.fixed_rows::<3>(ATT);
        let mc = m * cc.fixed_rows::<3>(ATT);
        st.q_xx = hess.node[k];
        let mut rows_att = st.q_xx.fixed_rows_mut::<3>(ATT);
        rows_att += ma;
        let mut columns_att = st.q_xx.fixed_columns_mut::<3>(ATT);
        columns_att += ma.transpose();
        st.q_ux = hess.cross[k];
        let mut columns_att = st.q_ux.fixed_columns_mut::<3>(ATT);
        columns_att += mb.transpose();
        st.q_uu = hess.control[k];
        for i in 0..ocp_qp::NU {
            st.q_uu[(i, i)] += regularization;
        }
        if k > 0 {
            for i in 0..ocp_qp::NX {
                st.q_xx[(i, i)] += regularization;
            }
        }
        st.q_x = gradient.0[k];
        let mut rows_att = st.q_x.fixed_rows_mut::<3>(ATT);
        rows_att += mc;
        st.q_u = gradient.1[k];
        for i in 0..4 {
            let unit = ControlVector::ith(i, 1.0);
            st.rows.push(Row::hard(
                x.controls[k][i] - c.lo,
                StateVector::zeros(),
                unit,
            ));
            st.rows.push(Row::hard(
                c.hi - x.controls[k][i],
                StateVector::zeros(),
                -unit,
            ));
        }
        st.rows.append(rows);
        stages.push(st);
        e_inv.push(inv);
    }
    let c_inv = lin
        .terminal_jacobian
        .try_inverse()
        .unwrap_or_else(StateMatrix::identity);
    let qp = OcpQp {
        stages,
        final_xx: hess.node[n] + StateMatrix::identity() * regularization,
        final_x: gradient.0[n],
        final_rows: Vec::new(),
        initial: -offsets.initial,
        terminal: Some(-c_inv * offsets.terminal),
    };
    (qp, e_inv)
}

/// The SQP step and the multipliers its QP gives.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn recover(
    problem: &So3xr3Problem,
    lin: &Linearization,
    hess: &Hessian,
    e_inv: &[StateMatrix],
    sol: &ocp_qp::OcpSolution,
) -> (Direction, Multipliers) {
    let n = problem.phases;
    let mut y = Multipliers::zeros(n, lin.obstacles.len());
    for (k, inv) in e_inv.iter().enumerate().take(n) {
        // π of the rewritten QP plus Mᵀδ_k is the multiplier of the original dynamics rows.
        let mut pi = sol.costate[k];
        let correction = hess.coupling[k].transpose() * block3(&sol.x[k], ATT);
        for i in 0..3 {
            pi[ATT + i] += correction[i];
        }
        // −E⁻ᵀπ by columns of E⁻¹, summed in the order the transposed product sums them.
        y.steps[k] =
            StateVector::from_fn(|i, _| -(0..12).fold(0.0, |acc, l| acc + inv[(l, i)] * pi[l]));
        let lam = &sol.row_multipliers[k];
        for i in 0..4 {
            y.lower[k][i] = lam.get(2 * i).copied().unwrap_or(0.0);
            y.upper[k][i] = lam.get(2 * i + 1).copied().unwrap_or(0.0);
        }
    }
    let c_inv_t = lin
        .terminal_jacobian
        .try_inverse()
        .unwrap_or_else(StateMatrix::identity)
        .transpose();
    y.terminal = c_inv_t * sol.terminal_multiplier;
    let mut seen = vec![8usize; n + 1];
    for (i, row) in lin.obstacles.iter().enumerate() {
        y.obstacles[i] = sol.row_multipliers[row.node][seen[row.node]];
        seen[row.node] += 1;
    }
    (
        Direction {
            x: sol.x.clone(),
            u: sol.u.clone(),
        },
        y,
    )
}

/// The KKT residual at x with multipliers y: scaled stationarity (IPOPT's s_d with s_max = 100),
/// primal infeasibility and complementarity, in the ∞-norm.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn kkt_residual(
    problem: &So3xr3Problem,
    c: &Constants,
    x: &DiscreteTrajectory,
    lin: &Linearization,
    y: &Multipliers,
    gradient: &(Vec<StateVector>, Vec<ControlVector>),
) -> KktResidual {
    let n = problem.phases;
    let stationarity = scaled_stationarity(problem, lin, y, gradient);
    let mut primal = lin.terminal.amax().max(initial_residual(problem, x).amax());
    for s in &lin.steps {
        primal = primal.max(s.residual.amax());
    }
    let mut complementarity = 0.0f64;
    for (row, z) in lin.obstacles.iter().zip(&y.obstacles) {
        primal = primal.max(-row.value);
        complementarity = complementarity.max((z * row.value).abs());
    }
    for k in 0..n {
        for i in 0..4 {
            let u = x.controls[k][i];
            primal = primal.max(c.lo - u).max(u - c.hi);
            complementarity = complementarity
                .max((y.lower[k][i] * (u - c.lo)).abs())
                .max((y.upper[k][i] * (c.hi - u)).abs());
        }
    }
    KktResidual {
        total: stationarity.max(primal).max(complementarity),
        primal,
        stationarity,
    }
}

/// The parts of [`kkt_residual`] its callers use.
pub(super) struct KktResidual {
    /// The largest of the three.
    pub(super) total: f64,
    /// Primal infeasibility.
    pub(super) primal: f64,
    /// Scaled stationarity ([`scaled_stationarity`]).
    pub(super) stationarity: f64,
}

/// |∇f + Jᵀy|∞ over the free variables, scaled as IPOPT's s_d (s_max = 100).
pub(super) fn scaled_stationarity(
    problem: &So3xr3Problem,
    lin: &Linearization,
    y: &Multipliers,
    gradient: &(Vec<StateVector>, Vec<ControlVector>),
) -> f64 {
    let n = problem.phases;
    let mut gx = gradient.0.clone();
    let mut gu = gradient.1.clone();
    for k in 0..n {
        let s = &lin.steps[k];
        gx[k] += s.a.transpose() * y.steps[k];
        gx[k + 1] += s.e.transpose() * y.steps[k];
        gu[k] += s.b.transpose() * y.steps[k] - y.lower[k] + y.upper[k];
    }
    gx[n] += lin.terminal_jacobian.transpose() * y.terminal;
    for (row, z) in lin.obstacles.iter().zip(&y.obstacles) {
        let mut b = gx[row.node].fixed_rows_mut::<3>(POS);
        b -= row.gradient * *z;
    }
    let mut stationarity = 0.0f64;
    for g in &gx[1..] {
        stationarity = stationarity.max(g.amax());
    }
    for g in &gu {
        stationarity = stationarity.max(g.amax());
    }
    let s_d = (y.mean_magnitude().max(100.0)) / 100.0;
    stationarity / s_d
}

/// Solves the QP, growing the regularization δ until the Riccati recursion finds the Hessian positive
/// definite on the dynamics' null space, as IPOPT corrects the inertia: δ = `first` (0: the exact
/// Hessian), then a third of the previous iteration's δ (`last`; 1e-4 if none), then ×8 per failure.
/// Returns the solution, E⁻¹ and the δ used.
#[allow(clippy::too_many_arguments)]
pub(super) fn solve_regularized(
    problem: &So3xr3Problem,
    c: &Constants,
    x: &DiscreteTrajectory,
    lin: &Linearization,
    hess: &Hessian,
    offsets: &Offsets,
    gradient: &(Vec<StateVector>, Vec<ControlVector>),
    (first, last): (f64, f64),
    elastic: Option<f64>,
    settings: &IpmSettings,
) -> Result<(ocp_qp::OcpSolution, Vec<StateMatrix>, f64), RiccatiError> {
    let mut delta = first;
    loop {
        let (qp, e_inv) = build_qp(
            problem,
            c,
            x,
            lin,
            hess,
            offsets,
            gradient,
            delta,
            elastic,
            StepInversion::Lu,
        );
        match ocp_qp::solve(&qp, settings) {
            Ok(sol) => return Ok((sol, e_inv, delta)),
            Err(RiccatiError::Indefinite { .. }) if delta < 1e8 => {
                delta = next_regularization(delta, last);
            }
            Err(e) => return Err(e),
        }
    }
}

/// The δ to try after δ failed the inertia check (IPOPT's rule): from the exact Hessian, a third of
/// the last iteration's δ (`last`; 1e-4 if none), otherwise ×8.
pub(super) fn next_regularization(delta: f64, last: f64) -> f64 {
    match (delta == 0.0, last > 0.0) {
        (true, true) => (last / 3.0).max(1e-8),
        (true, false) => 1e-4,
        (false, _) => delta * 8.0,
    }
}

/// `x` (in the so3xr3 convention) in the form the solver iterates on, with its controls clipped
/// into their bounds.
pub(super) fn start_of(c: &Constants, x: &DiscreteTrajectory) -> DiscreteTrajectory {
    let mut x = match c.form {
        GroupTranscription::So3xr3 => x.clone(),
        GroupTranscription::Thesis { .. } => so3xr3_to_thesis(x),
    };
    for u in &mut x.controls {
        *u = u.map(|v| v.clamp(c.lo, c.hi));
    }
    x
}

/// Initial multipliers of the equality constraints by least squares, min |∇f + Jᵀy|, as IPOPT
/// computes them: the multipliers of the QP min ∇fᵀd + ½|d|² s.t. J d = 0 (one Riccati solve, no
/// rows). They give the first QP the constraints' curvature; like IPOPT, estimates larger than 1000
/// are dropped (zero multipliers instead).
pub(super) fn least_squares_multipliers(
    problem: &So3xr3Problem,
    c: &Constants,
    x: &DiscreteTrajectory,
    objective: Objective,
    settings: &IpmSettings,
) -> Option<Multipliers> {
    let n = problem.phases;
    let mut lin = linearize(problem, c, x);
    let rows = lin.obstacles.len();
    lin.obstacles.clear();
    let gradient = objective_gradient(objective, c.h, x);
    let hess = Hessian {
        node: vec![StateMatrix::identity(); n + 1],
        cross: vec![CrossMatrix::zeros(); n],
        control: vec![ControlMatrix::identity(); n],
        coupling: vec![Matrix3::zeros(); n],
    };
    let offsets = Offsets {
        initial: StateVector::zeros(),
        steps: vec![StateVector::zeros(); n],
        terminal: StateVector::zeros(),
        obstacles: Vec::new(),
    };
    let (mut qp, e_inv) = build_qp(
        problem,
        c,
        x,
        &lin,
        &hess,
        &offsets,
        &gradient,
        0.0,
        None,
        StepInversion::Lu,
    );
    for st in &mut qp.stages {
        st.rows.clear();
    }
    let sol = ocp_qp::solve(&qp, settings).ok()?;
    let (_, mut y) = recover(problem, &lin, &hess, &e_inv, &sol);
    y.obstacles = vec![0.0; rows];
    (y.largest() <= 1e3).then_some(y)
}
