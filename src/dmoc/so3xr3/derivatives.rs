//! The 9-entry form's residuals and their derivatives: the discrete equations, their Jacobian, the
//! obstacle rows, and the Hessian of the Lagrangian (with the step-local augmentation for Clarabel).

use super::*;

/// ∂cay(x)/∂x_m for m = 0, 1, 2.
pub(super) fn dcay_dx(x: &Vector3<f64>) -> [Matrix3<f64>; 3] {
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
pub(super) fn dcay_dxdx(x: &Vector3<f64>) -> [[Matrix3<f64>; 3]; 3] {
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

impl So3xr3Problem {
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
}
