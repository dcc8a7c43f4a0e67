//! Tracking controllers from a position, velocity, acceleration and yaw reference to thrust and body
//! moments, then to saturated rotor speeds: the geometric tracking controller on SE(3) of Lee, Leok and
//! McClamroch (CDC 2010), and a cascaded PID position controller with a PD attitude loop — the simpler
//! scheme the thesis flew on its Crazyflies (ch. 6). World z up.

use nalgebra::{Matrix3, Vector3, Vector4};

use super::quadrotor::{G, QuadrotorParams};
use super::rigid_body::BodyState;
use crate::geometry::lie::vee;

/// A flat-output reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reference {
    /// m.
    pub position: Vector3<f64>,
    /// m/s.
    pub velocity: Vector3<f64>,
    /// m/s².
    pub acceleration: Vector3<f64>,
    /// Heading, rad.
    pub yaw: f64,
}

/// The controller's output: commanded squared rotor speeds (rpm², within the limits) and the wrench
/// (thrust N, body moments N·m) they were computed from before saturation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    pub squared_speeds: Vector4<f64>,
    pub thrust: f64,
    pub moments: Vector3<f64>,
}

/// Gains, normalized by mass and inertia so the same values suit a Crazyflie and a Hummingbird.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometricGains {
    /// Position gain per unit mass, 1/s².
    pub position: f64,
    /// Velocity gain per unit mass, 1/s.
    pub velocity: f64,
    /// Attitude gain per unit inertia, 1/s².
    pub attitude: f64,
    /// Angular-rate gain per unit inertia, 1/s.
    pub angular_rate: f64,
}

impl Default for GeometricGains {
    /// Outer loop ω ≈ 2.5 rad/s, inner loop ω ≈ 20 rad/s, both near critical damping.
    fn default() -> Self {
        Self {
            position: 6.0,
            velocity: 4.5,
            attitude: 400.0,
            angular_rate: 36.0,
        }
    }
}

/// Converts a desired thrust and body moments to squared rotor speeds within the vehicle's limits.
/// Thrust is kept first: moments are scaled down until every rotor fits (no NaN for any finite input).
pub fn allocate(params: &QuadrotorParams, thrust: f64, moments: &Vector3<f64>) -> Vector4<f64> {
    let (lo, hi) = params.squared_speed_limits();
    let thrust = if thrust.is_finite() {
        thrust.clamp(
            4.0 * params.thrust_coefficient * lo,
            4.0 * params.thrust_coefficient * hi,
        )
    } else {
        params.weight()
    };
    let moments = if moments.iter().all(|m| m.is_finite()) {
        *moments
    } else {
        Vector3::zeros()
    };
    let mut scale = 1.0;
    for _ in 0..40 {
        let u = params.squared_speeds_for(&Vector4::new(
            thrust,
            moments.x * scale,
            moments.y * scale,
            moments.z * scale,
        ));
        if u.iter()
            .all(|&x| x >= lo - 1e-9 * hi && x <= hi * (1.0 + 1e-9))
        {
            return u.map(|x| x.clamp(lo, hi));
        }
        scale *= 0.7;
    }
    params
        .squared_speeds_for(&Vector4::new(thrust, 0.0, 0.0, 0.0))
        .map(|x| x.clamp(lo, hi))
}

/// The desired attitude with body z along `thrust_direction` and heading `yaw` (Lee et al., eq 12–14);
/// falls back on the current heading where the construction degenerates.
fn desired_attitude(
    thrust_direction: &Vector3<f64>,
    yaw: f64,
    current: &Matrix3<f64>,
) -> Matrix3<f64> {
    let b3 = thrust_direction.normalize();
    let heading = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let mut b2 = b3.cross(&heading);
    if b2.norm() < 1e-6 {
        b2 = b3.cross(&current.column(0).into_owned());
        if b2.norm() < 1e-6 {
            b2 = b3
                .cross(&Vector3::x())
                .try_normalize(1e-9)
                .unwrap_or_else(Vector3::y);
        }
    }
    let b2 = b2.normalize();
    let b1 = b2.cross(&b3);
    Matrix3::from_columns(&[b1, b2, b3])
}

/// Geometric tracking control on SE(3) (Lee, Leok, McClamroch 2010), z up. The desired angular
/// velocity and its derivative are taken as zero (the reference is differentiated only to
/// acceleration), which keeps the exponential attitude convergence for smooth references.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometricController {
    pub gains: GeometricGains,
}

impl GeometricController {
    pub fn command(&self, params: &QuadrotorParams, s: &BodyState, r: &Reference) -> Command {
        let m = params.mass;
        let j = Matrix3::from_diagonal(&params.inertia);
        let (ex, ev) = (s.position - r.position, s.velocity - r.velocity);
        let force = -ex * (self.gains.position * m) - ev * (self.gains.velocity * m)
            + Vector3::z() * (m * G)
            + r.acceleration * m;
        let force = if force.norm() < 1e-9 {
            Vector3::z() * (m * G)
        } else {
            force
        };
        let rot = s.world_from_body;
        let rd = desired_attitude(&force, r.yaw, &rot);
        let thrust = force.dot(&rot.column(2));
        // e_R = ½ (R_dᵀR − RᵀR_d)^∨ (our `vee` takes the skew part, so it is the plain inverse of hat here).
        let er = vee(&(rd.transpose() * rot - rot.transpose() * rd)) * 0.5;
        let w = s.angular_velocity;
        let moments =
            j * (-er * self.gains.attitude - w * self.gains.angular_rate) + w.cross(&(j * w));
        Command {
            squared_speeds: allocate(params, thrust, &moments),
            thrust,
            moments,
        }
    }
}

/// Gains of the cascaded PID position controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidGains {
    /// 1/s².
    pub kp: f64,
    /// 1/s³.
    pub ki: f64,
    /// 1/s.
    pub kd: f64,
    /// Attitude PD per unit inertia: proportional 1/s², derivative 1/s.
    pub attitude_kp: f64,
    pub attitude_kd: f64,
    /// Largest tilt commanded, rad.
    pub max_tilt: f64,
}

impl Default for PidGains {
    fn default() -> Self {
        Self {
            kp: 5.0,
            ki: 1.0,
            kd: 4.0,
            attitude_kp: 400.0,
            attitude_kd: 36.0,
            max_tilt: 0.6,
        }
    }
}

/// Cascaded PID: position PID with acceleration feed-forward → tilt and thrust → PD on roll, pitch, yaw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidController {
    pub gains: PidGains,
    integral: Vector3<f64>,
}

impl PidController {
    pub fn new(gains: PidGains) -> Self {
        Self {
            gains,
            integral: Vector3::zeros(),
        }
    }

    /// One control update; `dt` is the time since the previous one (for the integral), s.
    pub fn command(
        &mut self,
        params: &QuadrotorParams,
        s: &BodyState,
        r: &Reference,
        dt: f64,
    ) -> Command {
        let g = self.gains;
        let e = r.position - s.position;
        // Conditional integration (anti-windup): only near the reference, where it removes steady offsets.
        if e.norm() < 0.2 {
            self.integral = (self.integral + e * dt).map(|x| x.clamp(-1.0, 1.0));
        }
        let a = r.acceleration + e * g.kp + self.integral * g.ki + (r.velocity - s.velocity) * g.kd;
        // Small-angle inversion of the translational dynamics for the heading ψ.
        let (sy, cy) = r.yaw.sin_cos();
        let pitch_d = ((a.x * cy + a.y * sy) / G).clamp(-g.max_tilt, g.max_tilt);
        let roll_d = ((a.x * sy - a.y * cy) / G).clamp(-g.max_tilt, g.max_tilt);
        let rot = s.world_from_body;
        let (roll, pitch, yaw) = euler_zyx(&rot);
        let thrust = params.mass * (G + a.z) / (roll.cos() * pitch.cos()).max(0.3);
        let err = Vector3::new(roll_d - roll, pitch_d - pitch, wrap_angle(r.yaw - yaw));
        let j = Matrix3::from_diagonal(&params.inertia);
        let moments = j * (err * g.attitude_kp - s.angular_velocity * g.attitude_kd);
        Command {
            squared_speeds: allocate(params, thrust, &moments),
            thrust,
            moments,
        }
    }
}

/// Heading of a body about world z, rad (the yaw of [`euler_zyx`]).
pub fn heading(world_from_body: &Matrix3<f64>) -> f64 {
    euler_zyx(world_from_body).2
}

/// Roll, pitch, yaw (Z-Y-X Euler angles) of `world_from_body`.
pub fn euler_zyx(r: &Matrix3<f64>) -> (f64, f64, f64) {
    let pitch = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    (roll, pitch, yaw)
}

/// `a` wrapped into [−π, π), rad.
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI
}
