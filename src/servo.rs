//! The corridor navigator (thesis ch. 5, after Faragasso et al., ICRA 2013, and Paolillo et al.,
//! Autonomous Robots 2017): a straight corridor flown by the camera alone. The camera's two features —
//! x_v, the abscissa of the vanishing point of the floor guidelines, and x_m, that of their middle
//! point on a fixed image row — are regulated to zero with the yaw rate ω and the lateral velocity ν,
//! at a forward speed v set from outside.
//!
//! # The model
//!
//! In the corridor's frame (axis along x, y to the left, floor at z = 0) the vehicle flies at height
//! h with heading θ relative to the axis; the camera is pitched down by φ and Mp is taken on the
//! normalized row y_m. A floor point on that row lies u = h (cos φ − y_m sin φ)/(sin φ + y_m cos φ)
//! ahead at camera depth Z = u cos φ + h sin φ, whatever the lateral offset, and projecting the
//! guidelines gives
//!
//! - x_v = tan θ / cos φ,
//! - x_m = (y sec θ + u tan θ) / Z,
//!
//! a diffeomorphism between (θ, y) ∈ (−π/2, π/2) × ℝ and the features, given h (the altimeter) and
//! the camera's mounting. So the features determine θ̂ = atan(x_v cos φ) and
//! ŷ = x_m Z cos θ̂ − u sin θ̂, and the law is a function of the features (and h) only.
//!
//! # The law and why it converges
//!
//! The kinematics are ẏ = v sin θ + ν cos θ, θ̇ = ω. The law
//!
//! - ω = −k_θ θ̂,
//! - ν = −(v sin θ̂ + k_y ŷ) / cos θ̂,
//!
//! linearizes them exactly: θ̇ = −k_θ θ and ẏ = −k_y y. With V = ½(y² + θ²), V̇ = −k_y y² − k_θ θ² < 0
//! away from the origin: (y, θ) → 0 exponentially, from any start with |θ| < π/2 where the floor
//! guidelines are seen. Saturating ω and ν keeps their sign, so θ still decreases monotonically; ẏ
//! has y's opposite sign whenever |ν| ≥ v |tan θ| + k_y |y|, which the default limits allow from the
//! study's grid (|θ| ≤ 30°, |y| ≤ 0.4 of the half-width, v = 0.8 m/s). Altitude is held on the
//! altimeter.
//!
//! The commands are flown through the same geometric controller as every other navigator: they are
//! integrated into a carrot (a reference pose that moves with the commanded velocity and yaw rate),
//! which the controller tracks; no ground-truth pose enters the law.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::dynamics::controller::{Reference, heading, wrap_angle};
use crate::dynamics::rigid_body::BodyState;
use crate::settings::{SettingsProblem, positive};
use crate::vision::features::{MiddleRow, SingleGuideline, frame};
use crate::vision::{Camera, CameraSettings, CorridorFeatures, Frame};
use crate::world::corridor::Corridor;

/// `[planner.servo]`: the corridor navigator's law. Defaults suit both presets.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ServoSettings {
    /// Forward speed along a corridor, m/s. Default 0.8.
    pub forward_speed: f64,
    /// k_θ, 1/s. Default 1.2.
    pub heading_gain: f64,
    /// k_y, 1/s. Default 1.0.
    pub lateral_gain: f64,
    /// Gain of the altitude hold, 1/s. Default 1.5.
    pub altitude_gain: f64,
    /// |ω| limit, rad/s. Default 1.0.
    pub max_yaw_rate: f64,
    /// |ν| limit, m/s. Default 1.0.
    pub max_lateral_speed: f64,
    /// Limit of the climb rate of the altitude hold, m/s. Default 0.5.
    pub max_climb_rate: f64,
    /// Time to reach the forward speed from rest, and to stop from it, s. Default 1.5.
    pub ramp_time: f64,
}

impl Default for ServoSettings {
    fn default() -> Self {
        Self {
            forward_speed: 0.8,
            heading_gain: 1.2,
            lateral_gain: 1.0,
            altitude_gain: 1.5,
            max_yaw_rate: 1.0,
            max_lateral_speed: 1.0,
            max_climb_rate: 0.5,
            ramp_time: 1.5,
        }
    }
}

impl ServoSettings {
    /// Every out-of-range value.
    pub fn validate(&self) -> Vec<SettingsProblem> {
        let mut out = Vec::new();
        positive(&mut out, "forward_speed", self.forward_speed, "m/s");
        positive(&mut out, "heading_gain", self.heading_gain, "1/s");
        positive(&mut out, "lateral_gain", self.lateral_gain, "1/s");
        positive(&mut out, "altitude_gain", self.altitude_gain, "1/s");
        positive(&mut out, "max_yaw_rate", self.max_yaw_rate, "rad/s");
        positive(&mut out, "max_lateral_speed", self.max_lateral_speed, "m/s");
        positive(&mut out, "max_climb_rate", self.max_climb_rate, "m/s");
        positive(&mut out, "ramp_time", self.ramp_time, "s");
        out
    }
}

/// (θ̂, ŷ) from the features and the altitude `h` (m): the inverse of the model in the module doc.
pub fn estimate(f: &CorridorFeatures, h: f64, camera: &CameraSettings) -> (f64, f64) {
    let row = MiddleRow::at(h, camera);
    let theta = (f.x_v * camera.pitch.cos()).atan();
    (
        theta,
        f.x_m * row.depth * theta.cos() - row.ahead * theta.sin(),
    )
}

/// The commands of one control instant, body frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Controls {
    /// v, m/s.
    pub forward: f64,
    /// ν, to the left, m/s.
    pub lateral: f64,
    /// ω, rad/s.
    pub yaw_rate: f64,
    /// Vertical speed, m/s.
    pub climb: f64,
    /// The estimates the law used, (θ̂ rad, ŷ m), when the features were seen.
    pub estimate: Option<(f64, f64)>,
}

/// The law: ω and ν from the features at forward speed `v`, the altitude hold towards `target_h`.
/// Without features (the guidelines not seen) it flies straight on: ω = ν = 0.
pub fn control(
    features: Option<&CorridorFeatures>,
    h: f64,
    target_h: f64,
    v: f64,
    camera: &CameraSettings,
    s: &ServoSettings,
) -> Controls {
    let climb = (s.altitude_gain * (target_h - h)).clamp(-s.max_climb_rate, s.max_climb_rate);
    let Some(f) = features else {
        return Controls {
            forward: v,
            climb,
            ..Controls::default()
        };
    };
    let (theta, y) = estimate(f, h, camera);
    let yaw_rate = (-s.heading_gain * theta).clamp(-s.max_yaw_rate, s.max_yaw_rate);
    let lateral = (-(v * theta.sin() + s.lateral_gain * y) / theta.cos())
        .clamp(-s.max_lateral_speed, s.max_lateral_speed);
    Controls {
        forward: v,
        lateral,
        yaw_rate,
        climb,
        estimate: Some((theta, y)),
    }
}

/// The commands integrated into a reference for the tracking controller: a carrot that moves with
/// the commanded velocity and turns with the commanded yaw rate.
#[derive(Debug, Clone, PartialEq)]
pub struct Carrot {
    pub position: Vector3<f64>,
    pub yaw: f64,
    /// Distance flown forward along the carrot's heading, m (dead reckoning of the commands).
    pub progress: f64,
    velocity: Vector3<f64>,
}

impl Carrot {
    pub fn new(position: Vector3<f64>, yaw: f64) -> Self {
        Self {
            position,
            yaw,
            progress: 0.0,
            velocity: Vector3::zeros(),
        }
    }

    /// Moves the carrot by `c` over `dt` s and returns the reference to track.
    pub fn advance(&mut self, c: &Controls, dt: f64) -> Reference {
        let (s, co) = self.yaw.sin_cos();
        let velocity = Vector3::new(
            co * c.forward - s * c.lateral,
            s * c.forward + co * c.lateral,
            c.climb,
        );
        let acceleration = (velocity - self.velocity) / dt.max(1e-6);
        self.velocity = velocity;
        self.position += velocity * dt;
        self.yaw += c.yaw_rate * dt;
        self.progress += c.forward * dt;
        Reference {
            position: self.position,
            velocity,
            acceleration: acceleration.map(|a| a.clamp(-5.0, 5.0)),
            yaw: self.yaw,
        }
    }
}

/// The forward speed `elapsed` s into a corridor with `remaining` m of it left to fly: ramped up from
/// rest over `ramp_time`, and down to rest at the exit (a linear ramp's distance).
pub fn forward_speed(elapsed: f64, remaining: f64, s: &ServoSettings) -> f64 {
    let v = s.forward_speed;
    let braking = v * s.ramp_time / 2.0;
    let up = (elapsed / s.ramp_time).clamp(0.0, 1.0);
    let down = (remaining.max(0.0) / braking).sqrt().min(1.0);
    v * up.min(down)
}

/// One corridor flown by the camera: the simulated camera (seeded), the image processing, the law
/// and the carrot. The caller steps its vehicle with [`CameraLeg::reference`] every physics step.
pub struct CameraLeg<'a> {
    pub corridor: Corridor,
    pub camera: &'a CameraSettings,
    pub settings: &'a ServoSettings,
    pub carrot: Carrot,
    pub controls: Controls,
    /// The last frame taken.
    pub frame: Option<Frame>,
    /// Frames taken, and those that gave features.
    pub frames: u64,
    pub frames_with_features: u64,
    started: f64,
    next_frame: f64,
    rng: ChaCha8Rng,
}

impl<'a> CameraLeg<'a> {
    /// Starts at time `t` from the vehicle's `state` (the carrot starts where the vehicle is and as it
    /// heads: the hand-over from whoever flew before); `seed` drives the camera's noise.
    pub fn new(
        corridor: Corridor,
        camera: &'a CameraSettings,
        settings: &'a ServoSettings,
        state: &BodyState,
        t: f64,
        seed: u64,
    ) -> Self {
        Self {
            corridor,
            camera,
            settings,
            carrot: Carrot::new(state.position, heading(&state.world_from_body)),
            controls: Controls::default(),
            frame: None,
            frames: 0,
            frames_with_features: 0,
            started: t,
            next_frame: t,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Dead-reckoned distance left to the exit, m.
    pub fn remaining(&self) -> f64 {
        self.corridor.length() - self.carrot.progress
    }

    /// True once the dead-reckoned progress reached the corridor's length.
    pub fn finished(&self) -> bool {
        self.remaining() <= 1e-3
    }

    /// The reference for the physics step of `dt` s from time `t`, the vehicle in `state`: a new
    /// frame (and new commands) when one is due, at forward speed `v` (None: the leg's own ramp).
    /// Returns whether a frame was taken.
    pub fn reference(
        &mut self,
        state: &BodyState,
        t: f64,
        dt: f64,
        v: Option<f64>,
    ) -> (Reference, bool) {
        let mut took = false;
        if t >= self.next_frame - 1e-9 {
            self.next_frame += 1.0 / self.camera.frame_rate;
            let cam = Camera::on_body(self.camera, &state.world_from_body, state.position);
            let h = state.position.z - self.corridor.floor;
            let single = SingleGuideline {
                altitude: h,
                width: self.corridor.width,
            };
            let f = frame(
                &cam,
                &state.world_from_body,
                &self.corridor,
                &mut self.rng,
                Some(&single),
            );
            let v = v.unwrap_or_else(|| {
                forward_speed(t - self.started, self.remaining(), self.settings)
            });
            self.controls = control(
                f.features.as_ref().ok(),
                h,
                self.corridor.flight_height(),
                v,
                self.camera,
                self.settings,
            );
            self.frames += 1;
            self.frames_with_features += u64::from(f.features.is_ok());
            self.frame = Some(f);
            took = true;
        }
        let mut c = self.controls;
        // Never fly past the exit by dead reckoning.
        c.forward = c.forward.min(self.remaining().max(0.0) / dt);
        (self.carrot.advance(&c, dt), took)
    }
}

/// Convergence of a corridor flight: |y| below this, m …
pub const CONVERGED_LATERAL_M: f64 = 0.02;
/// … and |ψ| below this, rad (1°), held to the exit.
pub const CONVERGED_HEADING_RAD: f64 = std::f64::consts::PI / 180.0;

/// What a corridor flight measured (against the simulator's true state).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CorridorFlight {
    /// Whether every leg reached its exit (by dead reckoning) within the time limit.
    pub completed: bool,
    /// Time from the start of the last leg after which |y| and |ψ| stayed converged to its exit, s.
    pub converged_after_s: Option<f64>,
    /// RMS of y from convergence to the exit, m.
    pub rms_lateral_m: Option<f64>,
    /// Smallest distance from the body's centre to an obstacle, m.
    pub min_clearance_m: f64,
    /// Whether a rotor touched a wall (clearance below the arm length).
    pub wall_contact: bool,
    /// |y| and |ψ| at the exit, m and rad.
    pub final_lateral_m: f64,
    pub final_heading_rad: f64,
    pub frames: u64,
    pub frames_with_features: u64,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Why the simulator stopped, if it failed.
    pub failure: Option<String>,
    /// Set when the time limit ended the flight before the last exit.
    pub time_limit: Option<TimeLimitReached>,
}

/// The time limit of a corridor flight ran out before the last exit.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TimeLimitReached {
    /// The limit, s.
    pub limit_s: f64,
    /// Dead-reckoned distance still to fly to the last exit, m.
    pub short_of_exit_m: f64,
    /// The corridor being flown when the limit ran out.
    pub corridor: String,
}

impl std::fmt::Display for TimeLimitReached {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "time limit {} s reached {:.1} m before the exit of `{}`; pass a longer --duration",
            self.limit_s, self.short_of_exit_m, self.corridor
        )
    }
}

/// A time limit that fits `legs` flown by the camera, s: each leg at the forward speed with its
/// ramps up and down, each turn between legs at half the yaw-rate limit plus its settling second
/// ([`fly_corridors`]'s turn), the sum doubled and 10 s added for the convergence from an offset.
pub fn corridors_time_limit(legs: &[&Corridor], settings: &ServoSettings) -> f64 {
    let flight: f64 = legs
        .iter()
        .map(|c| c.length() / settings.forward_speed + settings.ramp_time)
        .sum();
    let turns: f64 = legs
        .windows(2)
        .map(|w| {
            wrap_angle(w[1].heading() - w[0].heading()).abs() / (0.5 * settings.max_yaw_rate) + 1.0
        })
        .sum();
    2.0 * (flight + turns) + 10.0
}

/// The vehicle's true offset and heading error relative to `c`, for measurement and recording.
pub fn truth(c: &Corridor, state: &BodyState) -> (f64, f64) {
    let y = c.local(&state.position).y;
    (y, wrap_angle(heading(&state.world_from_body) - c.heading()))
}

/// What [`fly_corridors`] calls at every frame: the vehicle's sample, the frame, the commands it
/// produced and the true (y, ψ).
pub type OnFrame<'f> = dyn FnMut(&crate::dynamics::sim::Sample, &Frame, &Controls, (f64, f64)) + 'f;

/// Flies `legs` (consecutive corridors, each entry at the previous exit) by the camera from the
/// vehicle's current state: each leg from its entry to its exit, then a turn on the spot to the next
/// leg's heading. `world_clearance` gives the distance to the nearest obstacle; `on_frame` sees every
/// frame with the vehicle's sample, the commands and the true (y, ψ), for recording.
#[allow(clippy::too_many_arguments)]
pub fn fly_corridors(
    vehicle: &mut crate::dynamics::sim::Vehicle,
    legs: &[&Corridor],
    camera: &CameraSettings,
    settings: &ServoSettings,
    seed: u64,
    time_limit: f64,
    world_clearance: &dyn Fn(&Vector3<f64>) -> f64,
    on_frame: &mut OnFrame,
) -> CorridorFlight {
    let dt = vehicle.settings.step;
    let arm = vehicle.params.arm_length;
    let mut out = CorridorFlight {
        completed: false,
        converged_after_s: None,
        rms_lateral_m: None,
        min_clearance_m: f64::INFINITY,
        wall_contact: false,
        final_lateral_m: f64::NAN,
        final_heading_rad: f64::NAN,
        frames: 0,
        frames_with_features: 0,
        duration_s: 0.0,
        failure: None,
        time_limit: None,
    };
    let t0 = vehicle.time();
    let mut samples: Vec<(f64, f64, f64)> = Vec::new();
    for (k, c) in legs.iter().enumerate() {
        if k > 0 {
            // Turn on the spot to the next leg's heading at the yaw-rate limit, then settle.
            let start = vehicle.state().position;
            let from = heading(&vehicle.state().world_from_body);
            let turn = wrap_angle(c.heading() - from);
            let duration = turn.abs() / (0.5 * settings.max_yaw_rate) + 1.0;
            let began = vehicle.time();
            while vehicle.time() < began + duration {
                let tau = ((vehicle.time() - began) / (duration - 1.0)).clamp(0.0, 1.0);
                let (smooth, _, _) = crate::trajectory::timing::min_jerk_profile(tau);
                let r = Reference {
                    position: start,
                    velocity: Vector3::zeros(),
                    acceleration: Vector3::zeros(),
                    yaw: from + turn * smooth,
                };
                if let Err(e) = vehicle.step(&r) {
                    out.failure = Some(e.to_string());
                    return out;
                }
            }
            samples.clear();
        }
        let began = vehicle.time();
        let mut leg = CameraLeg::new(
            (*c).clone(),
            camera,
            settings,
            vehicle.state(),
            began,
            seed.wrapping_add(k as u64),
        );
        while !leg.finished() {
            if vehicle.time() - t0 > time_limit {
                out.duration_s = vehicle.time() - t0;
                out.frames += leg.frames;
                out.frames_with_features += leg.frames_with_features;
                let (y, psi) = truth(c, vehicle.state());
                out.final_lateral_m = y.abs();
                out.final_heading_rad = psi.abs();
                let later: f64 = legs[k + 1..].iter().map(|c| c.length()).sum();
                out.time_limit = Some(TimeLimitReached {
                    limit_s: time_limit,
                    short_of_exit_m: leg.remaining().max(0.0) + later,
                    corridor: c.name.clone(),
                });
                return out;
            }
            let (r, took) = leg.reference(vehicle.state(), vehicle.time(), dt, None);
            if let Err(e) = vehicle.step(&r) {
                out.failure = Some(e.to_string());
                return out;
            }
            let s = *vehicle.state();
            let clearance = world_clearance(&s.position);
            out.min_clearance_m = out.min_clearance_m.min(clearance);
            out.wall_contact |= clearance < arm;
            let (y, psi) = truth(c, &s);
            samples.push((vehicle.time() - began, y, psi));
            if took && let Some(f) = &leg.frame {
                on_frame(&vehicle.sample(), f, &leg.controls, (y, psi));
            }
        }
        out.frames += leg.frames;
        out.frames_with_features += leg.frames_with_features;
    }
    out.completed = true;
    out.duration_s = vehicle.time() - t0;
    if let Some(&(_, y, psi)) = samples.last() {
        out.final_lateral_m = y.abs();
        out.final_heading_rad = psi.abs();
    }
    // Converged from just after the last sample outside the bounds, if that leaves a stretch.
    let outside = samples.iter().rposition(|(_, y, psi)| {
        y.abs() >= CONVERGED_LATERAL_M || psi.abs() >= CONVERGED_HEADING_RAD
    });
    let first = outside.map_or(0, |i| i + 1);
    if first < samples.len() {
        out.converged_after_s = Some(samples[first].0);
        let tail = &samples[first..];
        out.rms_lateral_m =
            Some((tail.iter().map(|(_, y, _)| y * y).sum::<f64>() / tail.len() as f64).sqrt());
    }
    out
}

/// How far outside a corridor's end a spliced path lines up with its axis, m.
pub const AXIS_LEAD_M: f64 = 0.5;

/// Where the edge `a`–`b` crosses the plane `along` m down `c`'s axis inside its cross-section.
fn crossing(c: &Corridor, a: &Vector3<f64>, b: &Vector3<f64>, along: f64) -> Option<Vector3<f64>> {
    let (la, lb) = (c.local(a), c.local(b));
    if (la.x - along) * (lb.x - along) > 0.0 || la.x == lb.x {
        return None;
    }
    let p = a + (b - a) * ((along - la.x) / (lb.x - la.x));
    c.in_cross_section(&p).then_some(p)
}

/// `path` with its stretch through each chain of joined corridors (one corridor, or the legs of an
/// L-turn) it crosses end to end replaced by the chain's axis — the legs' ends on the axis as
/// vertices, lined up from [`AXIS_LEAD_M`] outside when the direct edges are not `valid` — so that
/// the stretches the camera flies start and end on the axis. A chain whose splice has no valid edges
/// is left as the path crosses it.
pub fn splice_corridors(
    path: &[Vector3<f64>],
    chains: &[Vec<&Corridor>],
    valid: &dyn Fn(&Vector3<f64>, &Vector3<f64>) -> bool,
) -> Vec<Vector3<f64>> {
    let mut out = path.to_vec();
    for chain in chains {
        let forward: Vec<Corridor> = chain.iter().map(|c| (*c).clone()).collect();
        let backward: Vec<Corridor> = chain.iter().rev().map(|c| c.reversed()).collect();
        for legs in [forward, backward] {
            let (Some(first), Some(last)) = (legs.first(), legs.last()) else {
                continue;
            };
            let Some(i) = (0..out.len().saturating_sub(1))
                .find(|&i| crossing(first, &out[i], &out[i + 1], 0.0).is_some())
            else {
                continue;
            };
            let Some(j) = (i..out.len() - 1)
                .find(|&j| crossing(last, &out[j], &out[j + 1], last.length()).is_some())
            else {
                continue;
            };
            let axis: Vec<Vector3<f64>> = std::iter::once(first.entry)
                .chain(legs.iter().map(|c| c.exit))
                .collect();
            let (a_out, b_out) = (
                first.point(-AXIS_LEAD_M, 0.0),
                last.point(last.length() + AXIS_LEAD_M, 0.0),
            );
            let (before, after) = (out[i], out[j + 1]);
            let candidates = [
                [vec![before], axis.clone(), vec![after]].concat(),
                [vec![before, a_out], axis, vec![b_out, after]].concat(),
            ];
            let Some(stretch) = candidates
                .into_iter()
                .find(|v| v.windows(2).all(|w| valid(&w[0], &w[1])))
            else {
                continue;
            };
            out.splice(i..=j + 1, stretch);
            break;
        }
    }
    out
}

/// A stretch of a trajectory flown by the camera: `corridor` (oriented the way it is flown) from
/// `start` to `end`, s.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraWindow {
    pub corridor: Corridor,
    pub start: f64,
    pub end: f64,
}

/// How close to a corridor's axis a trajectory must run for the camera to fly it, m: the camera
/// flies the axis, and the others plan around the trajectory, so the two must agree.
pub const AXIS_TOLERANCE_M: f64 = 0.05;

/// The room DMOC gets around a path node at `p` whose free radius is `free` (m): inside a corridor,
/// at most 80 % of [`AXIS_TOLERANCE_M`], so that a trajectory through a corridor runs along the
/// (spliced) path's axis, where the camera will fly it.
pub fn corridor_free_radius(corridors: &[Corridor], p: &Vector3<f64>, free: f64) -> f64 {
    if corridors.iter().any(|c| c.contains(p)) {
        free.min(0.8 * AXIS_TOLERANCE_M)
    } else {
        free
    }
}

/// The stretches of `trajectory` that run along a corridor's axis (within [`AXIS_TOLERANCE_M`])
/// towards one of its ends, sampled every `dt` s, in time order: from where it comes onto the axis
/// past the other end to half a width before this one — the camera hands back there, since the
/// last metre's guidelines are short and a joined leg's corner begins. A trajectory that starts on
/// the axis, or leaves it before the end, has no window there.
pub fn camera_windows(
    trajectory: &crate::trajectory::Trajectory,
    corridors: &[Corridor],
    dt: f64,
) -> Vec<CameraWindow> {
    let samples = trajectory.sample(dt);
    let mut out = Vec::new();
    for c in corridors {
        for oriented in [c.clone(), c.reversed()] {
            let hand_back = oriented.length() - oriented.width / 2.0;
            let mut entered: Option<f64> = None;
            let mut was_inside = true;
            for &(t, p) in &samples {
                let l = oriented.local(&p);
                let on_axis = l.y.abs() <= AXIS_TOLERANCE_M
                    && (l.z - oriented.flight_height()).abs() <= AXIS_TOLERANCE_M;
                let cross = oriented.in_cross_section(&p) && on_axis;
                let along = l.x;
                let inside = cross && along >= 0.0 && along < hand_back;
                match entered {
                    None if inside && !was_inside => entered = Some(t),
                    Some(start) if cross && along >= hand_back => {
                        out.push(CameraWindow {
                            corridor: oriented.clone(),
                            start,
                            end: t,
                        });
                        entered = None;
                    }
                    Some(_) if !inside => entered = None,
                    _ => {}
                }
                was_inside = inside;
            }
        }
    }
    out.sort_by(|a, b| a.start.total_cmp(&b.start));
    out
}

/// A heading reference as keyframes (time s, heading rad) joined by minimum-jerk turns; before the
/// first and after the last it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadingPlan {
    keys: Vec<(f64, f64)>,
}

impl HeadingPlan {
    /// Holds `heading` forever.
    pub fn hold(heading: f64) -> Self {
        Self {
            keys: vec![(0.0, heading)],
        }
    }

    /// The heading at `t`, rad.
    pub fn at(&self, t: f64) -> f64 {
        let Some(&(t_first, first)) = self.keys.first() else {
            return 0.0;
        };
        if t <= t_first {
            return first;
        }
        for w in self.keys.windows(2) {
            let ((t0, y0), (t1, y1)) = (w[0], w[1]);
            if t < t1 {
                let tau = ((t - t0) / (t1 - t0).max(1e-9)).clamp(0.0, 1.0);
                let (s, _, _) = crate::trajectory::timing::min_jerk_profile(tau);
                return y0 + wrap_angle(y1 - y0) * s;
            }
        }
        self.keys.last().map_or(first, |k| k.1)
    }

    /// From `now` (heading as planned so far), turn to each window's corridor heading before it
    /// starts — at most half the servo's yaw-rate limit, so a window begins late when there is no
    /// time to turn — and hold it through the window. Returns the plan and the windows as they will
    /// be flown (a window with no time left after its turn is dropped).
    pub fn for_windows(
        &self,
        now: f64,
        windows: Vec<CameraWindow>,
        settings: &ServoSettings,
    ) -> (Self, Vec<CameraWindow>) {
        let mut heading = self.at(now);
        let mut keys = vec![(now, heading)];
        let mut flown = Vec::new();
        for mut w in windows {
            let (t_last, _) = keys.last().copied().unwrap_or((now, heading));
            let target = w.corridor.heading();
            let turn = wrap_angle(target - heading).abs() / (0.5 * settings.max_yaw_rate);
            let aligned = (w.start - 0.5).max(t_last + turn);
            w.start = w.start.max(aligned);
            if w.start >= w.end - 0.5 {
                continue;
            }
            heading = heading + wrap_angle(target - heading);
            keys.push((aligned, heading));
            keys.push((w.end, heading));
            flown.push(w);
        }
        (Self { keys }, flown)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::QuadrotorParams;
    use crate::dynamics::sim::{SimSettings, Vehicle};

    use crate::world::corridor::tests::straight_20m as corridor;

    #[test]
    fn the_estimates_invert_the_model() {
        let camera = CameraSettings::default();
        let (phi, h) = (camera.pitch, 1.3);
        // The model's forward distance and depth of the Mp row, written out independently of
        // `MiddleRow`.
        let ym = camera.middle_row;
        let u = h * (phi.cos() - ym * phi.sin()) / (phi.sin() + ym * phi.cos());
        let z = u * phi.cos() + h * phi.sin();
        for (y, th) in [(0.4, 0.5), (-0.3, -0.2), (0.0, 0.0), (0.1, -0.6)] {
            let f = CorridorFeatures {
                x_v: f64::tan(th) / phi.cos(),
                x_m: (y / f64::cos(th) + u * f64::tan(th)) / z,
                vanishing_point: Default::default(),
                middle_point: Default::default(),
            };
            let (te, ye) = estimate(&f, h, &camera);
            assert!((te - th).abs() < 1e-12 && (ye - y).abs() < 1e-12);
        }
    }

    /// Flies the corridor from `lateral` m off the axis and `yaw` rad off its heading, without noise;
    /// returns the largest |y| and |ψ| over the last 5 m, and the closest approach to a wall.
    fn fly(lateral: f64, yaw: f64, camera: &CameraSettings) -> (f64, f64, f64) {
        let c = corridor();
        let settings = ServoSettings::default();
        let start = c.point(0.0, lateral);
        let mut vehicle = Vehicle::hovering(
            QuadrotorParams::hummingbird(),
            SimSettings::default(),
            start,
            yaw,
        );
        let mut leg = CameraLeg::new(c.clone(), camera, &settings, vehicle.state(), 0.0, 7);
        let dt = vehicle.settings.step;
        let (mut worst_y, mut worst_psi, mut closest) = (0.0f64, 0.0f64, f64::INFINITY);
        while !leg.finished() && vehicle.time() < 60.0 {
            let (r, _) = leg.reference(vehicle.state(), vehicle.time(), dt, None);
            vehicle.step(&r).expect("flies");
            let s = vehicle.state();
            let l = c.local(&s.position);
            closest = closest.min(c.width / 2.0 - l.y.abs());
            if l.x > c.length() - 5.0 {
                worst_y = worst_y.max(l.y.abs());
                worst_psi = worst_psi.max(heading(&s.world_from_body).abs());
            }
        }
        assert!(leg.finished(), "reached the exit");
        (worst_y, worst_psi, closest)
    }

    #[test]
    fn from_the_grids_worst_corner_it_converges_to_the_axis_without_noise() {
        let camera = CameraSettings {
            pixel_noise: 0.0,
            outlier_fraction: 0.0,
            ..CameraSettings::default()
        };
        for (lateral, yaw) in [(0.4, 30f64.to_radians()), (-0.4, 30f64.to_radians())] {
            let (y, psi, closest) = fly(lateral, yaw, &camera);
            assert!(
                y < 0.02 && psi < 1f64.to_radians(),
                "{lateral} {yaw}: {y} {psi}"
            );
            assert!(closest > 0.3, "{closest}");
        }
    }

    fn leg(entry: [f64; 3], exit: [f64; 3]) -> Corridor {
        Corridor {
            entry: Vector3::from(entry),
            exit: Vector3::from(exit),
            walls: false,
            ..corridor()
        }
    }

    #[test]
    fn a_path_through_a_corridor_is_spliced_onto_its_axis_either_way() {
        let c = corridor();
        let chains = vec![vec![&c]];
        let (before, after) = (Vector3::new(-2.0, 0.5, 1.5), Vector3::new(22.0, -0.5, 0.8));
        let inside = Vector3::new(10.0, 0.7, 1.8);
        let always = |_: &Vector3<f64>, _: &Vector3<f64>| true;
        let spliced = splice_corridors(&[before, inside, after], &chains, &always);
        assert_eq!(spliced, vec![before, c.entry, c.exit, after]);
        let back = splice_corridors(&[after, inside, before], &chains, &always);
        assert_eq!(back, vec![after, c.exit, c.entry, before]);
        // When the direct edges are refused, the axis is lined up from outside.
        let no_direct = |a: &Vector3<f64>, b: &Vector3<f64>| {
            !((*a == before && *b == c.entry) || (*a == c.exit && *b == after))
        };
        let lined = splice_corridors(&[before, after], &chains, &no_direct);
        let (a_out, b_out) = (c.point(-AXIS_LEAD_M, 0.0), c.point(20.0 + AXIS_LEAD_M, 0.0));
        assert_eq!(lined, vec![before, a_out, c.entry, c.exit, b_out, after]);
        // Nothing valid, or a path beside the corridor: unchanged.
        let never = |_: &Vector3<f64>, _: &Vector3<f64>| false;
        assert_eq!(
            splice_corridors(&[before, after], &chains, &never),
            vec![before, after]
        );
        let beside = [Vector3::new(-2.0, 3.0, 1.0), Vector3::new(22.0, 3.0, 1.0)];
        assert_eq!(splice_corridors(&beside, &chains, &always), beside.to_vec());
    }

    #[test]
    fn an_l_turn_is_spliced_as_one_chain_through_its_corner() {
        let (a, b) = (
            leg([0.0, 0.0, 1.0], [10.0, 0.0, 1.0]),
            leg([10.0, 0.0, 1.0], [10.0, 10.0, 1.0]),
        );
        let chains = vec![vec![&a, &b]];
        let path = [
            Vector3::new(-2.0, 0.0, 1.0),
            Vector3::new(9.5, 0.5, 1.0),
            Vector3::new(10.5, 12.0, 1.0),
        ];
        let spliced = splice_corridors(&path, &chains, &|_, _| true);
        assert_eq!(spliced, vec![path[0], a.entry, a.exit, b.exit, path[2]]);
    }

    #[test]
    fn windows_cover_a_corridor_crossed_end_to_end_and_nothing_else() {
        let c = corridor();
        let limits = crate::trajectory::TimingLimits::default();
        let through = crate::trajectory::Trajectory::rest_to_rest(
            &[
                Vector3::new(-2.0, 0.0, 1.0),
                c.entry,
                c.exit,
                Vector3::new(22.0, 0.0, 1.0),
            ],
            0.0,
            &limits,
        );
        let windows = camera_windows(&through, std::slice::from_ref(&c), 0.02);
        assert_eq!(windows.len(), 1, "{windows:?}");
        let w = &windows[0];
        assert_eq!(w.corridor.entry, c.entry, "flown from its entry");
        // From the entry to half a width before the exit.
        let along = |t: f64| c.local(&through.at(t).position).x;
        assert!(
            along(w.start) >= 0.0 && along(w.start - 0.02) < 0.0,
            "{w:?}"
        );
        assert!((along(w.end) - 19.0).abs() < 0.05, "{}", along(w.end));
        // Flown back: the reversed corridor.
        let back = crate::trajectory::Trajectory::rest_to_rest(
            &[Vector3::new(22.0, 0.0, 1.0), c.exit, c.entry],
            0.0,
            &limits,
        );
        let windows = camera_windows(&back, std::slice::from_ref(&c), 0.02);
        assert_eq!(windows.len(), 1);
        assert_eq!(windows[0].corridor.entry, c.exit);
        // In and out through the side (an open corridor), or starting inside: no window.
        let side = crate::trajectory::Trajectory::rest_to_rest(
            &[
                Vector3::new(-2.0, 0.0, 1.0),
                Vector3::new(10.0, 0.0, 1.0),
                Vector3::new(10.0, 5.0, 1.0),
            ],
            0.0,
            &limits,
        );
        assert!(camera_windows(&side, std::slice::from_ref(&c), 0.02).is_empty());
        let from_inside = crate::trajectory::Trajectory::rest_to_rest(
            &[Vector3::new(5.0, 0.0, 1.0), Vector3::new(22.0, 0.0, 1.0)],
            0.0,
            &limits,
        );
        assert!(camera_windows(&from_inside, std::slice::from_ref(&c), 0.02).is_empty());
    }

    #[test]
    fn the_heading_turns_to_each_corridor_before_the_camera_flies_it() {
        let settings = ServoSettings::default();
        let north = leg([0.0, 0.0, 1.0], [0.0, 20.0, 1.0]);
        let window = |start: f64, end: f64| CameraWindow {
            corridor: north.clone(),
            start,
            end,
        };
        let quarter = std::f64::consts::FRAC_PI_2;
        let turn = quarter / (0.5 * settings.max_yaw_rate);
        // Time enough: turned half a second before the window, held through it.
        let (plan, flown) =
            HeadingPlan::hold(0.0).for_windows(1.0, vec![window(10.0, 30.0)], &settings);
        assert_eq!(flown, vec![window(10.0, 30.0)]);
        assert_eq!(plan.at(1.0), 0.0);
        assert!((plan.at(9.5) - quarter).abs() < 1e-12 && (plan.at(40.0) - quarter).abs() < 1e-12);
        let mid = plan.at(1.0 + 4.25);
        assert!(mid > 0.0 && mid < quarter, "{mid}");
        // No time to turn: the window starts once turned; too short a window is dropped.
        let (plan, flown) =
            HeadingPlan::hold(0.0).for_windows(0.0, vec![window(1.0, 30.0)], &settings);
        assert!((flown[0].start - turn).abs() < 1e-12, "{flown:?}");
        assert!((plan.at(turn) - quarter).abs() < 1e-12);
        let (_, flown) = HeadingPlan::hold(0.0).for_windows(0.0, vec![window(1.0, 3.0)], &settings);
        assert!(flown.is_empty());
    }
}
