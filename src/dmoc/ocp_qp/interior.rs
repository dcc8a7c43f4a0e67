//! Mehrotra's primal-dual interior point on the stage-wise QP, in its named steps: the starting
//! iterate, the residuals, the convergence test, the condensed (barrier-augmented) cost blocks, the
//! Newton direction through the Riccati factorization, the step to the boundary, the predictor–
//! corrector pair and the update.

use std::rc::Rc;

use super::per_row::PerRow;
use super::riccati::{Blocks, Factorization, factorize, solve_lq};
use super::{
    BarrierDirection, ControlMatrix, ControlVector, IpmSettings, OcpQp, OcpSolution, RiccatiError,
    Row, StateMatrix, StateVector, row_value,
};
use nalgebra::{SMatrix, SVector};

/// The rows' slacks and multipliers to start from (instead of s = max(value, 1), λ = 1).
#[derive(Debug, Clone, Copy)]
pub(super) struct Start<'a> {
    pub(super) slacks: &'a [Vec<f64>],
    pub(super) multipliers: &'a [Vec<f64>],
}

pub(super) enum Outcome {
    Solved(OcpSolution),
    Direction(BarrierDirection),
}

/// Whether a row involves the state and the control (bounds on u and rows on x are most rows; their
/// zero parts are skipped in the O(NX²) updates).
fn parts(row: &Row) -> (bool, bool) {
    (
        row.x.iter().any(|v| *v != 0.0),
        row.u.iter().any(|v| *v != 0.0),
    )
}

/// `m` ← `m` + w a bᵀ, skipping the zero entries of b (an obstacle row touches 3 of 12 states).
#[inline(always)]
fn add_outer<const R: usize, const C: usize>(
    m: &mut SMatrix<f64, R, C>,
    w: f64,
    a: &SVector<f64, R>,
    b: &SVector<f64, C>,
) {
    for (j, bj) in b.iter().enumerate() {
        if *bj != 0.0 {
            let scale = w * bj;
            for (o, ai) in m.column_mut(j).iter_mut().zip(a.iter()) {
                *o += ai * scale;
            }
        }
    }
}

/// The QP as the interior point sees it: its rows' layout and parts, the regularization δ and the
/// terminal penalty ρ.
struct Ipm<'a> {
    qp: &'a OcpQp,
    settings: &'a IpmSettings,
    n: usize,
    rho: f64,
    delta: f64,
    /// The layout of every per-row quantity: stage k's rows start at `start[k]`.
    start: Rc<[usize]>,
    /// Which parts each row involves, looked up once (every iteration skips the zero parts).
    row_parts: Vec<Vec<(bool, bool)>>,
    /// Complementarity pairs: every s λ, and t w for the elastic rows.
    m: usize,
}

/// An iterate: states, controls, costates, the terminal multiplier, and per row its slack s, its
/// elastic violation t and its multiplier λ.
struct Iterate {
    x: Vec<StateVector>,
    u: Vec<ControlVector>,
    costate: Vec<StateVector>,
    nu: StateVector,
    s: PerRow,
    t: PerRow,
    lam: PerRow,
}

/// The residuals of an iterate.
struct Residuals {
    /// Row residuals value + t − s.
    r_p: PerRow,
    /// The mean complementarity product.
    mu: f64,
    /// Their sum.
    gap: f64,
    largest_product: f64,
    /// Gradient of the cost minus the rows' multipliers, per stage.
    grad_x: Vec<StateVector>,
    grad_u: Vec<ControlVector>,
}

/// The Newton system of one iteration, shared by predictor and corrector: the barrier-augmented
/// cost blocks (factorized into the caller's [`Factorization`]) and the dynamics' offsets.
struct Condensed {
    blocks: Vec<Blocks>,
    final_xx: StateMatrix,
    offsets: Vec<StateVector>,
    e0: StateVector,
    e_n: Option<StateVector>,
}

/// A Newton direction: states, controls, costates, ν (full values), and the steps of s, λ, t.
struct Newton {
    dx: Vec<StateVector>,
    du: Vec<ControlVector>,
    pi: Vec<StateVector>,
    nu_new: StateVector,
    ds: PerRow,
    dl: PerRow,
    dt: PerRow,
}

impl<'a> Ipm<'a> {
    fn new(qp: &'a OcpQp, settings: &'a IpmSettings, delta: f64) -> Self {
        let n = qp.stages.len();
        let rho = if qp.terminal.is_some() {
            settings.terminal_penalty
        } else {
            0.0
        };
        let rows_of = |k: usize| -> &[Row] {
            if k < n {
                &qp.stages[k].rows
            } else {
                &qp.final_rows
            }
        };
        let start: Rc<[usize]> = std::iter::once(0)
            .chain((0..=n).scan(0, |end, k| {
                *end += rows_of(k).len();
                Some(*end)
            }))
            .collect();
        let row_parts: Vec<Vec<(bool, bool)>> = (0..=n)
            .map(|k| rows_of(k).iter().map(parts).collect())
            .collect();
        let m: usize = start.last().copied().unwrap_or(0)
            + (0..=n)
                .map(|k| rows_of(k).iter().filter(|r| r.elastic.is_some()).count())
                .sum::<usize>();
        Self {
            qp,
            settings,
            n,
            rho,
            delta,
            start,
            row_parts,
            m,
        }
    }

    #[inline(always)]
    fn rows_of(&self, k: usize) -> &'a [Row] {
        if k < self.n {
            &self.qp.stages[k].rows
        } else {
            &self.qp.final_rows
        }
    }

    /// The elastic weight of row i of stage k.
    #[inline(always)]
    fn weight_of(&self, k: usize, i: usize) -> Option<f64> {
        self.rows_of(k)[i].elastic
    }

    #[inline(always)]
    fn control(&self, u: &[ControlVector], k: usize) -> ControlVector {
        if k < self.n {
            u[k]
        } else {
            ControlVector::zeros()
        }
    }

    /// x₀ as given, the rest zero; slacks s = max(value, 1), λ = 1 (elastic rows: t = 1,
    /// λ = min(ν/2, 1)), unless `given` (and of the QP's shape).
    #[inline(always)]
    fn initial_iterate(&self, given: Option<Start>) -> Iterate {
        let (qp, n) = (self.qp, self.n);
        let mut x = vec![StateVector::zeros(); n + 1];
        let u = vec![ControlVector::zeros(); n];
        x[0] = qp.initial;
        let fits = |v: &[Vec<f64>]| {
            v.len() == n + 1 && (0..=n).all(|k| v[k].len() == self.rows_of(k).len())
        };
        let given = given.filter(|w| fits(w.multipliers) && fits(w.slacks));
        let s = PerRow::from_fn(&self.start, |k, i| match given {
            Some(w) => w.slacks[k][i],
            None => {
                let uk = if k < n { u[k] } else { ControlVector::zeros() };
                row_value(&self.rows_of(k)[i], &x[k], &uk).max(1.0)
            }
        });
        // Elastic rows (the ℓ1 elastic form of SNOPT's elastic mode): value + t − s = 0 with
        // t ≥ 0 at cost ν t; t's own multiplier w = ν − λ is kept implicit, so 0 < λ < ν.
        let t = PerRow::from_fn(&self.start, |k, i| {
            if self.rows_of(k)[i].elastic.is_some() {
                1.0
            } else {
                0.0
            }
        });
        let lam = PerRow::from_fn(&self.start, |k, i| {
            match (self.rows_of(k)[i].elastic, given) {
                (Some(nu), _) => (nu / 2.0).min(1.0),
                (None, Some(w)) => w.multipliers[k][i],
                (None, None) => 1.0,
            }
        });
        Iterate {
            x,
            u,
            costate: vec![StateVector::zeros(); n],
            nu: StateVector::zeros(),
            s,
            t,
            lam,
        }
    }

    /// Every complementarity product s λ, and t w for the elastic rows.
    #[inline(always)]
    fn products(&self, it: &Iterate) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.m);
        for k in 0..=self.n {
            for i in 0..it.s[k].len() {
                out.push(it.s[k][i] * it.lam[k][i]);
                if let Some(nu) = self.weight_of(k, i) {
                    out.push(it.t[k][i] * (nu - it.lam[k][i]));
                }
            }
        }
        out
    }

    #[inline(always)]
    fn residuals(&self, it: &Iterate) -> Residuals {
        let (qp, n, delta) = (self.qp, self.n, self.delta);
        let (x, u) = (&it.x, &it.u);
        let r_p = PerRow::from_fn(&self.start, |k, i| {
            let uk = self.control(u, k);
            row_value(&self.rows_of(k)[i], &x[k], &uk) + it.t[k][i] - it.s[k][i]
        });
        let pairs = self.products(it);
        let gap: f64 = pairs.iter().sum();
        let mu = if self.m > 0 { gap / self.m as f64 } else { 0.0 };
        // Termination asks every product sᵢλᵢ (and tᵢwᵢ) to be small, not only their mean.
        let largest_product = pairs.iter().copied().fold(0.0f64, f64::max);
        let mut grad_x = vec![StateVector::zeros(); n + 1];
        let mut grad_u = vec![ControlVector::zeros(); n];
        for k in 0..n {
            let st = &qp.stages[k];
            grad_x[k] = st.q_xx * x[k] + st.q_ux.transpose() * u[k] + st.q_x;
            if k > 0 {
                grad_x[k] += x[k] * delta;
            }
            grad_u[k] = st.q_ux * x[k] + st.q_uu * u[k] + st.q_u + u[k] * delta;
        }
        grad_x[n] = qp.final_xx * x[n] + qp.final_x + x[n] * delta;
        for k in 0..=n {
            for ((r, l), &(hx, hu)) in self
                .rows_of(k)
                .iter()
                .zip(&it.lam[k])
                .zip(&self.row_parts[k])
            {
                if hx {
                    grad_x[k] -= r.x * *l;
                }
                if hu && k < n {
                    grad_u[k] -= r.u * *l;
                }
            }
        }
        Residuals {
            r_p,
            mu,
            gap,
            largest_product,
            grad_x,
            grad_u,
        }
    }

    /// The convergence measure: stationarity at the free states and controls (relative to the
    /// multipliers' size), dynamics, final state, rows and every product. With `single` (one
    /// Newton step, which never stops early) the stationarity and dynamics are not formed.
    #[inline(always)]
    fn residual(&self, it: &Iterate, r: &Residuals, single: bool) -> f64 {
        let (qp, n) = (self.qp, self.n);
        let (x, u, costate) = (&it.x, &it.u, &it.costate);
        let mut stationarity = 0.0f64;
        let mut dynamics = 0.0f64;
        for k in (0..n).filter(|_| !single) {
            let st = &qp.stages[k];
            let su = r.grad_u[k] + st.b.transpose() * costate[k];
            stationarity = stationarity.max(su.amax());
            if k > 0 {
                let sx = r.grad_x[k] + st.a.transpose() * costate[k] - costate[k - 1];
                stationarity = stationarity.max(sx.amax());
            }
            let d = st.a * x[k] + st.b * u[k] + st.c - x[k + 1];
            dynamics = dynamics.max(d.amax());
        }
        if qp.terminal.is_none() && n > 0 {
            stationarity = stationarity.max((r.grad_x[n] - costate[n - 1]).amax());
        }
        let terminal_error = qp.terminal.map_or(0.0, |t| (t - x[n]).amax());
        let row_error = r.r_p.values.iter().fold(0.0f64, |acc, v| acc.max(v.abs()));
        // Stationarity relative to the multipliers' size: it is a sum of terms that large, and
        // rounding leaves residuals in proportion.
        let scale = costate
            .iter()
            .map(|p| p.amax())
            .chain(it.lam.values.iter().copied())
            .fold(1.0 + it.nu.amax(), f64::max);
        (stationarity / scale)
            .max(dynamics)
            .max(terminal_error)
            .max(row_error)
            .max(r.largest_product)
    }

    fn solution(it: &Iterate, iterations: u32) -> OcpSolution {
        OcpSolution {
            x: it.x.clone(),
            u: it.u.clone(),
            costate: it.costate.clone(),
            terminal_multiplier: it.nu,
            row_multipliers: it.lam.to_nested(),
            elastic_slacks: it.t.to_nested(),
            iterations,
        }
    }

    /// The row's weight in the condensed system: λ/s, or 1/(s/λ + t/w) for an elastic row.
    #[inline(always)]
    fn row_weight(&self, it: &Iterate, k: usize, i: usize) -> f64 {
        let (s, t, lam) = (&it.s, &it.t, &it.lam);
        match self.weight_of(k, i) {
            None => lam[k][i] / s[k][i],
            Some(nu) => 1.0 / (s[k][i] / lam[k][i] + t[k][i] / (nu - lam[k][i])),
        }
    }

    /// What the complementarity targets add to the row's residual: r_c/λ, and −r_c2/w if elastic.
    #[inline(always)]
    fn row_shift(&self, it: &Iterate, k: usize, i: usize, r_c: f64, r_c2: f64) -> f64 {
        let lam = &it.lam;
        match self.weight_of(k, i) {
            None => r_c / lam[k][i],
            Some(nu) => r_c / lam[k][i] - r_c2 / (nu - lam[k][i]),
        }
    }

    /// The barrier-augmented Hessian blocks factorized into `fac`, and the dynamics' offsets.
    #[inline(always)]
    fn condense(&self, it: &Iterate, fac: &mut Factorization) -> Result<Condensed, RiccatiError> {
        let (qp, n, delta) = (self.qp, self.n, self.delta);
        let (x, u) = (&it.x, &it.u);
        let mut blocks: Vec<Blocks> = qp
            .stages
            .iter()
            .enumerate()
            .map(|(k, st)| Blocks {
                q_xx: if k > 0 {
                    st.q_xx + StateMatrix::identity() * delta
                } else {
                    st.q_xx
                },
                q_ux: st.q_ux,
                q_uu: st.q_uu + ControlMatrix::identity() * delta,
            })
            .collect();
        let mut final_xx = qp.final_xx + StateMatrix::identity() * delta;
        for (k, parts_k) in self.row_parts.iter().enumerate() {
            for (i, (r, &(hx, hu))) in self.rows_of(k).iter().zip(parts_k).enumerate() {
                let w = self.row_weight(it, k, i);
                if let Some(b) = blocks.get_mut(k) {
                    if hx {
                        add_outer(&mut b.q_xx, w, &r.x, &r.x);
                    }
                    if hx && hu {
                        add_outer(&mut b.q_ux, w, &r.u, &r.x);
                    }
                    if hu {
                        add_outer(&mut b.q_uu, w, &r.u, &r.u);
                    }
                } else if hx {
                    add_outer(&mut final_xx, w, &r.x, &r.x);
                }
            }
        }
        factorize(qp, &blocks, &final_xx, self.rho, fac)?;
        let offsets: Vec<StateVector> = (0..n)
            .map(|k| {
                let st = &qp.stages[k];
                st.a * x[k] + st.b * u[k] + st.c - x[k + 1]
            })
            .collect();
        Ok(Condensed {
            blocks,
            final_xx,
            offsets,
            e0: qp.initial - x[0],
            e_n: qp.terminal.map(|t| t - x[n]),
        })
    }

    /// One Newton direction for complementarity targets r_c (s∘λ − target) and r_c2 (t∘w − target,
    /// elastic rows), with one step of iterative refinement once the gap is small.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn newton(
        &self,
        it: &Iterate,
        res: &Residuals,
        sys: &Condensed,
        fac: &Factorization,
        r_c: &PerRow,
        r_c2: &PerRow,
    ) -> Newton {
        let (qp, n, rho) = (self.qp, self.n, self.rho);
        let mut g_x = res.grad_x.clone();
        let mut g_u = res.grad_u.clone();
        for k in 0..=n {
            for (i, r) in self.rows_of(k).iter().enumerate() {
                let extra = self.row_weight(it, k, i)
                    * (res.r_p[k][i] + self.row_shift(it, k, i, r_c[k][i], r_c2[k][i]));
                let (hx, hu) = self.row_parts[k][i];
                if hx {
                    g_x[k] += r.x * extra;
                }
                if hu && k < n {
                    g_u[k] += r.u * extra;
                }
            }
        }
        let (mut dx, mut du, mut pi, mut nu_new) =
            solve_lq(qp, fac, &g_x, &g_u, &sys.offsets, &sys.e0, sys.e_n, rho);
        if res.mu < self.settings.refine_below_gap {
            self.refine(
                sys,
                fac,
                (&g_x, &g_u),
                (&mut dx, &mut du, &mut pi, &mut nu_new),
            );
        }
        let (ds, dl, dt) = self.row_steps(it, res, (&dx, &du), r_c, r_c2);
        self.recover_costates(it, (&dx, &du), &dl, &mut pi);
        Newton {
            dx,
            du,
            pi,
            nu_new,
            ds,
            dl,
            dt,
        }
    }

    /// One step of iterative refinement on the condensed system, with the same factorization.
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn refine(
        &self,
        sys: &Condensed,
        fac: &Factorization,
        (g_x, g_u): (&[StateVector], &[ControlVector]),
        (dx, du, pi, nu_new): (
            &mut Vec<StateVector>,
            &mut Vec<ControlVector>,
            &mut Vec<StateVector>,
            &mut StateVector,
        ),
    ) {
        let (qp, n, rho) = (self.qp, self.n, self.rho);
        let e_n = sys.e_n;
        let mut r_x = vec![StateVector::zeros(); n + 1];
        let mut r_u = vec![ControlVector::zeros(); n];
        let mut defect = vec![StateVector::zeros(); n];
        for k in 0..n {
            let (b, st) = (&sys.blocks[k], &qp.stages[k]);
            r_u[k] = b.q_uu * du[k] + b.q_ux * dx[k] + g_u[k] + st.b.transpose() * pi[k];
            if k > 0 {
                r_x[k] =
                    b.q_xx * dx[k] + b.q_ux.transpose() * du[k] + g_x[k] + st.a.transpose() * pi[k]
                        - pi[k - 1];
            }
            defect[k] = st.a * dx[k] + st.b * du[k] + sys.offsets[k] - dx[k + 1];
        }
        if n > 0 {
            r_x[n] = sys.final_xx * dx[n] + g_x[n] + *nu_new - pi[n - 1]
                + e_n.map_or(StateVector::zeros(), |t| (dx[n] - t) * rho);
        }
        let (cx, cu, cpi, cnu) = solve_lq(
            qp,
            fac,
            &r_x,
            &r_u,
            &defect,
            &StateVector::zeros(),
            e_n.map(|t| t - dx[n]),
            rho,
        );
        for k in 0..=n {
            dx[k] += cx[k];
            if k < n {
                du[k] += cu[k];
                pi[k] += cpi[k];
            }
        }
        *nu_new += cnu;
    }

    /// The steps of the rows' slacks, multipliers and elastic violations from the primal step.
    #[inline(always)]
    fn row_steps(
        &self,
        it: &Iterate,
        res: &Residuals,
        (dx, du): (&[StateVector], &[ControlVector]),
        r_c: &PerRow,
        r_c2: &PerRow,
    ) -> (PerRow, PerRow, PerRow) {
        let n = self.n;
        let (s, t, lam, r_p) = (&it.s, &it.t, &it.lam, &res.r_p);
        let mut ds = PerRow::from_fn(&self.start, |_, _| 0.0);
        let mut dl = ds.clone();
        let mut dt = ds.clone();
        for k in 0..=n {
            let duk = if k < n { du[k] } else { ControlVector::zeros() };
            for (i, r) in self.rows_of(k).iter().enumerate() {
                let dv = r.x.dot(&dx[k]) + r.u.dot(&duk);
                match self.weight_of(k, i) {
                    None => {
                        let dsi = dv + r_p[k][i];
                        ds[k][i] = dsi;
                        dl[k][i] = -(r_c[k][i] + lam[k][i] * dsi) / s[k][i];
                    }
                    Some(nu) => {
                        let dli = -self.row_weight(it, k, i)
                            * (dv + r_p[k][i] + self.row_shift(it, k, i, r_c[k][i], r_c2[k][i]));
                        ds[k][i] = (-r_c[k][i] - s[k][i] * dli) / lam[k][i];
                        dl[k][i] = dli;
                        dt[k][i] = (-r_c2[k][i] + t[k][i] * dli) / (nu - lam[k][i]);
                    }
                }
            }
        }
        (ds, dl, dt)
    }

    /// The costates from the stationarity of the full-step point in the states, backwards from
    /// the final one: the Riccati form π = Px + p loses digits once barrier weights are huge.
    #[inline(always)]
    fn recover_costates(
        &self,
        it: &Iterate,
        (dx, du): (&[StateVector], &[ControlVector]),
        dl: &PerRow,
        pi: &mut [StateVector],
    ) {
        let (qp, n, delta) = (self.qp, self.n, self.delta);
        for k in (1..n).rev() {
            let st = &qp.stages[k];
            let (xk, uk) = (it.x[k] + dx[k], it.u[k] + du[k]);
            let mut g = st.q_xx * xk
                + xk * delta
                + st.q_ux.transpose() * uk
                + st.q_x
                + st.a.transpose() * pi[k];
            for (i, r) in st.rows.iter().enumerate() {
                if self.row_parts[k][i].0 {
                    g -= r.x * (it.lam[k][i] + dl[k][i]);
                }
            }
            pi[k - 1] = g;
        }
    }

    /// The longest step along (ds, dλ, dt) that keeps s, λ, t and w = ν − λ nonnegative (at most 1).
    #[inline(always)]
    fn max_step(&self, it: &Iterate, ds: &PerRow, dl: &PerRow, dt: &PerRow) -> f64 {
        let (s, t, lam) = (&it.s, &it.t, &it.lam);
        let mut alpha = 1.0f64;
        for k in 0..=self.n {
            for i in 0..s[k].len() {
                if ds[k][i] < 0.0 {
                    alpha = alpha.min(-s[k][i] / ds[k][i]);
                }
                if dl[k][i] < 0.0 {
                    alpha = alpha.min(-lam[k][i] / dl[k][i]);
                }
                if let Some(nu) = self.weight_of(k, i) {
                    if dt[k][i] < 0.0 {
                        alpha = alpha.min(-t[k][i] / dt[k][i]);
                    }
                    // w = ν − λ falls by dλ.
                    if dl[k][i] > 0.0 {
                        alpha = alpha.min((nu - lam[k][i]) / dl[k][i]);
                    }
                }
            }
        }
        alpha
    }

    /// The Newton step towards sλ = `target` alone (one step of a barrier method).
    #[inline(always)]
    fn barrier_step(
        &self,
        it: &Iterate,
        res: &Residuals,
        sys: &Condensed,
        fac: &Factorization,
        target: f64,
    ) -> BarrierDirection {
        let (s, lam) = (&it.s, &it.lam);
        let r_c = PerRow::from_fn(&self.start, |k, i| s[k][i] * lam[k][i] - target);
        let zero = PerRow::from_fn(&self.start, |_, _| 0.0);
        let d = self.newton(it, res, sys, fac, &r_c, &zero);
        BarrierDirection {
            x: it.x.iter().zip(&d.dx).map(|(a, b)| a + b).collect(),
            u: d.du,
            costate: d.pi,
            terminal_multiplier: d.nu_new,
            slack_step: d.ds.to_nested(),
            multiplier_step: d.dl.to_nested(),
        }
    }

    /// Mehrotra's predictor (the affine step) and corrector (centred at σμ, σ = (affine gap /
    /// gap)³, with the second-order term of the products).
    #[inline(always)]
    fn predictor_corrector(
        &self,
        it: &Iterate,
        res: &Residuals,
        sys: &Condensed,
        fac: &Factorization,
    ) -> Newton {
        let (s, t, lam) = (&it.s, &it.t, &it.lam);
        let r_c_affine = PerRow::from_fn(&self.start, |k, i| s[k][i] * lam[k][i]);
        let r_c2_affine = PerRow::from_fn(&self.start, |k, i| {
            self.weight_of(k, i)
                .map_or(0.0, |nu| t[k][i] * (nu - lam[k][i]))
        });
        let affine = self.newton(it, res, sys, fac, &r_c_affine, &r_c2_affine);
        if self.m == 0 {
            return affine;
        }
        let alpha = self.max_step(it, &affine.ds, &affine.dl, &affine.dt);
        let (ds, dl, dt) = (&affine.ds, &affine.dl, &affine.dt);
        let mut gap_affine = 0.0;
        for k in 0..=self.n {
            for i in 0..s[k].len() {
                gap_affine += (s[k][i] + alpha * ds[k][i]) * (lam[k][i] + alpha * dl[k][i]);
                if let Some(nu) = self.weight_of(k, i) {
                    gap_affine +=
                        (t[k][i] + alpha * dt[k][i]) * (nu - lam[k][i] - alpha * dl[k][i]);
                }
            }
        }
        let sigma_c = (gap_affine / res.gap).powi(3).clamp(0.0, 1.0);
        // Centring never aims below a tenth of the tolerance: a smaller gap only inflates the
        // barrier weights of the active rows and costs digits in the multipliers.
        let target = (sigma_c * res.mu).max(0.1 * self.settings.tolerance);
        let r_c = PerRow::from_fn(&self.start, |k, i| {
            s[k][i] * lam[k][i] + ds[k][i] * dl[k][i] - target
        });
        let r_c2 = PerRow::from_fn(&self.start, |k, i| {
            self.weight_of(k, i).map_or(0.0, |nu| {
                t[k][i] * (nu - lam[k][i]) - dt[k][i] * dl[k][i] - target
            })
        });
        self.newton(it, res, sys, fac, &r_c, &r_c2)
    }
}

impl Iterate {
    /// The iterate moved by α along `d`; the costates and ν blended towards the direction's.
    #[inline(always)]
    fn advance(&mut self, d: &Newton, alpha: f64) {
        let n = self.u.len();
        for k in 0..=n {
            self.x[k] += d.dx[k] * alpha;
            if k < n {
                self.u[k] += d.du[k] * alpha;
                self.costate[k] = self.costate[k] * (1.0 - alpha) + d.pi[k] * alpha;
            }
            for i in 0..self.s[k].len() {
                self.s[k][i] += alpha * d.ds[k][i];
                self.lam[k][i] += alpha * d.dl[k][i];
                self.t[k][i] += alpha * d.dt[k][i];
            }
        }
        self.nu = self.nu * (1.0 - alpha) + d.nu_new * alpha;
    }
}

/// Mehrotra's iterations to a solution, or with `single` = μ one Newton step towards sλ = μ.
#[multiversion::multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn interior_point(
    qp: &OcpQp,
    settings: &IpmSettings,
    start_from: Option<Start>,
    single: Option<f64>,
    delta: f64,
) -> Result<Outcome, RiccatiError> {
    let ipm = Ipm::new(qp, settings, delta);
    let mut it = ipm.initial_iterate(start_from);
    let mut fac = Factorization::with_stages(ipm.n);
    let mut residual = f64::INFINITY;
    let mut best: Option<(f64, OcpSolution)> = None;
    for iteration in 0..settings.max_iterations {
        let res = ipm.residuals(&it);
        residual = ipm.residual(&it, &res, single.is_some());
        let done = residual <= settings.tolerance && iteration > 0;
        // Only an acceptable iterate can be returned, so only those are copied.
        let better = residual <= settings.acceptable_tolerance
            && residual < best.as_ref().map_or(f64::INFINITY, |b| b.0);
        if done || (iteration > 0 && better) {
            let solution = Ipm::solution(&it, iteration);
            if done {
                return Ok(Outcome::Solved(solution));
            }
            best = Some((residual, solution));
        }
        let sys = ipm.condense(&it, &mut fac)?;
        if let Some(target) = single {
            return Ok(Outcome::Direction(
                ipm.barrier_step(&it, &res, &sys, &fac, target),
            ));
        }
        let step = ipm.predictor_corrector(&it, &res, &sys, &fac);
        let alpha = if ipm.m > 0 {
            (settings.boundary_fraction * ipm.max_step(&it, &step.ds, &step.dl, &step.dt)).min(1.0)
        } else {
            1.0
        };
        it.advance(&step, alpha);
    }
    match best {
        Some((r, mut solution)) if r <= settings.acceptable_tolerance => {
            solution.iterations = settings.max_iterations;
            Ok(Outcome::Solved(solution))
        }
        _ => Err(RiccatiError::NotConverged {
            iterations: settings.max_iterations,
            residual,
        }),
    }
}
