//! A solution checked by flying it: re-simulated by the LGVI from its controls, and flown by the
//! geometric controller in the simulator against the obstacles.

use super::*;

impl So3xr3Problem {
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
}
