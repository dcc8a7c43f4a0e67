//! The vehicle simulator: fixed-step (default 500 Hz) LGVI physics of a quadrotor with optional
//! first-order motors, seeded sensor noise and wind, driven by a tracking controller. Deterministic for a
//! seed: all randomness comes from one ChaCha stream.

use nalgebra::{Matrix3, Vector3, Vector4};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::controller::{
    Command, GeometricController, GeometricGains, PidController, PidGains, Reference,
};
use super::lgvi::{Lgvi, LgviError, LgviSettings};
use super::quadrotor::{G, QuadrotorParams};
use super::rigid_body::{BodyState, Wrench};

/// Which controller flies the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControllerKind {
    Geometric(GeometricGains),
    Pid(PidGains),
}

/// Disturbances and sensing imperfections (all off by default).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbances {
    /// Standard deviation of the position measurement, m.
    pub position_noise: f64,
    /// Standard deviation of the velocity measurement, m/s.
    pub velocity_noise: f64,
    /// Mean wind force in the world frame, N.
    pub wind_mean: Vector3<f64>,
    /// Intensity of the gusts (Ornstein–Uhlenbeck, standard deviation of the force), N.
    pub gust_std: f64,
    /// Correlation time of the gusts, s.
    pub gust_time: f64,
}

impl Default for Disturbances {
    fn default() -> Self {
        Self {
            position_noise: 0.0,
            velocity_noise: 0.0,
            wind_mean: Vector3::zeros(),
            gust_std: 0.0,
            gust_time: 1.0,
        }
    }
}

/// Simulator settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSettings {
    /// Physics and control step, s. Default 1/500.
    pub step: f64,
    pub controller: ControllerKind,
    pub disturbances: Disturbances,
    /// Seed of the noise stream.
    pub seed: u64,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            step: 1.0 / 500.0,
            controller: ControllerKind::Geometric(GeometricGains::default()),
            disturbances: Disturbances::default(),
            seed: 0,
        }
    }
}

/// Everything observable about the vehicle at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// s.
    pub time: f64,
    pub state: BodyState,
    /// Actual rotor speeds, rpm.
    pub rotor_speeds: Vector4<f64>,
    pub command: Command,
}

enum ControllerState {
    Geometric(GeometricController),
    Pid(PidController),
}

/// A quadrotor you can step, query and record.
pub struct Vehicle {
    pub params: QuadrotorParams,
    pub settings: SimSettings,
    integrator: Lgvi,
    controller: ControllerState,
    state: BodyState,
    /// Actual squared rotor speeds, rpm².
    squared_speeds: Vector4<f64>,
    last_command: Command,
    gust: Vector3<f64>,
    time: f64,
    rng: ChaCha8Rng,
}

impl Vehicle {
    /// A vehicle hovering (rotors at hover speed) at `position` with heading `yaw`.
    pub fn hovering(
        params: QuadrotorParams,
        settings: SimSettings,
        position: Vector3<f64>,
        yaw: f64,
    ) -> Self {
        let rot = Matrix3::new(
            yaw.cos(),
            -yaw.sin(),
            0.0,
            yaw.sin(),
            yaw.cos(),
            0.0,
            0.0,
            0.0,
            1.0,
        );
        let hover = Vector4::repeat(params.hover_squared_speed());
        let weight = params.weight();
        let controller = match settings.controller {
            ControllerKind::Geometric(g) => {
                ControllerState::Geometric(GeometricController { gains: g })
            }
            ControllerKind::Pid(g) => ControllerState::Pid(PidController::new(g)),
        };
        Self {
            integrator: Lgvi::new(params.rigid_body(), LgviSettings::new(settings.step)),
            params,
            settings,
            controller,
            state: BodyState::at_rest(position, rot),
            squared_speeds: hover,
            last_command: Command {
                squared_speeds: hover,
                thrust: weight,
                moments: Vector3::zeros(),
            },
            gust: Vector3::zeros(),
            time: 0.0,
            rng: ChaCha8Rng::seed_from_u64(settings.seed),
        }
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn state(&self) -> &BodyState {
        &self.state
    }

    pub fn sample(&self) -> Sample {
        Sample {
            time: self.time,
            state: self.state,
            rotor_speeds: self.squared_speeds.map(|u| u.max(0.0).sqrt()),
            command: self.last_command,
        }
    }

    fn gaussian(&mut self, std: f64) -> f64 {
        if std <= 0.0 {
            return 0.0;
        }
        Normal::new(0.0, std).map_or(0.0, |n| n.sample(&mut self.rng))
    }

    /// Advances one step tracking `reference`.
    pub fn step(&mut self, reference: &Reference) -> Result<(), LgviError> {
        let h = self.settings.step;
        let d = self.settings.disturbances;
        // Measurement with noise → controller → motors.
        let mut measured = self.state;
        measured.position += Vector3::new(
            self.gaussian(d.position_noise),
            self.gaussian(d.position_noise),
            self.gaussian(d.position_noise),
        );
        measured.velocity += Vector3::new(
            self.gaussian(d.velocity_noise),
            self.gaussian(d.velocity_noise),
            self.gaussian(d.velocity_noise),
        );
        let command = match &mut self.controller {
            ControllerState::Geometric(c) => c.command(&self.params, &measured, reference),
            ControllerState::Pid(c) => c.command(&self.params, &measured, reference, h),
        };
        self.last_command = command;
        self.squared_speeds = match self.params.motor_time_constant {
            // First-order motors on the speed ω: ω ← ω + (ω_cmd − ω)(1 − e^(−h/τ)).
            Some(tau) if tau > 0.0 => {
                let alpha = 1.0 - (-h / tau).exp();
                let w = self.squared_speeds.map(|u| u.max(0.0).sqrt());
                let wc = command.squared_speeds.map(|u| u.sqrt());
                (w + (wc - w) * alpha).map(|x| x * x)
            }
            _ => command.squared_speeds,
        };
        // Gusts: Ornstein–Uhlenbeck with stationary standard deviation `gust_std`.
        if d.gust_std > 0.0 {
            let a = (-h / d.gust_time.max(h)).exp();
            let s = d.gust_std * (1.0 - a * a).sqrt();
            self.gust =
                self.gust * a + Vector3::new(self.gaussian(s), self.gaussian(s), self.gaussian(s));
        }
        let wrench = self.params.wrench_from_squared_speeds(&self.squared_speeds);
        let external = d.wind_mean + self.gust;
        let m = self.params.mass;
        let loads = |rot: &Matrix3<f64>, _: &Vector3<f64>| Wrench {
            force: rot.column(2) * wrench[0] - Vector3::z() * (m * G) + external,
            torque: Vector3::new(wrench[1], wrench[2], wrench[3]),
        };
        self.state = self.integrator.step(&self.state, &loads)?;
        self.time += h;
        Ok(())
    }
}

/// Reference maneuvers flown by `kestrel sim`, relative to a start position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Maneuver {
    /// Hold the start position.
    Hover,
    /// A 1 m step along x at t = 1 s.
    Step,
    /// A figure-eight of 1 m amplitude in the horizontal plane, period 8 s, eased in over the first period.
    Figure8,
}

impl Maneuver {
    /// The name the command line and file names use.
    pub fn name(self) -> &'static str {
        match self {
            Maneuver::Hover => "hover",
            Maneuver::Step => "step",
            Maneuver::Figure8 => "figure8",
        }
    }

    /// The reference at time `t` for a vehicle started at `start` with heading `yaw`.
    pub fn reference(&self, start: &Vector3<f64>, yaw: f64, t: f64) -> Reference {
        match self {
            Maneuver::Hover => Reference {
                position: *start,
                yaw,
                ..Reference::default()
            },
            Maneuver::Step => Reference {
                position: start + Vector3::x() * if t >= 1.0 { 1.0 } else { 0.0 },
                yaw,
                ..Reference::default()
            },
            Maneuver::Figure8 => {
                let period = 8.0;
                let w = std::f64::consts::TAU / period;
                // Amplitude eased in smoothly (C²) over the first period so the start is at rest.
                let (s, ds, dds) = ease(t / period);
                let (s, ds, dds) = (s, ds / period, dds / (period * period));
                let (x, dx, ddx) = ((w * t).sin(), w * (w * t).cos(), -w * w * (w * t).sin());
                let (y, dy, ddy) = (
                    (2.0 * w * t).sin() / 2.0,
                    w * (2.0 * w * t).cos(),
                    -2.0 * w * w * (2.0 * w * t).sin(),
                );
                let shape = Vector3::new(x, y, 0.0);
                let dshape = Vector3::new(dx, dy, 0.0);
                let ddshape = Vector3::new(ddx, ddy, 0.0);
                Reference {
                    position: start + shape * s,
                    velocity: dshape * s + shape * ds,
                    acceleration: ddshape * s + dshape * (2.0 * ds) + shape * dds,
                    yaw,
                }
            }
        }
    }
}

/// Smoothstep 3τ² − 2τ³ ... of degree 5 (C²) on [0, 1], with its first two derivatives.
fn ease(tau: f64) -> (f64, f64, f64) {
    if tau >= 1.0 {
        return (1.0, 0.0, 0.0);
    }
    let t = tau.max(0.0);
    (
        t * t * t * (10.0 - 15.0 * t + 6.0 * t * t),
        30.0 * t * t * (1.0 - t) * (1.0 - t),
        60.0 * t * (1.0 - t) * (1.0 - 2.0 * t),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fly(
        params: QuadrotorParams,
        settings: SimSettings,
        maneuver: Maneuver,
        seconds: f64,
    ) -> Vec<(f64, f64)> {
        let start = Vector3::new(0.0, 0.0, 1.0);
        let mut v = Vehicle::hovering(params, settings, start, 0.0);
        let mut errors = Vec::new();
        while v.time() < seconds {
            let r = maneuver.reference(&start, 0.0, v.time());
            v.step(&r).expect("steps");
            let e =
                (v.state().position - maneuver.reference(&start, 0.0, v.time()).position).norm();
            assert!(e.is_finite() && v.sample().rotor_speeds.iter().all(|w| w.is_finite()));
            errors.push((v.time(), e));
        }
        errors
    }

    fn max_after(errors: &[(f64, f64)], t0: f64) -> f64 {
        errors
            .iter()
            .filter(|(t, _)| *t >= t0)
            .map(|(_, e)| *e)
            .fold(0.0, f64::max)
    }

    #[test]
    fn a_one_metre_step_converges_with_both_controllers_and_both_vehicles() {
        for params in [QuadrotorParams::hummingbird(), QuadrotorParams::crazyflie()] {
            for controller in [
                ControllerKind::Geometric(GeometricGains::default()),
                ControllerKind::Pid(PidGains::default()),
            ] {
                let settings = SimSettings {
                    controller,
                    ..SimSettings::default()
                };
                let errors = fly(params.clone(), settings, Maneuver::Step, 8.0);
                assert!(
                    max_after(&errors, 1.0) <= 1.3,
                    "overshoot bounded: {}",
                    max_after(&errors, 1.0)
                );
                assert!(
                    max_after(&errors, 6.0) < 0.03,
                    "{controller:?}: settles, error {}",
                    max_after(&errors, 6.0)
                );
            }
        }
    }

    #[test]
    fn the_figure_eight_is_tracked_with_bounded_error() {
        let errors = fly(
            QuadrotorParams::hummingbird(),
            SimSettings::default(),
            Maneuver::Figure8,
            24.0,
        );
        assert!(
            max_after(&errors, 0.0) < 0.15,
            "max error {}",
            max_after(&errors, 0.0)
        );
        assert!(
            max_after(&errors, 16.0) < 0.1,
            "steady error {}",
            max_after(&errors, 16.0)
        );
    }

    #[test]
    fn saturation_never_produces_nans_and_respects_the_limits() {
        let params = QuadrotorParams::crazyflie();
        let start = Vector3::new(0.0, 0.0, 1.0);
        let mut v = Vehicle::hovering(params.clone(), SimSettings::default(), start, 0.0);
        let wild = Reference {
            position: Vector3::new(100.0, -50.0, 80.0),
            velocity: Vector3::new(30.0, 0.0, -30.0),
            acceleration: Vector3::new(0.0, 0.0, -50.0),
            yaw: 3.0,
        };
        for _ in 0..2000 {
            v.step(&wild).expect("steps");
            let w = v.sample().rotor_speeds;
            assert!(w.iter().all(|x| x.is_finite()
                && *x >= params.rotor_speed_min - 1e-6
                && *x <= params.rotor_speed_max + 1e-6));
            assert!(v.state().position.iter().all(|x| x.is_finite()));
        }
    }

    #[test]
    fn runs_are_deterministic_for_a_seed_and_noise_changes_with_it() {
        let settings = SimSettings {
            disturbances: Disturbances {
                position_noise: 0.01,
                velocity_noise: 0.02,
                wind_mean: Vector3::new(0.2, 0.0, 0.0),
                gust_std: 0.1,
                gust_time: 0.5,
            },
            seed: 3,
            ..SimSettings::default()
        };
        let run = |s: SimSettings| {
            let mut v = Vehicle::hovering(
                QuadrotorParams::hummingbird(),
                s,
                Vector3::new(0.0, 0.0, 1.0),
                0.0,
            );
            for _ in 0..1000 {
                v.step(&Maneuver::Hover.reference(&Vector3::new(0.0, 0.0, 1.0), 0.0, v.time()))
                    .expect("steps");
            }
            v.state().position
        };
        assert_eq!(run(settings), run(settings));
        assert_ne!(
            run(settings),
            run(SimSettings {
                seed: 4,
                ..settings
            })
        );
        assert!(
            (run(settings) - Vector3::new(0.0, 0.0, 1.0)).norm() < 0.2,
            "still near the hover point"
        );
    }
}
