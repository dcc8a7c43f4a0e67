//! The 9-entry form as a nonlinear program for `optim::sqp` (solved with Clarabel QPs).

use super::*;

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
    pub(super) fn traj(&self, x: &[f64]) -> DiscreteTrajectory {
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
